"""Small helpers shared by the verb modules (argument conventions, error exit)."""

from __future__ import annotations

import argparse
import sys

from scdata.parallel import ExecutorSpec


def die(message: str, code: int = 2) -> int:
    """Print ``scdata: error: message`` to stderr and return the exit code to use."""
    print(f"scdata: error: {message}", file=sys.stderr)
    return code


def add_seed(p: argparse.ArgumentParser, default: int = 0) -> None:
    p.add_argument("--seed", type=int, default=default, help=f"random seed (default {default})")


def add_executor_args(p: argparse.ArgumentParser) -> None:
    """``-j/--jobs``, ``--scheduler``, ``--local-cluster``: where the work runs."""
    p.add_argument("-j", "--jobs", type=int, default=1, help="local worker processes (joblib)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on an existing Dask cluster")
    g.add_argument(
        "--local-cluster",
        type=int,
        metavar="N",
        help="run on a Dask LocalCluster of N workers (loopback)",
    )


def executor_from_args(args: argparse.Namespace) -> ExecutorSpec:
    return ExecutorSpec(jobs=args.jobs, scheduler=args.scheduler, local_cluster=args.local_cluster)

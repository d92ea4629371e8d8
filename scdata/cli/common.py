"""Small helpers shared by the verb modules (argument conventions, error exit)."""

from __future__ import annotations

import argparse
import sys


def die(message: str, code: int = 2) -> int:
    """Print ``scdata: error: message`` to stderr and return the exit code to use."""
    print(f"scdata: error: {message}", file=sys.stderr)
    return code


def add_seed(p: argparse.ArgumentParser, default: int = 0) -> None:
    p.add_argument("--seed", type=int, default=default, help=f"random seed (default {default})")

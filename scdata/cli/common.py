"""Small helpers shared by the verb modules (argument conventions, error exit)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from scdata.parallel import ExecutorSpec


def die(message: str, code: int = 2) -> int:
    """Print ``scdata: error: message`` to stderr and return the exit code to use."""
    print(f"scdata: error: {message}", file=sys.stderr)
    return code


#: Seeds are numpy SeedSequence entropy: non-negative integers (kept below 2**32 everywhere).
MAX_SEED = 2**32 - 1


def seed_value(text: str) -> int:
    """``--seed`` values: an integer in 0..2**32-1 (argparse names the flag in its error)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if not 0 <= v <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be an integer in 0..{MAX_SEED}, got {v}")
    return v


def add_seed(p: argparse.ArgumentParser, default: int = 0, what: str = "random seed") -> None:
    """The one ``--seed`` flag (:func:`seed_value`); ``what`` says what it seeds."""
    p.add_argument("--seed", type=seed_value, default=default, help=f"{what} (default {default})")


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


def names_list(values: list[str] | None) -> list[str] | None:
    """Names given as ``--objects a b c`` or ``--objects a,b,c`` (as ``--splits`` takes them),
    or both mixed; empty items dropped."""
    if values is None:
        return None
    return [n.strip() for v in values for n in v.split(",") if n.strip()]


#: The ``split`` argument's help of the verbs that take a split file or a folder of them.
SPLIT_OR_FOLDER_HELP = "a split file (.h5) or a folder of split files"


def add_split_and_completions(
    p: argparse.ArgumentParser, split_help: str = SPLIT_OR_FOLDER_HELP
) -> None:
    """The inputs and output of every verb that reads completions against a split (score,
    grasp, mesh): the positional ``split`` (help ``split_help``) and ``completions``, and the
    required ``--out`` folder. Open them with :func:`splits_and_completions_from_args`."""
    p.add_argument("split", help=split_help)
    p.add_argument("completions", help="completions: .h5 / .npz file or a directory")
    p.add_argument("--out", required=True, help="output folder")


def splits_and_completions_from_args(args: argparse.Namespace) -> tuple[list[Path], Any]:
    """What :func:`add_split_and_completions` (with :func:`add_completion_args`) declares.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments: ``split``, ``completions`` and the completion flags.

    Returns
    -------
    splits : list of Path
        The split files (:func:`scdata.splits.reader.split_files` of ``args.split``).
    source : CompletionSource
        The completions (:func:`open_completions_from_args`).

    Raises what those raise (``ValueError``, ``FileNotFoundError``,
    :class:`~scdata.completion.CompletionError`, :class:`~scdata.splits.reader.SplitFileError`).
    """
    from scdata.splits.reader import split_files

    splits = split_files(Path(args.split))
    return splits, open_completions_from_args(args.completions, args)


def add_completion_args(p: argparse.ArgumentParser, *, index: bool = False) -> Any:
    """The completion arguments of every verb that reads completions (score, grasp, export), as
    one argument group: ``--frame`` (:data:`scdata.completion.FRAMES`), ``--normalization``
    (:data:`scdata.completion.NORMALIZATIONS`), ``--grid-convention`` (the registered
    :data:`scdata.grids.CONVENTIONS`) and, with ``index``, ``--index`` (completions named by a
    ``scdata export --format pcn`` folder). Returns the group; open what they declare with
    :func:`open_completions_from_args`."""
    from scdata.completion import FRAMES, NORMALIZATIONS
    from scdata.grids import CONVENTIONS

    g = p.add_argument_group(
        "completions", "what the completions are (an .h5 file may declare them in attributes)"
    )
    g.add_argument("--frame", choices=FRAMES, default=None,
                   help="frame of the completion points / meshes (default: the file's attribute, "
                        "else camera)")  # fmt: skip
    g.add_argument("--normalization", choices=NORMALIZATIONS, default=None,
                   help="for --frame normalized: whose bounding box (gt_bbox uses the ground "
                        "truth)")  # fmt: skip
    if index:
        g.add_argument("--index", default=None, metavar="INDEX",
                       help="COMPLETIONS are named by a `scdata export --format pcn` folder: its "
                            "index.json (or that folder); the export's normalisation is undone "
                            "(use with --frame object)")  # fmt: skip
    g.add_argument("--grid-convention", default=None, choices=CONVENTIONS,
                   help="convention of 40^3 grid completions (default: the file's attribute)")  # fmt: skip
    return g


def open_completions_from_args(path: str | os.PathLike[str], args: argparse.Namespace) -> Any:
    """The completions at ``path`` as :func:`add_completion_args`'s flags declare them: a
    :class:`scdata.completions.CompletionSource` (an
    :class:`scdata.completions.ExportCompletions` with ``--index``). Raises what they
    raise (``ValueError``, :class:`~scdata.completion.CompletionError`)."""
    decl = {"frame": args.frame, "normalization": args.normalization,
            "grid_convention": args.grid_convention}  # fmt: skip
    if getattr(args, "index", None) is not None:
        from scdata.completions import ExportCompletions

        return ExportCompletions(path, args.index, **decl)
    from scdata.completions import open_completions

    return open_completions(path, **decl)

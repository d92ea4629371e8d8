"""``scdata bench``: run models (adapters) over splits, score them, write the report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from scdata.cli.common import add_executor_args, die, executor_from_args


class _AdapterArg(argparse.Action):
    """``--adapter-arg key=value`` attaches to the most recent ``--adapter``."""

    def __call__(self, parser: Any, ns: argparse.Namespace, value: Any, opt: Any = None) -> None:
        specs: list[Any] = getattr(ns, "adapters", None) or []
        if not specs:
            parser.error("--adapter-arg must follow the --adapter it belongs to")
        specs[-1][1].append(str(value))


class _Adapter(argparse.Action):
    def __call__(self, parser: Any, ns: argparse.Namespace, value: Any, opt: Any = None) -> None:
        specs = list(getattr(ns, "adapters", None) or [])
        specs.append((str(value), []))
        ns.adapters = specs


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "bench",
        help="benchmark models (adapters) over splits and write the paper-style report",
        description=(
            "Run each --adapter over each split of SPLITDIR, score every completion (the rows of "
            "`scdata score`), and write REPORT/report.md, report.html, scores.csv, figures. "
            "Adapters: built-in names (partial, oracle, mirror, extrude, voxel-fill), "
            "package.module:Factory (or path/file.py:Factory), or an installed entry point of "
            "the group scdata.adapters. Resumable: rerun the same command to continue."
        ),
    )
    p.add_argument("split_dir", nargs="?", help="folder written by `scdata split`")
    p.add_argument("--out", default=None, help="report folder (required unless --list-adapters)")
    p.add_argument("--adapter", dest="adapters", action=_Adapter, default=None, metavar="REF",
                   help="a model to benchmark (repeatable)")  # fmt: skip
    p.add_argument("--adapter-arg", action=_AdapterArg, metavar="KEY=VALUE",
                   help="argument of the preceding --adapter (int/float/bool/str)")  # fmt: skip
    p.add_argument("--splits", default="train_views,holdout_views,holdout_models",
                   help="comma-separated splits (default: train_views,holdout_views,holdout_models)")  # fmt: skip
    p.add_argument("--limit", type=int, default=None,
                   help="at most N samples per split: a seeded random subset")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="subset / input-draw seed (default 0)")
    p.add_argument("--batch-size", type=int, default=16)
    p.add_argument("--chunk-size", type=int, default=128,
                   help="samples per chunk: the unit of resume and of a worker's task (default 128)")  # fmt: skip
    p.add_argument("--conventions", default="varley,hyperpcr", help="grid conventions scored")
    p.add_argument("--gallery", type=int, default=1,
                   help="the gallery shows each model's K best, its median and K worst samples "
                        "(default 1; 0: no gallery)")  # fmt: skip
    p.add_argument("--save-completions", action="store_true",
                   help="also write every completion where `scdata score` reads it: "
                        "REPORT/completions/<adapter>/<split>/<object>/<view id>.npy (camera frame)")  # fmt: skip
    p.add_argument("--no-resume", action="store_true", help="redo finished chunks")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--list-adapters", action="store_true",
                   help="list the known adapters and their --adapter-arg keys, and exit")  # fmt: skip
    p.add_argument("--grasp", action="store_true",
                   help="also score grasp success (scdata grasp) of every model's completions, next to "
                   "Jaccard; needs scdata[grasp]; saves the completions under REPORT/completions/")  # fmt: skip
    p.add_argument(
        "--grasp-top-k", type=int, default=5, help="grasps executed per sample (default 5)"
    )
    p.add_argument("--meshes", default=None,
                   help="--grasp: ground-truth meshes of objects that are not built-in")  # fmt: skip
    p.add_argument("--grasp-cache", default=None,
                   help="--grasp: decomposition cache (default ~/.cache/scdata/coacd)")  # fmt: skip
    add_executor_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from scdata.adapters.registry import (
        AdapterLoadError,
        load_adapter,
        parse_adapter_args,
    )

    if args.list_adapters:
        return _list_adapters()
    if args.split_dir is None or args.out is None:
        return die("give SPLITDIR and --out REPORT (or --list-adapters)")
    if not args.adapters:
        return die("give at least one --adapter (e.g. --adapter partial --adapter oracle)")
    if args.grasp:
        from scdata.grasp import require

        try:
            require()
        except RuntimeError as e:
            return die(str(e))
    from scdata.bench import AdapterRef, BenchConfig, run_bench
    from scdata.parallel import ExecutorSpec

    try:
        executor = executor_from_args(args)
        assert isinstance(executor, ExecutorSpec)
        specs = [(ref, parse_adapter_args(kv)) for ref, kv in args.adapters]
        # local: build the models here, as always; on workers: each worker builds its own from
        # the reference (a bad reference fails the first task, with the same message)
        adapters: list[Any] = (
            [AdapterRef.of(ref, kw) for ref, kw in specs]
            if executor.uses_dask or executor.jobs > 1
            else [load_adapter(ref, kw) for ref, kw in specs]
        )
    except (AdapterLoadError, ValueError) as e:
        return die(str(e))
    from scdata.locking import output_lock
    from scdata.metrics.scoring import ScoreConfig
    from scdata.report.html import write_report

    def say(m: str) -> None:
        print(m, file=sys.stderr)

    try:
        cfg = BenchConfig(
            splits=tuple(s.strip() for s in args.splits.split(",") if s.strip()),
            limit=args.limit,
            seed=args.seed,
            batch_size=args.batch_size,
            chunk_size=args.chunk_size,
            score=ScoreConfig(conventions=tuple(c.strip() for c in args.conventions.split(","))),
            gallery=args.gallery,
            save_completions=args.save_completions or args.grasp,
            resume=not args.no_resume,
            progress=not args.no_progress,
        )
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        with output_lock(out, "bench", say):  # over the runs and the report
            result = run_bench(adapters, args.split_dir, out, cfg, log=say, executor=executor,
                               lock=False)  # fmt: skip
            extra: dict[str, Any] = {}
            if args.grasp:
                from scdata.grasp.bench import grasp_bench, grasp_figures, grasp_table
                from scdata.grasp.run import GraspConfig

                gruns = grasp_bench(result, GraspConfig(top_k=args.grasp_top_k), executor,
                                    meshes=args.meshes, cache_dir=args.grasp_cache,
                                    progress=not args.no_progress, resume=not args.no_resume,
                                    log=say)  # fmt: skip
                names, splits = list(result.adapters), list(result.splits)
                extra = {"extra_tables": [grasp_table(gruns, names, splits)],
                         "extra_figures": grasp_figures(gruns, names, splits)}  # fmt: skip
            files = write_report(result, log=say, **extra)
    except OSError as e:  # LockError (another run on --out), unwritable folder, full disk
        return die(e.strerror if e.filename is None and e.strerror else str(e))
    except ValueError as e:
        return die(str(e))
    print(_table(files))
    if args.grasp:
        print(_table(files, "**Grasp success"))
    print(f"report: {files['report_html']}")
    return 0


def _list_adapters() -> int:
    from scdata.adapters.registry import AdapterLoadError, adapter_arguments, available_adapters

    for n, ref in available_adapters().items():
        print(f"{n:14s} {ref}")
        try:
            args = adapter_arguments(n)
        except AdapterLoadError as e:
            print(f"{'':14s}   (cannot list its arguments: {e})")
            continue
        if not args:
            print(f"{'':14s}   no arguments")
        for k, d in args:
            if k.startswith("**"):
                print(f"{'':14s}   --adapter-arg KEY=...  (any further key, into {k[2:]})")
            else:
                what = d if d == "required" else f"default {d}"
                print(f"{'':14s}   --adapter-arg {k}=...  ({what})")
    return 0


def _table(files: dict[str, Any], title: str = "**Completion quality") -> str:
    text = files["report_md"].read_text()
    start = text.find(title)
    end = text.find("\n\n", text.find("| ---", start))
    return text[start:end] if start >= 0 else ""

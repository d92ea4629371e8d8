"""``scdata bench``: run models (adapters) over splits, score them, write the report."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from scdata.cli.common import die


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
    p.add_argument("split_dir", help="folder written by `scdata split`")
    p.add_argument("--out", required=True, help="report folder")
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
    p.add_argument("--conventions", default="varley,hyperpcr", help="grid conventions scored")
    p.add_argument("--gallery", type=int, default=4, help="samples in the gallery (default 4)")
    p.add_argument("--no-resume", action="store_true", help="redo finished chunks")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--list-adapters", action="store_true", help="list known adapters and exit")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from scdata.adapters.registry import (
        AdapterLoadError,
        available_adapters,
        load_adapter,
        parse_adapter_args,
    )

    if args.list_adapters:
        for n, ref in available_adapters().items():
            print(f"{n:14s} {ref}")
        return 0
    if not args.adapters:
        return die("give at least one --adapter (e.g. --adapter partial --adapter oracle)")
    try:
        adapters = [load_adapter(ref, parse_adapter_args(kv)) for ref, kv in args.adapters]
    except AdapterLoadError as e:
        return die(str(e))
    from scdata.bench import BenchConfig, run_bench
    from scdata.metrics.scoring import ScoreConfig
    from scdata.report.html import write_report

    try:
        cfg = BenchConfig(
            splits=tuple(s.strip() for s in args.splits.split(",") if s.strip()),
            limit=args.limit,
            seed=args.seed,
            batch_size=args.batch_size,
            score=ScoreConfig(conventions=tuple(c.strip() for c in args.conventions.split(","))),
            gallery=args.gallery,
            resume=not args.no_resume,
            progress=not args.no_progress,
        )
        result = run_bench(adapters, args.split_dir, args.out, cfg,
                           log=lambda m: print(m, file=sys.stderr))  # fmt: skip
        files = write_report(result, log=lambda m: print(m, file=sys.stderr))
    except (OSError, ValueError) as e:
        return die(str(e))
    print(_table(files))
    print(f"report: {files['report_html']}")
    return 0


def _table(files: dict[str, Any]) -> str:
    text = files["report_md"].read_text()
    start = text.find("**Completion quality")
    end = text.find("\n\n", text.find("| ---", start))
    return text[start:end] if start >= 0 else ""

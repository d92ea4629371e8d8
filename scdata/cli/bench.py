"""``scdata bench``: run models (adapters) over splits, score them, write the report."""

from __future__ import annotations

import argparse
import json
import sys
from functools import partial
from pathlib import Path
from typing import Any

from scdata.cli.common import add_executor_args, add_seed, die, executor_from_args
from scdata.cli.logs import info
from scdata.jobs import to_jsonable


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
    add_seed(p, what="subset / input-draw seed")
    p.add_argument("--batch-size", type=int, default=16)
    p.add_argument("--chunk-size", type=int, default=128,
                   help="samples per chunk: the unit of resume and of a worker's task (default 128)")  # fmt: skip
    p.add_argument("--conventions", default="varley,hyperpcr", help="grid conventions scored")
    p.add_argument("--gt-meshes", default=None, metavar="DIR",
                   help="folder of the objects' ground-truth meshes: adds USN's mesh Jaccard "
                   "jaccard_mesh_usn, as scdata score --gt-meshes (default: none)")  # fmt: skip
    p.add_argument("--mesh-method", default="varley",
                   choices=["varley", "varley-corrected", "marching-cubes"],
                   help="with --gt-meshes: how grid completions are meshed (default varley)")  # fmt: skip
    p.add_argument("--gallery", type=int, default=None,
                   help="the gallery shows each model's K best, its median and K worst samples "
                        "(default 1, with --no-plots 0; 0: no gallery)")  # fmt: skip
    p.add_argument("--save-completions", action="store_true",
                   help="also write every completion where `scdata score` reads it: "
                        "REPORT/completions/<adapter>/<split>/<object>/<view id>.npy (camera frame)")  # fmt: skip
    p.add_argument("--no-resume", action="store_true", help="redo finished chunks")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--no-plots", action="store_true",
                   help="no PNG figures and no gallery (tables, scores and summary as ever)")  # fmt: skip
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
    p.add_argument("--grasp-support", choices=("plane", "none"), default="plane",
                   help="--grasp: a table under the object (default plane) or none")  # fmt: skip
    p.add_argument("--grasp-cache", default=None,
                   help="--grasp: decomposition cache (default ~/.cache/scdata/coacd)")  # fmt: skip
    p.add_argument("--table", choices=["published"], default=None,
                   help="also write REPORT/table1.md and table1.csv: the seed's Table 1 re-run "
                        "(every model under Varley's, USN's and the seed's Jaccard; whole splits "
                        "with 95%% CI and the 50-samples protocol; the published numbers beside)")  # fmt: skip
    p.add_argument("--batch-timeout", type=float, default=1800.0, metavar="SECONDS",
                   help="longest one complete() call may take; past it the batch and the "
                        "adapter's later samples fail (default 1800; 0 = no limit)")  # fmt: skip
    p.add_argument("--min-ok", type=float, default=0.5, metavar="FRACTION",
                   help="exit 1 when an adapter has fewer than this fraction of a split's "
                        "samples ok (default 0.5; none ok is always an error)")  # fmt: skip
    p.add_argument("--strict", action="store_true", help="exit 1 when any sample is not ok")
    p.add_argument("--no-isolate", action="store_true",
                   help="run the models in this process (default: each in a child process, so a "
                        "crash, exit or out-of-memory kill fails a batch, not the bench); "
                        "recorded in the provenance")  # fmt: skip
    p.add_argument("--no-verify", action="store_true",
                   help="score split files even when their recorded split name or sha256 "
                        "differs from their file name / manifest.json (recorded in the provenance)")  # fmt: skip
    p.add_argument("--json", action="store_true",
                   help="print a machine-readable summary on stdout (messages go to stderr)")  # fmt: skip
    add_executor_args(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from scdata.adapters.registry import AdapterLoadError, parse_adapter_args

    if args.list_adapters:
        return _list_adapters()
    if args.split_dir is None or args.out is None:
        return die("give SPLITDIR and --out REPORT (or --list-adapters)")
    if not args.adapters:
        return die("give at least one --adapter (e.g. --adapter partial --adapter oracle)")
    if args.no_plots and args.gallery:
        return die("--gallery draws figures: it does nothing with --no-plots")
    gallery = args.gallery if args.gallery is not None else (0 if args.no_plots else 1)
    if args.grasp:
        from scdata.grasp import require

        try:
            require()
        except RuntimeError as e:
            return die(str(e))
    from scdata.metrics.schema import ScoreConfig
    from scdata.runs.bench import (
        AdapterRef,
        BenchConfig,
        bench_json,
        headline_table,
        run_bench_report,
    )

    try:
        executor = executor_from_args(args)
        # by reference: built here (one process) or by each worker; the reference and its
        # arguments enter the fingerprint of the results
        adapters = [AdapterRef.of(ref, parse_adapter_args(kv)) for ref, kv in args.adapters]
        cfg = BenchConfig(
            splits=tuple(s.strip() for s in args.splits.split(",") if s.strip()),
            limit=args.limit,
            seed=args.seed,
            batch_size=args.batch_size,
            chunk_size=args.chunk_size,
            score=ScoreConfig(
                conventions=tuple(c.strip() for c in args.conventions.split(",")),
                mesh_method=args.mesh_method,
            ),
            gt_meshes=args.gt_meshes,
            gallery=gallery,
            save_completions=args.save_completions or args.grasp,
            resume=not args.no_resume,
            progress=not args.no_progress,
            batch_timeout_s=args.batch_timeout or None,
            isolate=not args.no_isolate,
            verify=not args.no_verify,
        )
        extras = None
        if args.grasp:
            from scdata.grasp.bench import grasp_report_extras

            extras = partial(grasp_report_extras, top_k=args.grasp_top_k, meshes=args.meshes,
                             support=args.grasp_support,
                             cache_dir=args.grasp_cache, executor=executor,
                             progress=not args.no_progress, resume=not args.no_resume,
                             figures=not args.no_plots, log=say)  # fmt: skip
        result, files = run_bench_report(adapters, args.split_dir, Path(args.out), cfg,
                                         log=say, executor=executor, report_extras=extras,
                                         table=args.table, figures=not args.no_plots)  # fmt: skip
    except AdapterLoadError as e:
        return die(str(e))
    except OSError as e:  # LockError (another run on --out), unwritable folder, full disk
        return die(e.strerror if e.filename is None and e.strerror else str(e))
    except ValueError as e:
        return die(str(e))
    problems = result.problems(args.min_ok, strict=args.strict)
    if args.json:
        print(json.dumps(to_jsonable(bench_json(result, files, problems)), indent=2))
    else:
        print(files["headline"])
        if args.grasp:
            print(headline_table(files["report_md"].read_text(), "**Grasp success"))
        print(f"report: {files['report_html']}")
        if "table1_md" in files:
            print(f"table 1: {files['table1_md']} ({files['table1_csv'].name})")
    for pr in problems:
        print(f"scdata: error: {pr}", file=sys.stderr)
    return 1 if problems else 0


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


def say(m: str) -> None:
    info(m)

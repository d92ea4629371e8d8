"""``scdata demo``: the whole job on the built-in objects, in a few minutes on 2 cores.

Render the built-in procedural objects at a subset of the protocol's 726 views (default
``every:12``: 61 views per object), split them, benchmark the built-in adapters (partial,
oracle, mirror, extrude, voxel-fill) on train_views / holdout_views / holdout_models, and write
the report. Every step is resumable: rerunning the command reuses what is there.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from scdata.cli.common import die

DEMO_ADAPTERS = ("partial", "oracle", "mirror", "extrude", "voxel-fill")
DEFAULT_VIEWS = "every:12"
DEFAULT_LIMIT = 120


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "demo",
        help="render, split and benchmark the built-in objects; print where the report is",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", default="scdata-demo", help="demo folder (default ./scdata-demo)")
    p.add_argument("--views", default=DEFAULT_VIEWS,
                   help=f"view subset (default {DEFAULT_VIEWS}; 'protocol' = all 726, slow)")  # fmt: skip
    p.add_argument("--limit", type=int, default=DEFAULT_LIMIT,
                   help=f"samples per split benchmarked, seeded subset (default {DEFAULT_LIMIT}; 0 = all)")  # fmt: skip
    p.add_argument("--renderer", default="auto", choices=["auto", "osmesa", "egl", "raycast"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    return run_demo(
        Path(args.out),
        views=args.views,
        limit=args.limit or None,
        renderer=args.renderer,
        seed=args.seed,
        progress=not args.no_progress,
    )


def run_demo(
    out: Path,
    views: str = DEFAULT_VIEWS,
    limit: int | None = DEFAULT_LIMIT,
    renderer: str = "auto",
    seed: int = 0,
    progress: bool = True,
    objects: list[str] | None = None,
    adapters: tuple[str, ...] = DEMO_ADAPTERS,
    split_config: Any = None,
) -> int:
    """The demo as a function (``objects``: a subset of the built-in names; ``split_config``: a
    :class:`scdata.splits.SplitConfig`, default ``SplitConfig(seed=seed)``). Returns the exit code."""
    from scdata.adapters.registry import load_adapter
    from scdata.bench import BenchConfig, run_bench
    from scdata.render.pipeline import RenderConfig, builtin_sources, render_objects
    from scdata.report.html import write_report
    from scdata.splits.assign import SplitConfig, SplitError
    from scdata.splits.writer import make_splits

    def say(m: str) -> None:
        print(m, file=sys.stderr)

    t0 = time.perf_counter()
    shards, splits, report = out / "shards", out / "splits", out / "report"
    try:
        sources = builtin_sources(objects)
        say(f"[1/3] rendering {len(sources)} built-in objects at views {views!r} into {shards}")
        summary = render_objects(sources, shards, RenderConfig(renderer=renderer, views=views,
                                 seed=seed), progress=progress, log=say)  # fmt: skip
        say(summary.text())
        if summary.failed:
            return die(f"{len(summary.failed)} object(s) failed to render", 1)
        say(f"[2/3] splitting into {splits}")
        make_splits(shards, splits, split_config or SplitConfig(seed=seed))
        say(
            f"[3/3] benchmarking {', '.join(adapters)}"
            + (f" on a seeded subset of {limit} samples per split" if limit else "")
        )
        cfg = BenchConfig(limit=limit, seed=seed, progress=progress)
        result = run_bench([load_adapter(a) for a in adapters], splits, report, cfg, log=say)
        files = write_report(result, log=say)
    except (OSError, ValueError, SplitError) as e:
        return die(str(e), 1)
    from scdata.cli.bench import _table

    print(_table(files))
    print(f"\ndemo done in {time.perf_counter() - t0:.0f} s; report: {files['report_html']}")
    print(f"(also {files['report_md']}; scores in {files['scores']})")
    return 0

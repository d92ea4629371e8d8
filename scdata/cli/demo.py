"""``scdata demo``: the verb of :mod:`scdata.runs.demo`, whose docstring (what the demo does)
is the verb's description."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from scdata.cli.common import add_seed, die
from scdata.runs import demo as demo_run
from scdata.runs.demo import DEFAULT_LIMIT, DEFAULT_VIEWS, run_demo


def _description() -> str | None:
    """:mod:`scdata.runs.demo`'s docstring, naming the verb (None where docstrings are stripped,
    ``python -OO``)."""
    doc = demo_run.__doc__
    return None if doc is None else "``scdata demo``" + doc.removeprefix("The demo")


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "demo",
        help="render, split and benchmark the built-in objects; print where the report is",
        description=_description(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", default="scdata-demo", help="demo folder (default ./scdata-demo)")
    p.add_argument("--views", default=DEFAULT_VIEWS,
                   help=f"view subset (default {DEFAULT_VIEWS}; 'protocol' = all 726, slow)")  # fmt: skip
    p.add_argument("--limit", type=int, default=DEFAULT_LIMIT,
                   help=f"samples per split benchmarked, seeded subset (default {DEFAULT_LIMIT}; 0 = all)")  # fmt: skip
    p.add_argument("--renderer", default="auto", choices=["auto", "osmesa", "egl", "raycast"])
    add_seed(p)
    p.add_argument("--hypernet-steps", type=int, default=0,
                   help="also train the tiny hypernetwork this many steps and benchmark it "
                        "(needs torch; default 0: off)")  # fmt: skip
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        res = run_demo(
            Path(args.out),
            views=args.views,
            limit=args.limit or None,
            renderer=args.renderer,
            seed=args.seed,
            progress=not args.no_progress,
            hypernet_steps=args.hypernet_steps,
        )
    except (OSError, ValueError) as e:
        return die(str(e), 1)
    print(res.headline)
    print(f"\ndemo done in {res.seconds:.0f} s; report: {res.files['report_html']}")
    print(f"(also {res.files['report_md']}; scores in {res.files['scores']})")
    return 0

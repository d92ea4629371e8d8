"""``scdata verify PATH``: recompute hashes, check the schema, find truncated or corrupt files."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "verify", help="check a split folder, shard folder or file; non-zero exit on any problem"
    )
    p.add_argument("path", help="split folder (with manifest.json), shard folder or one .h5 file")
    p.add_argument("--json", action="store_true",
                   help="print {path, ok, problems: [{file, dataset, message}]} on stdout")  # fmt: skip
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from scdata.splits.inspect import verify

    problems = verify(args.path)
    if args.json:
        rec = {"path": args.path, "ok": not problems, "problems": [asdict(p) for p in problems]}
        print(json.dumps(rec, indent=2))
    for pr in problems:
        print(f"PROBLEM {pr}", file=sys.stderr)
    if problems:
        print(f"{args.path}: {len(problems)} problem(s)", file=sys.stderr)
        return 1
    print(f"{args.path}: OK", file=sys.stderr if args.json else sys.stdout)
    return 0

"""``scdata info PATH``: summarise a shard folder, a split folder or one file."""

from __future__ import annotations

import argparse
import sys
from typing import Any


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "info", help="summarise shards or splits (counts, objects, flags, conventions, sizes)"
    )
    p.add_argument("path", help="shard folder, split folder, or one .h5 file")
    p.add_argument("--json", action="store_true", help="machine-readable JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json

    from scdata.splits.inspect import format_info, info

    try:
        d = info(args.path)
    except (OSError, ValueError, KeyError) as e:
        print(f"scdata info: error: {e}", file=sys.stderr)
        return 1
    print(json.dumps(d, indent=1) if args.json else format_info(d))
    return 0

"""``scdata split SHARDS --out DIR``: assign objects and views to the four splits and write them."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from scdata.cli.common import add_seed


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "split",
        help="assign objects/views to train_views, holdout_views, holdout_models, val",
        description=(
            "Write train_views.h5, holdout_views.h5, holdout_models.h5, val.h5, manifest.json, "
            "split.json and split.yaml into --out. See docs/SPLITS.md."
        ),
    )
    p.add_argument("shards", help="folder of shard files (*.h5)")
    p.add_argument("--out", required=True, help="output folder")
    add_seed(p, what="split seed")
    p.add_argument(
        "--list",
        dest="list_file",
        default=None,
        help="split list: USN's YAML (names or its built split), the four-key JSON, or a "
        "folder of Varley's per-split view text files",
    )
    p.add_argument(
        "--as-published",
        action="store_true",
        help="keep the list exactly as published, defects included (names listed twice, "
        "objects in train and holdout, an inverted view ratio); every defect is recorded in "
        "manifest.json, scdata info and the header of every score summary and report",
    )
    p.add_argument(
        "--holdout-fraction",
        type=float,
        default=0.25,
        help="share of objects held out (all views) when no list names them (default 0.25)",
    )
    p.add_argument(
        "--train-view-fraction",
        type=float,
        default=0.8,
        help="share of a training object's views in train_views (default 0.8)",
    )
    p.add_argument(
        "--val-objects",
        type=int,
        default=4,
        help="training objects whose views all go to val (default 4; 0: no validation "
        "split, val.h5 is written empty)",
    )
    p.add_argument(
        "--apply-varley-filter",
        action="store_true",
        help="exclude views failing Varley's filter (listed as excluded in the manifest)",
    )
    p.add_argument(
        "--allow-duplicates",
        action="store_true",
        help="accept the same mesh (same content hash) under two names",
    )
    p.add_argument(
        "--conventions",
        default=None,
        help="comma-separated grid conventions to copy (default: all the shards share)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace files in --out named like split outputs that scdata did not write",
    )
    p.add_argument(
        "--grid-compression",
        choices=["gzip", "none"],
        default="gzip",
        help="how split files store the grids: gzip (default, smaller) or none (faster reads, "
        "larger files; see docs/SPLITS.md)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from scdata.shard import ShardError
    from scdata.splits.assign import SplitConfig, SplitError
    from scdata.splits.writer import make_splits

    try:
        cfg = SplitConfig(
            seed=args.seed,
            holdout_fraction=args.holdout_fraction,
            train_view_fraction=args.train_view_fraction,
            n_val_objects=args.val_objects,
            apply_varley_filter=args.apply_varley_filter,
            allow_duplicates=args.allow_duplicates,
            as_published=args.as_published,
        )
        convs = args.conventions.split(",") if args.conventions else None
        manifest = make_splits(
            args.shards,
            args.out,
            cfg,
            args.list_file,
            convs,
            force=args.force,
            grid_compression=args.grid_compression,
        )
    except (SplitError, ShardError, OSError, ValueError) as e:  # OSError: LockError, I/O
        print(f"scdata split: error: {e}", file=sys.stderr)
        return 1
    import json

    m = json.loads(manifest.read_text())
    for s, meta in m["splits"].items():
        print(f"{s:15s} {meta['n_samples']:8d} samples  {meta['n_objects']:5d} objects")
    if m["splits"].get("val", {}).get("n_samples", 1) == 0:
        why = "kept as published" if args.as_published else "--val-objects 0"
        print(f"val.h5 is empty: no validation split ({why})")
    print(f"excluded: {len(m['excluded'])}; manifest: {manifest}")
    for d in m.get("defects", []):
        print(f"kept as published: {d['message']}")
    return 0

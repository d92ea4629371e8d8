"""``scdata export SPLIT|COMPLETIONS --format ply|pcd|npz``: clouds a viewer opens."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from scdata.cli.common import die
from scdata.cli.logs import LOGGER


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "export",
        help="write a split's clouds or completions as PLY / PCD / NPZ for a viewer",
        description=(
            "Export the partial inputs and ground truth of a split file, or completions (an "
            ".h5 / .npz file or a folder, as `scdata score` reads them), in the camera frame "
            "(metres), as PLY or PCD files (OUT/<kind>/<object>/<view id>.<ext>) or one NPZ per "
            "kind. Confidence becomes a viridis colour and a `confidence` scalar field."
        ),
        epilog=(
            "examples:\n"
            "  scdata export splits/holdout_models.h5 --out clouds/ --format ply --limit 10\n"
            "  scdata export report/completions/mirror/holdout_models --split "
            "splits/holdout_models.h5 --out clouds/ --format pcd"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("source", help="a split file (.h5 written by `scdata split`) or completions")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--format", choices=("ply", "pcd", "npz"), default="ply",
                   help="file format (default: ply)")  # fmt: skip
    p.add_argument("--what", default="partial,gt",
                   help="for a split: partial, gt or both (default: partial,gt)")  # fmt: skip
    p.add_argument("--split", default=None,
                   help="for completions: the split file that places grids and non-camera "
                        "frames (default: none; camera-frame points and meshes only)")  # fmt: skip
    p.add_argument("--frame", choices=("camera", "object", "normalized"), default=None,
                   help="declared frame of the completions (default: camera, or the file's)")  # fmt: skip
    p.add_argument("--normalization", choices=("partial_bbox", "gt_bbox"), default=None,
                   help="for --frame normalized (default: none)")  # fmt: skip
    p.add_argument("--grid-convention", default=None,
                   help="convention of grid completions (default: the file's)")  # fmt: skip
    p.add_argument("--samples", default=None,
                   help="comma-separated sample ids (default: all)")  # fmt: skip
    p.add_argument("--limit", type=int, default=None, help="at most N samples (default: all)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _is_split(path: Path) -> bool:
    if not (path.is_file() and path.suffix.lower() in (".h5", ".hdf5")):
        return False
    import h5py

    from scdata.splits.reader import SPLIT_FORMAT

    try:
        with h5py.File(path, "r") as f:
            return f.attrs.get("format") == SPLIT_FORMAT
    except OSError:
        return False


def run(args: argparse.Namespace) -> int:
    from scdata.completion import CompletionError
    from scdata.export import export_completions, export_split

    src = Path(args.source)
    if not src.exists():
        return die(f"{src}: no such file or folder")
    samples = [s.strip() for s in args.samples.split(",") if s.strip()] if args.samples else None
    try:
        if _is_split(src):
            kinds = [k.strip() for k in args.what.split(",") if k.strip()]
            summary = export_split(src, args.out, args.format, kinds, samples, args.limit,
                                   progress=not args.no_progress)  # fmt: skip
        else:
            from scdata.runs.completions import open_completions

            comps = open_completions(src, frame=args.frame, normalization=args.normalization,
                                     grid_convention=args.grid_convention)  # fmt: skip
            with comps:
                summary = export_completions(comps, args.out, args.format, args.split, samples,
                                             args.limit, progress=not args.no_progress)  # fmt: skip
    except (CompletionError, KeyError, ValueError, OSError) as e:
        return die(str(e).strip("'\""))
    print(summary.text())
    for sid, why in summary.skipped[:20]:
        LOGGER.warning("skipped %s: %s", sid, why)
    return 0

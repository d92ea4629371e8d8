"""``scdata import varley DIR --out SHARDS``: bring the original data layout into shards."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from scdata.cli.common import add_seed


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser("import", help="import existing data into scdata shards")
    sub = p.add_subparsers(dest="source", metavar="SOURCE", required=True)
    v = sub.add_parser(
        "varley",
        help="the original Varley et al. layout (<object>/pointclouds/_r_p_y_pc.pcd + poses)",
        description="See scdata.splits.importers and docs/SPLITS.md for the layout and assumptions.",
    )
    v.add_argument("dir", help="root of the original data")
    v.add_argument("--out", required=True, help="output folder for the shards")
    v.add_argument(
        "--meshes", default=None, help="folder of meshes (<object>.<ext> or <object>/<file>)"
    )
    v.add_argument(
        "--cloud-shift",
        default="0,0,-1",
        help="shift Varley added to camera-frame clouds, subtracted on import (default 0,0,-1)",
    )
    v.add_argument(
        "--camera-pose-frame",
        choices=("gazebo", "opencv"),
        default="gazebo",
        help="frame of _camera_pose.npy (default: the Gazebo camera link)",
    )
    v.add_argument("--surface-points", type=int, default=16384)
    add_seed(v)
    v.add_argument("--objects", default=None, help="comma-separated subset of objects")
    v.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from scdata.splits.importers import ImportError_, VarleyImportConfig, import_varley

    try:
        shift = tuple(float(x) for x in args.cloud_shift.split(","))
        if len(shift) != 3:
            raise ValueError
    except ValueError:
        print(
            f"scdata import: error: --cloud-shift must be x,y,z, got {args.cloud_shift!r}",
            file=sys.stderr,
        )
        return 2
    try:
        cfg = VarleyImportConfig(
            cloud_shift=(shift[0], shift[1], shift[2]),
            camera_pose_frame=args.camera_pose_frame,
            n_surface_points=args.surface_points,
            seed=args.seed,
        )
        paths = import_varley(
            args.dir,
            args.out,
            cfg,
            meshes_dir=args.meshes,
            objects=args.objects.split(",") if args.objects else None,
        )
    except ImportError_ as e:
        print(f"scdata import: error: {e}", file=sys.stderr)
        return 1
    print(f"wrote {len(paths)} shard(s) to {args.out}")
    return 0

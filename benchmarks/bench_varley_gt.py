"""Per-view cost of Varley's corner rule: thinned corners (CornerSet) against all corners.

    python benchmarks/bench_varley_gt.py [MESH] [--views 30]

Both give the same grid (asserted per view); the ratio is measured in one run on one machine.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("mesh", nargs="?", default=None, help="a mesh file (default: built-in mug)")
    ap.add_argument("--views", type=int, default=30)
    ap.add_argument("--dims", type=int, default=256)
    args = ap.parse_args()

    from scdata.camera import transform_points
    from scdata.grids import GridSpec
    from scdata.groundtruth import sample_surface
    from scdata.mesh import from_trimesh, load_mesh
    from scdata.objects import get_builtin
    from scdata.views import protocol_views
    from scdata.voxelize import CornerSet, binvox_solid, corner_occupancy

    lm = load_mesh(args.mesh) if args.mesh else from_trimesh(get_builtin("mug").mesh(), "mug", "")
    t = time.perf_counter()
    occ = binvox_solid(lm.mesh, args.dims)
    t_solid = time.perf_counter() - t
    t = time.perf_counter()
    cs = CornerSet(occ)
    t_prep = time.perf_counter() - t
    pts, _ = sample_surface(lm.mesh, 4096, np.random.default_rng(0))
    views = protocol_views().views[:: max(1, 726 // args.views)][: args.views]
    fast = full = 0.0
    kept = []
    for v in views:
        T = v.camera_from_object()
        cam = transform_points(T, pts)
        front = cam[cam[:, 2] < np.median(cam[:, 2])]  # a partial-like half
        spec = GridSpec.varley(front)
        t = time.perf_counter()
        a = corner_occupancy(cs, T, spec)
        fast += time.perf_counter() - t
        t = time.perf_counter()
        b = corner_occupancy(occ, T, spec)
        full += time.perf_counter() - t
        assert np.array_equal(a, b)
        kept.append(len(cs.corners(cs.level_for(spec.voxel_size))))
    n = len(views)
    print(
        f"solid {args.dims}^3: {cs.n_filled} filled voxels, {t_solid:.2f} s; corner set {t_prep:.2f} s"
    )
    print(f"per view: thinned {1e3 * fast / n:.1f} ms ({np.mean(kept):.0f} corners), "
          f"all corners {1e3 * full / n:.1f} ms; ratio {full / fast:.1f}x, identical grids")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Compile scdata's numba loops now instead of at their first use.

numba compiles each loop the first time it is called and caches the machine code beside its
module (``cache=True``); later processes load it. A fresh checkout has no cache, so the first
processes to need a loop (in the test suite: every pytest worker at once) each spend seconds
compiling it. This script calls the loops through the public API on a tiny real workload (one
built-in object rendered at one view by the ray caster, its clouds scored, a grid
reconstructed), so the argument types are those scdata passes. ``scripts/bootstrap.sh test``
runs it on the core that ruff and mypy leave idle.

    python scripts/warm_numba.py          # prints the backends and the seconds it took
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> int:
    from scdata import kernels
    from scdata.grids import GridSpec, Occupancy
    from scdata.metrics import nn
    from scdata.metrics.points import nn_sq_distances, point_metrics
    from scdata.reconstruction import varley_mesh
    from scdata.render.pipeline import RenderConfig, builtin_sources, render_objects
    from scdata.shard import Shard
    from scdata.voxelize import CornerSet, corner_occupancy

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        cfg = RenderConfig(renderer="raycast", views="first:1", occupancy_resolution=256,
                           n_surface_points=2048)  # fmt: skip
        render_objects(builtin_sources(["soup_can"]), tmp, cfg, progress=False)
        with Shard(next(Path(tmp).glob("*.h5"))) as sh:
            partial = np.asarray(sh.partial_points(0), np.float64)
            gt = np.asarray(sh.surface_points(), np.float64)
    point_metrics(partial, gt)
    nn_sq_distances(partial, gt)
    grid = np.zeros((40, 40, 40), bool)
    grid[12:28, 12:28, 12:28] = True
    varley_mesh(grid, np.zeros(3), 0.005, np.argwhere(grid)[:50] * 0.005, "varley")
    # Varley's corner rule from boundary corners (a solid finer than 5.5 voxels per view voxel)
    c = (np.arange(48) + 0.5) / 48 - 0.5
    ball = (c[:, None, None] ** 2 + c[None, :, None] ** 2 + c[None, None, :] ** 2) <= 0.16
    solid = Occupancy(ball, GridSpec((-0.05,) * 3, 0.1 / 48, (48, 48, 48), "binvox", "drop",
                                     "object"), "filled", "warm-up")  # fmt: skip
    view = GridSpec((-0.06,) * 3, 6.0 * 0.1 / 48, (40, 40, 40), "warm-up", "drop_first")
    corner_occupancy(CornerSet(solid), np.eye(4), view)
    print(f"numba loops ready (kernels: {kernels.backend()}, nearest neighbours: "
          f"{nn.backend()}) in {time.perf_counter() - t0:.1f} s")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())

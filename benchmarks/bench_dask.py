"""Render throughput on Dask: a plain local run vs a LocalCluster of 1 and 2 workers, in one run.

    python benchmarks/bench_dask.py [--objects 4] [--views every:30] [--renderer raycast] [--repeat 2]

The clusters are started (and their workers warmed: imports, renderer) before the clock starts,
so the ratios compare steady-state throughput, not start-up. Prints the ratios and, from the
measured per-object time, a projection on paper for the full protocol (608 objects x 726 views)
on 100 workers. Objects are the unit of work (one task = one shard), so 608 objects on 100
workers take ceil(608 / 100) = 7 rounds of one object each.
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import tempfile
import time
from pathlib import Path

import trimesh


def meshes(folder: Path, n: int) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    shapes = [
        lambda: trimesh.creation.icosphere(4, 0.06),
        lambda: trimesh.creation.box((0.08, 0.05, 0.12)),
        lambda: trimesh.creation.cylinder(0.035, 0.1, sections=48),
        lambda: trimesh.creation.capsule(0.08, 0.03),
        lambda: trimesh.creation.annulus(0.02, 0.05, 0.06, sections=48),
        lambda: trimesh.creation.cone(0.05, 0.1, sections=48),
    ]
    for i in range(n):
        shapes[i % len(shapes)]().export(folder / f"obj{i}.ply")
    return folder


def _warm(renderer: str) -> str:
    from scdata.camera import Intrinsics
    from scdata.render.pipeline import worker_renderer

    return worker_renderer(renderer, Intrinsics.kinect()).name


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--objects", type=int, default=4)
    ap.add_argument("--views", default="every:30", help="view set per object (default every:30)")
    ap.add_argument("--renderer", default="raycast")
    ap.add_argument("--repeat", type=int, default=2, help="runs per setting; the best counts")
    args = ap.parse_args()

    from distributed import Client, LocalCluster

    from scdata.parallel import ExecutorSpec
    from scdata.render.pipeline import RenderConfig, render_objects, sources_from_paths
    from scdata.views import view_set_from_spec

    tmp = Path(tempfile.mkdtemp(prefix="bench_dask_"))
    try:
        src = sources_from_paths([meshes(tmp / "meshes", args.objects)])
        cfg = RenderConfig(renderer=args.renderer, views=args.views)
        n_views = len(view_set_from_spec(cfg.views))
        _warm(args.renderer)
        render_objects(src[:1], tmp / "warm", cfg, progress=False)  # warm the local process

        times: dict[str, float] = {}
        local: list[float] = []
        for rep in range(args.repeat):
            t0 = time.perf_counter()
            s = render_objects(src, tmp / f"local{rep}", cfg, progress=False)
            local.append(time.perf_counter() - t0)
            assert not s.failed, s.text()
        times["local (1 process)"] = min(local)
        tm = s.timings()
        fixed = (tm.load_s + tm.ground_truth_object_s + tm.write_s) / len(src)
        per_view_work = (tm.render_s + tm.backproject_s + tm.ground_truth_views_s) / (
            len(src) * n_views
        )
        for n in (1, 2):
            with (
                LocalCluster(
                    n_workers=n,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                ) as cluster,
                Client(cluster) as client,
            ):
                client.run(_warm, args.renderer)
                spec = ExecutorSpec(scheduler=cluster.scheduler_address)
                best = math.inf
                for rep in range(args.repeat):
                    t0 = time.perf_counter()
                    s = render_objects(
                        src, tmp / f"dask{n}_{rep}", cfg, progress=False, executor=spec
                    )
                    best = min(best, time.perf_counter() - t0)
                    assert not s.failed, s.text()
                times[f"dask LocalCluster, {n} worker(s)"] = best
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    import os

    base = times["local (1 process)"]
    print(
        f"render: {args.objects} objects x {n_views} views, renderer {args.renderer}, "
        f"{os.cpu_count()} CPU cores"
    )
    for k, t in times.items():
        print(
            f"  {k:32s} {t:7.2f} s  {args.objects * n_views / t:7.1f} views/s  "
            f"throughput vs local: {base / t:4.2f}x"
        )
    # The pipeline overlaps rendering and the per-view products (two threads), so the sum of
    # the stage times overstates a view's wall time; scale it to the measured wall time.
    work = fixed * len(src) + per_view_work * len(src) * n_views
    scale = base / work if work > 0 else 1.0
    per_obj_full = scale * (fixed + 726 * per_view_work)
    rounds = math.ceil(608 / 100)
    print("\nprojection on paper (from the local run's stage timings; not measured):")
    print(
        f"  per object: {scale * fixed:.2f} s fixed (load, ground truth, write) + "
        f"{scale * per_view_work * 1e3:.1f} ms per view -> one object at 726 views ~ "
        f"{per_obj_full:.0f} s"
    )
    print(
        f"  608 objects x 726 views = 441,408 views on 1 such machine: "
        f"~{608 * per_obj_full / 3600:.1f} h"
    )
    print(
        f"  on 100 workers (each like this machine, one object per task): "
        f"{rounds} rounds x {per_obj_full:.0f} s ~ {rounds * per_obj_full / 60:.0f} min "
        f"(+ cluster start and shared-file-system writes; ideal 608/100 = 6.08 rounds)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())

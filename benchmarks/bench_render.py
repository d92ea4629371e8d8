"""Render-pipeline throughput: the whole 726-view job against the bare renderer, per backend.

    python benchmarks/bench_render.py [--views protocol] [--backends osmesa,egl,raycast] [--repeats 3]

For each backend (each in its own process: one GL platform per process) and each mesh (a 50k-
face torus-knot-like mesh and, when ../shared/ycb exists, a 16k-face real scan), it reports:
bare depth renders/s (one renderer, new pose per frame), the whole job's views/s (render,
back-projection, ground truth, shard write), the job / bare ratio, the time split, peak
memory of the worker process, MB per shard, and the depth agreement with the ray caster
(median |dz| over pixels both hit, worst silhouette difference over 24 views). All figures in
one table from one run.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
#: The 16k-face YCB scan: ../shared/ycb next to the checkout (or next to its worktree folder).
YCB = next(
    (
        p
        for p in (
            HERE.parent.parent / "shared" / "ycb" / "006_mustard_bottle_textured.obj",
            HERE.parent.parent.parent / "shared" / "ycb" / "006_mustard_bottle_textured.obj",
        )
        if p.exists()
    ),
    HERE.parent.parent / "shared" / "ycb" / "006_mustard_bottle_textured.obj",
)


def make_50k_mesh(path: Path) -> Path:
    """A 50,000-face torus (250 x 100 sections), 0.18 m across, written as PLY."""
    m = trimesh.creation.torus(
        major_radius=0.065, minor_radius=0.025, major_sections=250, minor_sections=100
    )
    m.export(path)
    return path


def worker(
    backend: str, mesh_path: str, views: str, out_dir: str, repeats: int = 1
) -> dict[str, object]:
    from scdata.render.backends import create_renderer
    from scdata.render.pipeline import ObjectSource, RenderConfig, load_source, render_object
    from scdata.shard import write_shard
    from scdata.views import view_set_from_spec

    cfg = RenderConfig(renderer=backend, views=views)
    src = ObjectSource(Path(mesh_path).stem, path=mesh_path)
    renderer = create_renderer(backend, cfg.intrinsics)
    vs = view_set_from_spec(views)
    lm = load_source(src, cfg.load)
    renderer.set_mesh(lm.mesh)
    poses = [v.camera_from_object(cfg.camera_position) for v in vs]
    renderer.render_depth(poses[0])  # warm-up

    def bare_rate() -> float:
        t0 = time.perf_counter()
        for T in poses:
            renderer.render_depth(T)
        return len(poses) / (time.perf_counter() - t0)

    bare = bare_rate()

    # agreement with the ray caster (exact z-depth at pixel centres) on 24 spread views
    from scdata.render.backends import RaycastRenderer

    rc = RaycastRenderer(cfg.intrinsics)
    rc.set_mesh(lm.mesh)
    dz, sil = [], []
    for T in poses[:: max(1, len(poses) // 24)]:
        a, b = renderer.render_depth(T), rc.render_depth(T)
        both = (a > 0) & (b > 0)
        dz.append(np.abs(a[both] - b[both]))
        sil.append(float(((a > 0) != (b > 0)).mean()))
    median_dz = float(np.median(np.concatenate(dz)))

    # Bare renders and whole jobs alternate ``repeats`` times; the best of each is kept (the
    # run least disturbed by other work on a shared machine), so the ratio compares like with like.
    best: tuple[float, Any] | None = None
    for rep in range(repeats):
        if rep:
            bare = max(bare, bare_rate())
        t0 = time.perf_counter()
        content, t = render_object(src, cfg, renderer, vs)
        t1 = time.perf_counter()
        path = write_shard(Path(out_dir) / f"{src.name}.h5", content)
        t.write_s = time.perf_counter() - t1
        total = time.perf_counter() - t0
        shard_mb = os.path.getsize(path) / 1e6
        if best is None or total < best[0]:
            best = (total, t)
        path.unlink()  # (a rerun must not find it)
    assert best is not None
    total, t = best
    return {
        "backend": renderer.name,
        "mesh": f"{src.name} ({len(lm.mesh.faces)} faces)",
        "views": len(vs),
        "bare_views_per_s": bare,
        "job_views_per_s": len(vs) / total,
        "job_s": total,
        "split_s": {k: round(v, 2) for k, v in vars(t).items()},
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "shard_mb": shard_mb,
        "median_dz_vs_raycast_m": median_dz,
        "silhouette_diff_vs_raycast": max(sil),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--views", default="protocol")
    ap.add_argument("--backends", default="osmesa,egl,raycast")
    ap.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="bare renders and whole jobs alternate this many times; the best of each is kept",
    )
    ap.add_argument("--worker", nargs=3, metavar=("BACKEND", "MESH", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        w = args.worker
        print(json.dumps(worker(w[0], w[1], args.views, w[2], args.repeats)))
        return
    with tempfile.TemporaryDirectory() as tmp:
        meshes = [make_50k_mesh(Path(tmp) / "torus50k.ply")]
        if YCB.exists():
            meshes.append(YCB)
        rows = []
        for backend in args.backends.split(","):
            for mesh in meshes:
                proc = subprocess.run(
                    [
                        sys.executable,
                        __file__,
                        "--views",
                        args.views,
                        "--repeats",
                        str(args.repeats),
                        "--worker",
                        backend,
                        str(mesh),
                        tmp,
                    ],
                    capture_output=True,
                    text=True,
                )
                if proc.returncode != 0:
                    print(
                        f"{backend} on {mesh.name}: failed: {proc.stderr.strip().splitlines()[-1:]}"
                    )
                    continue
                rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    print(
        f"\nrender benchmark, {os.cpu_count()} CPUs, views={args.views}, best of "
        f"{args.repeats} alternating bare / job runs\n"
    )
    print(
        "| backend | mesh | views | bare views/s | job views/s | job/bare | job s | render | "
        "backproject | GT object | GT views | GT ms/view | compress ms/view (CPU) | write | peak RSS MB | shard MB | "
        "median dz vs raycast | silhouette diff |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        s = r["split_s"]
        assert isinstance(s, dict)
        gt_ms = 1e3 * float(s["ground_truth_views_s"]) / float(r["views"])  # type: ignore[arg-type]
        print(
            f"| {r['backend']} | {r['mesh']} | {r['views']} | {r['bare_views_per_s']:.1f} | {r['job_views_per_s']:.1f} | "
            f"{float(r['job_views_per_s']) / float(r['bare_views_per_s']):.2f} | {r['job_s']:.1f} | {s['render_s']} | "
            f"{s['backproject_s']} | {s['ground_truth_object_s']} | {s['ground_truth_views_s']} | {gt_ms:.2f} | "
            f"{1e3 * float(s['compress_cpu_s']) / float(r['views']):.2f} | {s['write_s']} | "
            f"{r['peak_rss_mb']:.0f} | {r['shard_mb']:.1f} | {r['median_dz_vs_raycast_m']:.1e} | "
            f"{r['silhouette_diff_vs_raycast']:.2%} |"
        )
    # issue 16's goals, as ratios of this run's figures
    for r in rows:
        s = r["split_s"]
        assert isinstance(s, dict)
        ratio = float(r["job_views_per_s"]) / float(r["bare_views_per_s"])
        gt_ms = 1e3 * float(s["ground_truth_views_s"]) / float(r["views"])  # type: ignore[arg-type]
        gt_cpu = 1e3 * float(s["ground_truth_views_cpu_s"]) / float(r["views"])  # type: ignore[arg-type]
        print(
            f"{r['backend']} {r['mesh']}: job/bare {ratio:.2f} (goal >= 0.90: {ratio / 0.9:.2f} of it); "
            f"ground truth {gt_ms:.2f} ms a view wall, {gt_cpu:.2f} ms CPU "
            f"(goal <= 1 ms: {gt_cpu:.2f}x the budget in CPU time)"
        )
    print(f"(ground-truth loops: {_kernel_backend()})")


def _kernel_backend() -> str:
    from scdata import kernels

    return kernels.backend()


if __name__ == "__main__":
    main()

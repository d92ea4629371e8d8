"""Scoring throughput: Jaccard (40^3) + chamfer L1/L2 + F-score, 16,384 vs 16,384 points.

    python benchmarks/bench_metrics.py [--samples 60] [--repeats 3]

Compares, in one run and on the same synthetic samples:

* ``scdata``: :func:`scdata.metrics.point_metrics` (one pair of pykdtree float64 queries gives
  chamfer L1/L2, F-score, Hausdorff) + :func:`scdata.metrics.jaccard` on a probability grid;
* ``open3d``: the straightforward version: ``PointCloud.compute_point_cloud_distance`` in both
  directions (including the numpy -> Open3D conversion) + numpy for chamfer, F-score, Jaccard.

Each configuration runs in a fresh subprocess with ``OMP_NUM_THREADS`` set (pykdtree and Open3D
use OpenMP, which reads it at start-up): 1 thread, 2 threads, and 2 single-threaded processes
side by side (how a joblib scorer over samples runs). Peak RSS before / after the timed loop
shows whether memory stays flat. Prints samples/s per configuration and the scdata / open3d
ratio, plus samples per CPU-second of the single-threaded runs (robust to other jobs sharing
the machine). Target (issue 4): >= 110 samples/s on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

N_POINTS = 16_384
TAU = 0.01
RES = 40


def make_sample(seed: int) -> tuple[NDArray[np.float64], NDArray[np.float64], Any, Any]:
    """Unit-normalised ellipsoid surface: gt points, a noisy partial-quality prediction, grids."""
    rng = np.random.default_rng(seed)
    axes = rng.uniform(0.2, 0.5, size=3)

    def surface(n: int) -> NDArray[np.float64]:
        v = rng.normal(size=(n, 3))
        return np.asarray(v / np.linalg.norm(v, axis=1, keepdims=True) * axes)

    gt = surface(N_POINTS)
    pred = surface(N_POINTS) * rng.uniform(0.95, 1.05) + rng.normal(scale=0.005, size=(N_POINTS, 3))
    c = (np.arange(RES) + 0.5) / RES - 0.5
    x, y, z = np.meshgrid(c, c, c, indexing="ij")
    r = (x / axes[0]) ** 2 + (y / axes[1]) ** 2 + (z / axes[2]) ** 2
    gt_grid = r <= 1.0
    prob = (1.0 / (1.0 + np.exp(8.0 * (r - 1.0)))).astype(np.float32)
    prob = np.clip(prob + rng.normal(scale=0.1, size=prob.shape).astype(np.float32), 0, 1)
    return gt, pred, gt_grid, prob


def score_scdata(gt: Any, pred: Any, gt_grid: Any, prob: Any) -> dict[str, float]:
    from scdata.metrics import jaccard, point_metrics

    s = point_metrics(pred, gt, taus=(TAU,))
    v = jaccard(prob, gt_grid)
    return {
        "cd_l1": s.chamfer_l1,
        "cd_l2": s.chamfer_l2,
        "fscore": s.fscores[0].fscore,
        "jaccard": v.jaccard,
    }


def score_open3d(gt: Any, pred: Any, gt_grid: Any, prob: Any) -> dict[str, float]:
    import open3d as o3d

    pp = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pred))
    pg = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(gt))
    d1 = np.asarray(pp.compute_point_cloud_distance(pg))  # Euclidean pred -> gt
    d2 = np.asarray(pg.compute_point_cloud_distance(pp))
    prec, rec = float((d1 < TAU).mean()), float((d2 < TAU).mean())
    occ = prob > 0.5
    return {
        "cd_l1": 0.5 * float(d1.mean() + d2.mean()),
        "cd_l2": float((d1**2).mean() + (d2**2).mean()),
        "fscore": 2 * prec * rec / (prec + rec) if prec + rec > 0 else 0.0,
        "jaccard": float((occ & gt_grid).sum() / (occ | gt_grid).sum()),
    }


def _maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def worker(mode: str, n_samples: int, repeats: int, seed0: int) -> dict[str, Any]:
    fn = score_scdata if mode == "scdata" else score_open3d
    samples = [make_sample(seed0 + i) for i in range(n_samples)]
    for s in samples[:3]:
        fn(*s)  # warm-up (imports, OpenMP pool)
    rss0 = _maxrss_mb()
    rates, cpu_rates = [], []
    results: list[dict[str, float]] = []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        results = [fn(*s) for s in samples]
        rates.append(n_samples / (time.perf_counter() - t0))
        cpu_rates.append(n_samples / (time.process_time() - c0))
    return {
        "mode": mode,
        "rate": float(np.median(rates)),
        "rates": rates,
        "cpu_rate": float(np.median(cpu_rates)),
        "rss_before_mb": rss0,
        "rss_after_mb": _maxrss_mb(),
        "results": results,
    }


def _spawn(mode: str, threads: int, n: int, repeats: int, seed0: int) -> subprocess.Popen[str]:
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    cmd = [sys.executable, __file__, "--worker", mode, "--samples", str(n)]
    cmd += ["--repeats", str(repeats), "--seed", str(seed0)]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, text=True)


def _collect(procs: list[subprocess.Popen[str]]) -> list[dict[str, Any]]:
    out = []
    for p in procs:
        stdout, _ = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(f"benchmark worker failed with exit code {p.returncode}")
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=60)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--worker", choices=["scdata", "open3d"], help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        print(json.dumps(worker(a.worker, a.samples, a.repeats, a.seed)))
        return

    print(f"{N_POINTS} pred pts vs {N_POINTS} gt pts, {RES}^3 grids, tau={TAU}; "
          f"{a.samples} samples x {a.repeats} repeats (median); cpu_count={os.cpu_count()}")  # fmt: skip
    table: dict[tuple[str, str], float] = {}
    ref: dict[str, list[dict[str, float]]] = {}
    for mode in ("scdata", "open3d"):
        for threads in (1, 2):
            (r,) = _collect([_spawn(mode, threads, a.samples, a.repeats, a.seed)])
            table[(mode, f"1 proc x {threads} thr")] = r["rate"]
            if threads == 1:
                table[(mode, "per CPU-second")] = r["cpu_rate"]
            ref.setdefault(mode, r["results"])
            print(f"  {mode:7s} 1 proc x {threads} thread(s): {r['rate']:7.1f} samples/s  "
                  f"(repeats {', '.join(f'{x:.1f}' for x in r['rates'])}; "
                  f"peak RSS {r['rss_before_mb']:.0f} -> {r['rss_after_mb']:.0f} MB)")  # fmt: skip
        # two single-threaded processes on disjoint halves, running at the same time
        half = a.samples // 2
        rs = _collect(
            [
                _spawn(mode, 1, half, a.repeats, a.seed),
                _spawn(mode, 1, half, a.repeats, a.seed + half),
            ]
        )
        rate = sum(r["rate"] for r in rs)
        table[(mode, "2 procs x 1 thr")] = rate
        print(f"  {mode:7s} 2 procs x 1 thread    : {rate:7.1f} samples/s")

    # the two implementations must agree before their speeds mean anything
    worst = 0.0
    for x, y in zip(ref["scdata"], ref["open3d"]):
        for k in x:
            worst = max(worst, abs(x[k] - y[k]))
    print(f"max |scdata - open3d| over all metrics and samples: {worst:.2e}")

    print("\nconfiguration        scdata/s  open3d/s  ratio")
    for cfg in ("1 proc x 1 thr", "1 proc x 2 thr", "2 procs x 1 thr", "per CPU-second"):
        s, o = table[("scdata", cfg)], table[("open3d", cfg)]
        print(f"{cfg:18s} {s:9.1f} {o:9.1f} {s / o:6.2f}x")
    two = table[("scdata", "2 procs x 1 thr")]
    ratio2 = two / table[("open3d", "2 procs x 1 thr")]
    print(
        f"goals (issue 16): 2 processes {two:.1f} samples/s / 150 = {two / 150:.2f}; "
        f"scdata / open3d {ratio2:.2f}x / 2.5 = {ratio2 / 2.5:.2f}"
    )
    best = max(v for (m, c), v in table.items() if m == "scdata" and c != "per CPU-second")
    cpu = table[("scdata", "per CPU-second")]
    print(f"best scdata wall-clock: {best:.1f} samples/s (target >= 110 on 2 cores: "
          f"{'met' if best >= 110 else 'NOT met'} here)")  # fmt: skip
    print(
        f"scdata per CPU-second x 2 cores = {2 * cpu:.1f} samples/s: the 2-core figure when the "
        "cores are not shared (wall-clock rates above drop when other jobs use the CPUs)"
    )


if __name__ == "__main__":
    main()

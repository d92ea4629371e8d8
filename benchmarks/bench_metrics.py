"""Scoring throughput: Jaccard (40^3) + chamfer L1/L2 + F-score, 16,384 vs 16,384 points.

    python benchmarks/bench_metrics.py [--samples 60] [--repeats 3] [--rounds 3]
    python benchmarks/bench_metrics.py --adverse   # compiled vs pykdtree NN on adverse clouds

Compares, in one run and on the same synthetic samples:

* ``scdata``: :func:`scdata.metrics.point_metrics` (both directional NN queries in one compiled
  call, :mod:`scdata.metrics.nn`, give chamfer L1/L2, F-score, Hausdorff) +
  :func:`scdata.metrics.jaccard` on a probability grid;
* ``pykdtree``: the same functions on their fallback path (``SCDATA_NO_NUMBA=1``: two pykdtree
  float64 queries, what scdata ran before issue 16), so the speed-up shows in the same run;
* ``open3d``: the straightforward version: ``PointCloud.compute_point_cloud_distance`` in both
  directions (including the numpy -> Open3D conversion) + numpy for chamfer, F-score, Jaccard.

Each configuration runs in a fresh subprocess with ``OMP_NUM_THREADS`` set (pykdtree and Open3D
use OpenMP, which reads it at start-up; scdata's compiled path is single-threaded): 1 thread,
2 threads, and 2 single-threaded processes side by side (how a joblib scorer over samples runs:
loky limits each worker's OpenMP threads the same way). Peak RSS before / after the timed loop
shows whether memory stays flat. Prints samples/s per configuration and the scdata / open3d
ratio, plus samples per CPU-second of the single-threaded runs (robust to other jobs sharing
the machine), and the goal row of issue 16: 2 processes >= 150 samples/s and >= 2.5x Open3D,
both measured in this run.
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
MODES = ("scdata", "pykdtree", "open3d")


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


def adverse_cases() -> None:
    """The compiled NN queries against the pykdtree path on clouds unlike the benchmark's.

    In one process, alternately, best of 3: both directions of 16,384 vs 16,384 points (unless
    named), the distances checked equal.
    """
    from scdata.metrics import nn

    rng = np.random.default_rng(0)
    axes = np.array([0.3, 0.4, 0.2])

    def surf(n: int) -> NDArray[np.float64]:
        v = rng.normal(size=(n, 3))
        return np.asarray(v / np.linalg.norm(v, axis=1, keepdims=True) * axes)

    n = N_POINTS
    gt = surf(n)
    cases = {
        "benchmark-like surfaces": (surf(n) * 1.03 + rng.normal(scale=0.005, size=(n, 3)), gt),
        "pred uniform in the box": (rng.uniform(-0.5, 0.5, size=(n, 3)), gt),
        "pred 2,048 points": (surf(2048) + rng.normal(scale=0.005, size=(2048, 3)), gt),
        "1% outliers at 10x": (
            np.concatenate([surf(n - n // 100), rng.normal(size=(n // 100, 3)) * 10]),
            gt,
        ),
        "pred shifted by 0.2": (surf(n) + np.array([0.2, 0.0, 0.0]), gt),
        "pred collapsed to a point": (np.zeros((n, 3)), gt),
        "pred half collapsed": (np.concatenate([np.zeros((n // 2, 3)), surf(n // 2)]), gt),
        "pred a 1e-3 blob": (rng.normal(scale=1e-3, size=(n, 3)), gt),
        "two gaussian blobs": (rng.normal(size=(n, 3)) * 0.1, rng.normal(size=(n, 3)) * 0.1),
    }
    nn.both_directions(gt, gt)  # compile / load the cache
    print(
        f"\nadverse clouds, compiled ({nn.backend()}) vs pykdtree path, both directions, best of 3:"
    )
    for name, (p, g) in cases.items():
        p, g = np.ascontiguousarray(p, dtype=np.float64), np.ascontiguousarray(g, dtype=np.float64)
        tn, to = [], []
        for _ in range(3):
            t = time.perf_counter()
            a = nn.both_directions(p, g)
            tn.append(time.perf_counter() - t)
            t = time.perf_counter()
            b = nn.pykdtree_both_directions(p, g)
            to.append(time.perf_counter() - t)
        same = all(np.array_equal(np.sort(a[i]), np.sort(b[i])) for i in (0, 1))
        print(f"  {name:26s} {min(tn) * 1e3:8.2f} ms vs {min(to) * 1e3:8.2f} ms  "
              f"{min(to) / min(tn):7.2f}x  {'equal' if same else 'DIFFERENT'}")  # fmt: skip


def _maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def worker(mode: str, n_samples: int, repeats: int, seed0: int) -> dict[str, Any]:
    fn = score_open3d if mode == "open3d" else score_scdata
    if mode == "scdata":
        from scdata.metrics import nn

        if nn.backend() != "numba":
            raise RuntimeError("scdata's compiled NN path is not available (numba missing?)")
    samples = [make_sample(seed0 + i) for i in range(n_samples)]
    for s in samples[:3]:
        fn(*s)  # warm-up (imports, compiled code, OpenMP pool)
    rss0 = _maxrss_mb()
    # wait for the parent's "go": processes that run side by side start timing together
    print("ready", flush=True)
    sys.stdin.readline()
    rates, cpu_rates = [], []
    results: list[dict[str, float]] = []
    start = time.monotonic()  # system-wide clock: comparable across the worker processes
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
        "start": start,
        "stop": time.monotonic(),
        "scored": n_samples * repeats,
        "rss_before_mb": rss0,
        "rss_after_mb": _maxrss_mb(),
        "results": results,
    }


def _run(
    mode: str, threads: int, parts: list[tuple[int, int]], repeats: int
) -> list[dict[str, Any]]:
    """Run one worker per ``(n_samples, seed0)`` part at the same time; their reports."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    env.pop("SCDATA_NO_NUMBA", None)
    if mode == "pykdtree":
        env["SCDATA_NO_NUMBA"] = "1"  # scdata's fallback: the pre-issue-16 pykdtree path
    procs = []
    for n, seed0 in parts:
        cmd = [sys.executable, __file__, "--worker", mode, "--samples", str(n)]
        cmd += ["--repeats", str(repeats), "--seed", str(seed0)]
        procs.append(
            subprocess.Popen(cmd, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        )
    for p in procs:  # every worker has its samples and is warm ...
        assert p.stdout is not None
        if p.stdout.readline().strip() != "ready":
            raise RuntimeError(f"benchmark worker ({mode}) failed before timing")
    for p in procs:  # ... then all start timing at once
        assert p.stdin is not None
        p.stdin.write("go\n")
        p.stdin.flush()
    out = []
    for p in procs:
        stdout, _ = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(f"benchmark worker ({mode}) failed with exit code {p.returncode}")
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    return out


def _together_rate(reports: list[dict[str, Any]]) -> float:
    """Samples scored by all the workers / the wall time from the first start to the last stop."""
    wall = max(r["stop"] for r in reports) - min(r["start"] for r in reports)
    return sum(r["scored"] for r in reports) / wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=60)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds of the goal row")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--adverse", action="store_true", help="only the adverse-cloud comparison")
    ap.add_argument("--worker", choices=MODES, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        print(json.dumps(worker(a.worker, a.samples, a.repeats, a.seed)))
        return
    if a.adverse:
        adverse_cases()
        return

    print(f"{N_POINTS} pred pts vs {N_POINTS} gt pts, {RES}^3 grids, tau={TAU}; "
          f"{a.samples} samples x {a.repeats} repeats (median); cpu_count={os.cpu_count()}")  # fmt: skip
    table: dict[tuple[str, str], float] = {}
    ref: dict[str, list[dict[str, float]]] = {}
    for mode in MODES:
        for threads in (1, 2):
            (r,) = _run(mode, threads, [(a.samples, a.seed)], a.repeats)
            table[(mode, f"1 proc x {threads} thr")] = r["rate"]
            if threads == 1:
                table[(mode, "per CPU-second")] = r["cpu_rate"]
            ref.setdefault(mode, r["results"])
            print(f"  {mode:8s} 1 proc x {threads} thread(s): {r['rate']:7.1f} samples/s  "
                  f"(repeats {', '.join(f'{x:.1f}' for x in r['rates'])}; "
                  f"peak RSS {r['rss_before_mb']:.0f} -> {r['rss_after_mb']:.0f} MB)")  # fmt: skip

    # the implementations must agree before their speeds mean anything
    for other in ("pykdtree", "open3d"):
        worst = 0.0
        for x, y in zip(ref["scdata"], ref[other]):
            for k in x:
                worst = max(worst, abs(x[k] - y[k]))
        print(f"max |scdata - {other}| over all metrics and samples: {worst:.2e}")

    # The goal row: two single-threaded processes on disjoint halves, started together, rate =
    # samples / wall time of both. Rounds interleave the modes so that other jobs on the machine
    # slow all of them alike; the goal uses the medians over rounds.
    half = a.samples // 2
    parts = [(half, a.seed), (a.samples - half, a.seed + half)]
    two: dict[str, list[float]] = {m: [] for m in MODES}
    for i in range(a.rounds):
        for mode in MODES:
            two[mode].append(_together_rate(_run(mode, 1, parts, a.repeats)))
        print(f"  round {i + 1}, 2 procs x 1 thread: "
              + ", ".join(f"{m} {two[m][-1]:.1f}" for m in MODES)
              + f" samples/s; scdata / open3d {two['scdata'][-1] / two['open3d'][-1]:.2f}x")  # fmt: skip
    for mode in MODES:
        table[(mode, "2 procs x 1 thr")] = float(np.median(two[mode]))

    print("\nconfiguration        scdata/s  pykdtree/s  open3d/s  vs pykdtree  vs open3d")
    for cfg in ("1 proc x 1 thr", "1 proc x 2 thr", "2 procs x 1 thr", "per CPU-second"):
        s, k, o = (table[(m, cfg)] for m in MODES)
        print(f"{cfg:18s} {s:9.1f} {k:11.1f} {o:9.1f} {s / k:11.2f}x {s / o:9.2f}x")
    rate2 = table[("scdata", "2 procs x 1 thr")]
    ratio2 = float(np.median([x / y for x, y in zip(two["scdata"], two["open3d"])]))
    met = rate2 >= 150 and ratio2 >= 2.5
    print(
        f"goal row (issue 16), 2 processes, median of {a.rounds} rounds: {rate2:.1f} samples/s "
        f"/ 150 = {rate2 / 150:.2f}; scdata / open3d {ratio2:.2f}x / 2.5 = {ratio2 / 2.5:.2f} "
        f"({'met' if met else 'NOT met'} in this run; best round {max(two['scdata']):.1f} "
        "samples/s)"
    )
    cpu = table[("scdata", "per CPU-second")]
    print(
        f"scdata per CPU-second x 2 cores = {2 * cpu:.1f} samples/s: the 2-core figure when the "
        "cores are not shared (wall-clock rates above drop when other jobs use the CPUs)"
    )


if __name__ == "__main__":
    main()

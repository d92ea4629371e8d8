"""The seed's sampler (scdata.adapters.sampling) and farthest point sampling, timed in one run.

    python benchmarks/bench_sampler.py [--n-points 100000] [--repeats 3] [--skip-slow-fps]

Sampler: full runs of :func:`scdata.adapters.sampling.sample_implicit` (N start points, or 2N
for the "code" variant, 20 iterations, then FPS to 16,384) per second ("samples/s": one sample
= one point cloud), both variants, on

* an analytic surface occupancy (a sphere shell ``g = sigmoid(40 (0.08 - ||x| - 0.4|))``) as a
  numpy function with its analytic gradient, as a numpy function with central finite
  differences (7 evaluations per point per iteration), and as a torch function (autograd);
* a small torch MLP, 3 -> 32 -> 32 -> 1 with LeakyReLU(0.2) and a sigmoid (random weights,
  seeded; the seed's implicit function has this shape), its output bias shifted so that 20% of
  the start points clear the threshold (so that points are kept and FPS runs).

The "paper" variant uses step 0.002 on the analytic shell (a plain gradient step must match the
function's slope, see tests/adapters/test_sampling.py) and the default 0.1 on the MLP; "code"
uses Adam with the default lr 0.1. Kept / selected counts are printed so that runs where little
is kept (so FPS is cheap) can be told apart. The numpy-analytic rows also show the share of the
run spent inside the user's fn + grad (the rest is the sampler and FPS).

FPS: 1e5 -> 16,384 points of a unit-sphere surface, fpsample bucket (h=7) / fpsample exact /
fpsample npdu (heuristic) / Open3D, with ratios to bucket. Medians of ``--repeats`` runs
(the slow exact and Open3D methods run once).
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from dataclasses import replace
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import expit

from scdata.adapters.sampling import SamplerConfig, SampleResult, initial_points, sample_implicit
from scdata.fps import farthest_point_sample

K, W, R = 40.0, 0.08, 0.4


def shell(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(expit(K * (W - np.abs(np.linalg.norm(x, axis=1) - R))))


def shell_grad(x: NDArray[np.float64]) -> NDArray[np.float64]:
    n = np.linalg.norm(x, axis=1)
    d = n - R
    g = expit(K * (W - np.abs(d)))
    return np.asarray((g * (1 - g) * -K * np.sign(d) / np.maximum(n, 1e-12))[:, None] * x)


def torch_shell() -> Callable[[Any], Any]:
    import torch

    def f(x: Any) -> Any:
        return torch.sigmoid(K * (W - (torch.linalg.norm(x, dim=1) - R).abs()))

    return f


def torch_mlp(start: NDArray[np.float64]) -> Any:
    """Random MLP (seeded) whose output bias is shifted so that 20% of ``start`` clears 0.85."""
    import torch

    torch.manual_seed(0)
    last = torch.nn.Linear(32, 1)
    net = torch.nn.Sequential(
        torch.nn.Linear(3, 32),
        torch.nn.LeakyReLU(0.2),
        torch.nn.Linear(32, 32),
        torch.nn.LeakyReLU(0.2),
        last,
        torch.nn.Sigmoid(),
    )
    with torch.no_grad():
        logits = net[:-1](torch.as_tensor(start, dtype=torch.float32)).ravel()
        last.bias.add_(float(np.log(0.85 / 0.15)) - float(torch.quantile(logits, 0.8)))
    return net


class Timed:
    """Wraps a numpy callable and accumulates the seconds spent inside it."""

    def __init__(self, f: Callable[[NDArray[np.float64]], NDArray[np.float64]]) -> None:
        self.f = f
        self.seconds = 0.0

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        t = time.perf_counter()
        try:
            return self.f(x)
        finally:
            self.seconds += time.perf_counter() - t


def time_runs(run: Callable[[], SampleResult], repeats: int) -> tuple[float, SampleResult]:
    times = []
    res = run()  # warm-up (imports, torch kernels)
    for _ in range(repeats):
        t = time.perf_counter()
        res = run()
        times.append(time.perf_counter() - t)
    return float(np.median(times)), res


def bench_sampler(n_points: int, repeats: int) -> None:
    try:
        import torch

        has_torch = True
        torch_info = f"torch {torch.__version__}, {torch.get_num_threads()} threads"
    except ImportError:
        has_torch = False
        torch_info = "torch not installed: torch rows skipped"
    print(f"\n== sampler, N = {n_points:,}, 20 iterations, FPS -> 16,384 ({torch_info})")
    base = SamplerConfig(n_points=n_points)
    rows: list[tuple[str, str, float, SampleResult, str]] = []
    for variant in ("paper", "code"):
        cfg = replace(base, variant=variant)
        cfg_shell = replace(cfg, step=0.002) if variant == "paper" else cfg
        f_t, g_t = Timed(shell), Timed(shell_grad)

        f_t.seconds = g_t.seconds = 0.0
        sec, res = time_runs(partial(sample_implicit, f_t, cfg_shell, g_t), repeats)
        share = (f_t.seconds + g_t.seconds) / ((repeats + 1) * sec)
        rows.append((variant, "shell numpy analytic grad", sec, res, f"fn+grad {share:.0%}"))
        sec, res = time_runs(partial(sample_implicit, shell, cfg_shell), repeats)
        rows.append((variant, "shell numpy finite diff.", sec, res, ""))
        if has_torch:
            ft = torch_shell()
            sec, res = time_runs(partial(sample_implicit, ft, cfg_shell), repeats)
            rows.append((variant, "shell torch autograd", sec, res, ""))
            net = torch_mlp(initial_points(cfg))
            sec, res = time_runs(partial(sample_implicit, net, cfg), repeats)
            rows.append((variant, "MLP 3-32-32-1 torch", sec, res, ""))

    ref = {v: s for v, name, s, _, _ in rows if name.startswith("shell numpy analytic")}
    print(
        f"{'variant':7s} {'function':28s} {'s/run':>7s} {'samples/s':>9s} {'x analytic':>10s} "
        f"{'kept':>10s} {'selected':>9s} {'out':>6s}  note"
    )
    for variant, name, sec, res, note in rows:
        print(
            f"{variant:7s} {name:28s} {sec:7.3f} {1 / sec:9.2f} {sec / ref[variant]:10.2f} "
            f"{res.n_kept_total:10,d} {res.n_selected:9,d} {len(res.points):6,d}  {note}"
        )


def bench_fps(repeats: int, skip_slow: bool) -> None:
    n, k = 100_000, 16_384
    rng = np.random.default_rng(0)
    v = rng.normal(size=(n, 3))
    pts = v / np.linalg.norm(v, axis=1, keepdims=True)
    print(f"\n== FPS {n:,} -> {k:,} (unit-sphere surface)")
    methods = ["bucket", "npdu"] + ([] if skip_slow else ["exact", "open3d"])
    times: dict[str, float] = {}
    for m in methods:
        reps = repeats if m in ("bucket", "npdu") else 1
        ts = []
        for _ in range(reps):
            t = time.perf_counter()
            farthest_point_sample(pts, k, method=m)  # type: ignore[arg-type]
            ts.append(time.perf_counter() - t)
        times[m] = float(np.median(ts))
    for m, s in times.items():
        print(f"{m:8s} {s:8.3f} s   x bucket {s / times['bucket']:7.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n-points", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--skip-slow-fps", action="store_true", help="skip exact and open3d FPS")
    args = ap.parse_args()
    print(f"cpus: {os.cpu_count()}")
    bench_fps(args.repeats, args.skip_slow_fps)
    bench_sampler(args.n_points, args.repeats)


if __name__ == "__main__":
    main()

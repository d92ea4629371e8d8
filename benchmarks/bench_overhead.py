"""scdata's share of a bench run against the model's own time (target: <= 20% for a model that
takes 50 ms per sample).

Renders 8 built-in objects at a view subset into a temporary folder, splits them, then runs the
whole bench loop (reading, input preparation, output checks, scoring: 2 grid conventions, 3
F-score thresholds, FPS) with a model that sleeps 50 ms per sample and returns the partial
cloud mirrored to the back (a realistic point count). Prints model time, wall time and
scdata's share = 1 - model time / wall time, for 1 and 2 scoring threads.

    python benchmarks/bench_overhead.py [--samples 60] [--sleep 0.05]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from scdata.adapters.base import InputSpec, ModelInput, PointsOutput
from scdata.render.pipeline import RenderConfig, builtin_sources, render_objects
from scdata.runs.bench import BenchConfig, run_bench
from scdata.splits.assign import SplitConfig
from scdata.splits.writer import make_splits


class SleepyModel:
    name = "sleepy"
    input_spec = InputSpec(n_points=2048, frame="normalized")

    def __init__(self, sleep_s: float) -> None:
        self.sleep_s = sleep_s

    def complete(self, inputs: Sequence[ModelInput]) -> list[PointsOutput]:
        time.sleep(self.sleep_s * len(inputs))
        out = []
        for i in inputs:
            back = i.points * np.array([1.0, 1.0, -1.0], np.float32) + np.float32([0, 0, 0.3])
            out.append(PointsOutput(np.vstack([i.points, back]), np.ones(2 * len(i.points))))
        return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=60, help="samples per split (2 splits)")
    ap.add_argument("--sleep", type=float, default=0.05, help="model seconds per sample")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        names = ["soup_can", "cracker_box", "orange", "mug", "bowl", "banana", "pitcher", "cup"]
        render_objects(builtin_sources(names), root / "shards",
                       RenderConfig(views="every:12"), progress=False)  # fmt: skip
        make_splits(root / "shards", root / "splits", SplitConfig(seed=0, n_val_objects=1))
        print(f"model: sleeps {a.sleep * 1000:.0f} ms per sample; {a.samples} samples x 2 splits")
        for workers in (1, 2):
            cfg = BenchConfig(splits=("train_views", "holdout_models"), limit=a.samples,
                              progress=False, gallery=0, score_workers=workers, resume=False)  # fmt: skip
            t0 = time.perf_counter()
            res = run_bench([SleepyModel(a.sleep)], root / "splits", root / f"out{workers}", cfg)
            wall = time.perf_counter() - t0
            model = sum(r.timings.model_s for r in res.runs)
            score = sum(r.timings.score_s for r in res.runs)
            n = sum(len(r.rows) for r in res.runs)
            share = 1.0 - model / wall
            print(
                f"score threads {workers}: {n} samples, wall {wall:.2f} s, model {model:.2f} s, "
                f"scoring {score / n * 1000:.1f} ms/sample (summed over threads); "
                f"scdata share {100 * share:.1f}% (target <= 20%) -> "
                f"{'OK' if share <= 0.2 else 'ABOVE TARGET'}"
            )


if __name__ == "__main__":
    main()

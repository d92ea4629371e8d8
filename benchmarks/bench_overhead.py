"""scdata's share of a bench run against the model's own time (target: <= 20% for a model that
takes 50 ms per sample).

Renders 8 built-in objects at a view subset into a temporary folder, splits them, then runs the
whole bench loop (reading, input preparation, output checks, scoring: 2 grid conventions, 3
F-score thresholds, FPS) with a model that sleeps 50 ms per sample and returns the partial
cloud mirrored to the back (a realistic point count). Prints model time, wall time and
scdata's share = 1 - model time / wall time, for 1 and 2 scoring threads.

    python benchmarks/bench_overhead.py [--samples 60] [--sleep 0.05] [--previous REV | --no-previous]

Then the same bench (1 scoring thread) run by this tree and by the previous implementation
(``--previous``, default: the commit before ``scdata/jobs.py``, i.e. before issue 11's job
engine), each in its own subprocess, alternately, best of ``--repeats``: wall time and scdata's
own seconds (wall - model) with the ratio this / previous (issue 11: no slower).
"""

from __future__ import annotations

import argparse
import sys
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _previous import default_previous, previous_checkout, run_side

#: One timed bench in a fresh interpreter, on either implementation.
SIDE = """
import time
import numpy as np
try:
    from scdata.runs.bench import BenchConfig, run_bench
except ImportError:  # before issue 11
    from scdata.bench import BenchConfig, run_bench
from scdata.adapters.base import InputSpec, PointsOutput


class SleepyModel:
    name = "sleepy"
    input_spec = InputSpec(n_points=2048, frame="normalized")

    def complete(self, inputs):
        time.sleep(ARGS["sleep"] * len(inputs))
        out = []
        for i in inputs:
            back = i.points * np.array([1.0, 1.0, -1.0], np.float32) + np.float32([0, 0, 0.3])
            out.append(PointsOutput(np.vstack([i.points, back]), np.ones(2 * len(i.points))))
        return out


cfg = BenchConfig(splits=("train_views", "holdout_models"), limit=ARGS["samples"],
                  progress=False, gallery=0, score_workers=1, resume=False)
t0 = time.perf_counter()
res = run_bench([SleepyModel()], ARGS["splits"], ARGS["out"], cfg)
wall = time.perf_counter() - t0
print(json.dumps({"wall": wall, "model": sum(r.timings.model_s for r in res.runs)}))
"""


def compare_previous(splits: Path, root: Path, samples: int, sleep: float, rev: str,
                     repeats: int) -> None:  # fmt: skip
    here = Path(__file__).resolve().parents[1]
    best: dict[str, dict[str, float]] = {}
    with previous_checkout(rev) as old:
        for r in range(repeats):
            for name, src in (("previous", old), ("this", here)):
                got = run_side(src, SIDE, {"splits": str(splits), "samples": samples,
                                           "sleep": sleep, "out": str(root / f"c_{name}_{r}")})  # fmt: skip
                if name not in best or got["wall"] < best[name]["wall"]:
                    best[name] = got
    own = {k: v["wall"] - v["model"] for k, v in best.items()}
    print(
        f"bench, 1 scoring thread: wall this {best['this']['wall']:.2f} s, previous ({rev}) "
        f"{best['previous']['wall']:.2f} s -> ratio {best['this']['wall'] / best['previous']['wall']:.3f}; "
        f"scdata's own seconds (wall - model) this {own['this']:.2f}, previous "
        f"{own['previous']:.2f} -> ratio {own['this'] / max(own['previous'], 1e-9):.3f}"
    )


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
    ap.add_argument("--repeats", type=int, default=2, help="runs per side in the comparison")
    ap.add_argument("--previous", default=None,
                    help="git revision of the previous implementation (default: before jobs.py)")  # fmt: skip
    ap.add_argument("--no-previous", action="store_true", help="skip the comparison")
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
        if not a.no_previous:
            rev = a.previous or default_previous()
            compare_previous(root / "splits", root, a.samples, a.sleep, rev, a.repeats)


if __name__ == "__main__":
    main()

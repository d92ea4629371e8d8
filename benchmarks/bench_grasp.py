"""The grasp metric's costs, measured in one run: the CoACD decomposition's one-off cost per
object (cold cache), simulated trials per second (one process), and a whole ~120-sample split
with the top-5 grasps per sample executed (oracle completions: 16,384 ground-truth points, the
heaviest planning input) with 1 and 2 worker processes.

    python benchmarks/bench_grasp.py [--views every:60] [--splits DIR]

Target (issue 17): a 120-sample split with top-5 grasps in at most 3 minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scdata.grasp.decompose import DecompositionConfig, object_body
from scdata.grasp.groundtruth import load_ground_truth, resolve_meshes
from scdata.grasp.planner import plan_grasps, planner_rng
from scdata.grasp.run import GraspConfig, grasp_split
from scdata.grasp.simulate import GraspSimulator
from scdata.objects import builtin_names
from scdata.parallel import ExecutorSpec
from scdata.runs.bench import select_indices
from scdata.runs.completions import sample_key
from scdata.splits import open_split

#: 12 training objects, 1 validation, 2 holdout: train_views at 84% of every:60's 13 views.
VAL, HOLDOUT = "bowl", ("hammer", "banana")


def build(root: Path, views: str) -> Path:
    from scdata.render.pipeline import RenderConfig, builtin_sources, render_objects
    from scdata.splits import make_splits
    from scdata.splits.assign import SplitConfig

    names = builtin_names()
    train = [n for n in names if n != VAL and n not in HOLDOUT]
    cfg = RenderConfig(renderer="raycast", views=views, occupancy_resolution=48)
    render_objects(builtin_sources(names), root / "shards", cfg, progress=False)
    lists = root / "lists.yaml"
    lists.write_text(
        f"train_model_names: [{', '.join(train)}]\nvalid_model_names: [{VAL}]\n"
        f"holdout_model_names: [{', '.join(HOLDOUT)}]\n"
    )
    make_splits(root / "shards", root / "splits", SplitConfig(train_view_fraction=0.84), lists)
    return root / "splits"


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--views", default="every:60", help="render views (default every:60)")
    ap.add_argument("--splits", default=None, help="use these splits instead of rendering")
    ap.add_argument("--split", default="train_views", help="the split measured")
    ap.add_argument(
        "--samples", type=int, default=120, help="samples of the split used (default 120)"
    )
    ap.add_argument("--top-k", type=int, default=5)
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="bench_grasp_"))
    try:
        t0 = time.perf_counter()
        splits = Path(args.splits) if args.splits else build(root, args.views)
        if not args.splits:
            print(
                f"set-up: rendered the built-in objects at {args.views} in {time.perf_counter() - t0:.1f} s"
            )
        split = splits / f"{args.split}.h5"
        with open_split(split, grids=None) as sp:
            # the seeded subset `scdata bench --limit N` scores
            chosen = select_indices(len(sp), args.samples, 0, args.split)
            samples = [sp[i] for i in chosen]
            hashes = sp.object_mesh_sha256()
        comp = root / "oracle.npz"
        np.savez(comp, **{sample_key(s.sample_id): s.gt_points_camera for s in samples})
        objects = sorted({s.object_name for s in samples})
        refs, _ = resolve_meshes({o: hashes[o] for o in objects})
        cfg = GraspConfig(top_k=args.top_k)

        print(f"load average at the start: {os.getloadavg()[0]:.1f} (on {os.cpu_count()} CPUs)")
        print(f"\n== CoACD decomposition, cold cache ({len(objects)} objects)")
        print(
            "| object | faces | pieces | mass (kg) | wall s | CPU s |\n| --- | ---: | ---: | ---: | ---: | ---: |"
        )
        cache = root / "cache"
        bodies = {}
        total = total_cpu = 0.0
        for o in objects:
            mesh = load_ground_truth(refs[o])
            t, tc = time.perf_counter(), time.process_time()
            b = object_body(o, mesh, refs[o].sha256, DecompositionConfig(), cache)
            dt, dc = time.perf_counter() - t, time.process_time() - tc
            total += dt
            total_cpu += dc
            bodies[o] = b
            print(
                f"| {o} | {len(mesh.faces)} | {len(b.pieces)} | {b.mass:.3f} | {dt:.2f} | {dc:.2f} |"
            )
        print(f"total {total:.1f} s wall / {total_cpu:.1f} s CPU; mean {total / len(objects):.2f} s "
              "wall per object (cached afterwards)")  # fmt: skip

        print("\n== trials per second (one process: plan once, then execute)")
        sims = {o: GraspSimulator(b, cfg.gripper, cfg.sim) for o, b in bodies.items()}
        planned = []
        t, tc = time.perf_counter(), time.process_time()
        for s in samples[:30]:
            p = plan_grasps(
                s.gt_points_camera,
                args.top_k,
                cfg.gripper,
                cfg.planner,
                rng=planner_rng(0, s.sample_id),
            )
            planned += [(s, g) for g in p.grasps]
        t_plan, c_plan = time.perf_counter() - t, time.process_time() - tc
        t, tc = time.perf_counter(), time.process_time()
        outcomes = [
            sims[s.object_name].run(s.camera_from_object, g.rotation, g.center).outcome
            for s, g in planned
        ]
        t_sim, c_sim = time.perf_counter() - t, time.process_time() - tc
        print(f"planning: {30 / t_plan:.2f} samples/s wall, {c_plan / 30:.3f} CPU s per sample "
              "(16,384-point clouds)")  # fmt: skip
        print(f"simulation: {len(planned) / t_sim:.1f} trials/s wall, "
              f"{len(planned) / max(c_sim, 1e-9):.1f} trials per CPU second ({len(planned)} trials, "
              f"{outcomes.count('success') / max(1, len(outcomes)):.2f} succeeded)")  # fmt: skip

        print(f"\n== whole split: {len(samples)} samples x top-{args.top_k}, decompositions cached")
        times = {}
        for jobs in (1, 2):
            t, tc = time.perf_counter(), time.process_time()
            from scdata.runs.completions import open_completions

            grasp_split(split, open_completions(comp), root / f"out{jobs}", cfg, ExecutorSpec(jobs=jobs),
                        cache_dir=cache, progress=False, figure=False, indices=chosen)  # fmt: skip
            cpu = time.process_time() - tc
            times[jobs] = time.perf_counter() - t
            extra = f", {cpu:.1f} CPU s in this process" if jobs == 1 else ""
            print(f"-j {jobs}: {times[jobs]:.1f} s wall for {len(samples)} samples of {args.split}, "
                  f"{len(samples) / times[jobs]:.2f} samples/s{extra}; load average "
                  f"{os.getloadavg()[0]:.1f}")  # fmt: skip
        same = all((root / "out1" / f).read_bytes() == (root / "out2" / f).read_bytes()
                   for f in ("samples.csv", "trials.csv", "summary.json"))  # fmt: skip
        print(f"-j 2 / -j 1 speed-up: {times[1] / times[2]:.2f}x; results byte-identical: {same}")
        print(f"target: <= 180 s on 2 cores -> {'met' if times[2] <= 180 else 'NOT met'}")
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()

"""``scdata grasp SPLIT COMPLETIONS --out DIR``: grasp success of completions (plan on the
completion, execute on the ground truth in MuJoCo): samples.csv, trials.csv, summary, figure."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from scdata.cli.common import (
    add_completion_args,
    add_executor_args,
    add_seed,
    add_split_and_completions,
    die,
    executor_from_args,
    splits_and_completions_from_args,
)
from scdata.cli.logs import info


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "grasp",
        help="grasp success of completions: plan on the completion, execute on the ground truth (MuJoCo)",
        description=(
            "Plan parallel-jaw grasps (Robotiq 2F-85 dimensions) on each completion and execute the "
            "top-k on the ground-truth object in MuJoCo, in the view's camera frame; score per sample "
            "and per split with bootstrap CIs, next to Jaccard and chamfer. COMPLETIONS: the forms "
            "`scdata score` reads. Needs the extra scdata[grasp] (mujoco, coacd)."
        ),
    )
    add_split_and_completions(p)
    add_completion_args(p)
    p.add_argument("--top-k", type=int, default=5, help="grasps executed per sample (default 5)")
    p.add_argument(
        "--rank",
        choices=("antipodal", "confidence"),
        default="antipodal",
        help="rank candidates by antipodal quality (default) or by the completion's "
        "confidence at the contacts (completions without confidence: antipodal)",
    )
    p.add_argument(
        "--support",
        choices=("plane", "none"),
        default="plane",
        help="a table under the object at its lowest point, world -z gravity (default plane), "
        "or none",
    )
    p.add_argument(
        "--meshes",
        default=None,
        help="folder with the ground-truth meshes of objects that are not built-in",
    )
    p.add_argument(
        "--cache", default=None, help="decomposition cache (default ~/.cache/scdata/coacd)"
    )
    p.add_argument(
        "--friction", type=float, default=0.75, help="pad-object friction (default 0.75)"
    )
    p.add_argument("--grip-force", type=float, default=50.0, help="newtons per finger (default 50)")
    p.add_argument(
        "--density", type=float, default=500.0, help="object density kg/m^3 (default 500)"
    )
    p.add_argument(
        "--jaccard-convention",
        default="hyperpcr",
        help="grid convention of the Jaccard correlated with (default hyperpcr)",
    )
    add_seed(p, what="planner and bootstrap seed")
    p.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples (default 1000)")
    p.add_argument("--chunk-size", type=int, default=16, help="samples per parallel task")
    p.add_argument("--label", default=None, help="a name for these completions (e.g. the model)")
    p.add_argument("--no-resume", action="store_true", help="ignore partial results in --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-figure", action="store_true", help="skip grasps.png")
    add_executor_args(p)
    p.set_defaults(func=run)


def _say(message: str) -> None:
    info(message)


def run(args: argparse.Namespace) -> int:
    from scdata.completion import CompletionError
    from scdata.grasp import require
    from scdata.splits.reader import SplitFileError

    try:
        require()
    except RuntimeError as e:
        return die(str(e))
    from dataclasses import replace

    from scdata.grasp.run import GraspConfig, grasp_split

    try:
        base = GraspConfig()
        cfg = replace(
            base,
            gripper=replace(base.gripper, grip_force=args.grip_force),
            planner=replace(base.planner, rank=args.rank),
            sim=replace(base.sim, friction=args.friction, support=args.support),
            decomposition=replace(base.decomposition, density=args.density),
            top_k=args.top_k,
            seed=args.seed,
            jaccard_convention=args.jaccard_convention,
        )
        executor = executor_from_args(args)
        splits, source = splits_and_completions_from_args(args)
    except (ValueError, FileNotFoundError, CompletionError, SplitFileError) as e:
        return die(str(e))
    out = Path(args.out)
    single = len(splits) == 1 and Path(args.split).is_file()
    try:
        for f in splits:
            r = grasp_split(
                f, source, out if single else out / f.stem, cfg, executor,
                meshes=args.meshes, cache_dir=args.cache, progress=not args.no_progress,
                resume=not args.no_resume, label=args.label, chunk_size=args.chunk_size,
                n_boot=args.n_boot, figure=not args.no_figure, log=_say,
            )  # fmt: skip
            ent = r.summary["splits"].get(r.split)
            if ent is None:
                continue
            t1, tk = ent["top1_success"], ent["topk_success_rate"]
            print(
                f"{r.split:15s} {ent['n_samples']:6d} samples ({ent['n_ok']} ok, {ent['n_missing']} missing, "
                f"{ent['n_invalid']} invalid, {ent['n_failed']} failed)  top-1 success {t1['mean']:.3f} "
                f"[{t1['ci_low']:.3f}, {t1['ci_high']:.3f}]  top-{cfg.top_k} {tk['mean']:.3f}  "
                f"support {cfg.sim.support}"
            )
    except (ValueError, CompletionError, SplitFileError) as e:
        return die(str(e))
    except OSError as e:  # LockError, unwritable folder, full disk
        return die(e.strerror if e.filename is None and e.strerror else str(e))
    info(f"wrote {out}")
    return 0

"""``scdata train [--model varley|usn|hypernet] SPLITS --out RUN``: train a reference model.

Trains on ``SPLITS/train_views.h5`` and selects the model on ``SPLITS/val.h5`` only (see
docs/TRAINING.md, docs/HYPERNET.md). Needs torch (``pip install scdata[model]``). Every flag
left out takes the value of the ``--config``'s recipe (:func:`scdata.models.config.recipe`).
"""

from __future__ import annotations

import argparse
from typing import Any

from scdata.cli.common import add_seed, die
from scdata.cli.logs import info


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "train",
        help="train a reference model (varley, usn, the seed's hypernetwork) on a folder of splits",
        description=(
            "Train on SPLITS/train_views.h5, select on SPLITS/val.h5 (never a test split); "
            "write config.json, last.pt, best.pt, history.json and loss_curve.png into --out. "
            "Flags left out take the --config's recipe. Needs torch (pip install "
            "scdata[model]). See docs/TRAINING.md."
        ),
    )
    p.add_argument("splits", help="folder written by `scdata split` (train_views.h5, val.h5)")
    p.add_argument("--out", required=True, help="run folder (checkpoints, history)")
    p.add_argument(
        "--model",
        default="hypernet",
        choices=["varley", "usn", "hypernet"],
        help="which model (default hypernet)",
    )
    p.add_argument(
        "--config",
        default=None,
        choices=["paper", "tiny", "cpu"],
        help="paper (published network and settings), tiny (reduced width) or cpu (the CPU "
        "recipe: a usable model in minutes on 2 cores); default cpu on a CPU, paper on a GPU",
    )
    p.add_argument(
        "--epochs",
        type=int,
        default=None,
        help="epochs (default: the recipe's; with --steps: as many as the steps need)",
    )
    p.add_argument("--steps", type=int, default=None, help="stop after this many optimiser steps")
    p.add_argument(
        "--max-minutes",
        type=float,
        default=None,
        help="end cleanly with a checkpoint after this many minutes of training (cpu: 8)",
    )
    p.add_argument("--batch-size", type=int, default=None, help="samples per step")
    p.add_argument("--lr", type=float, default=None, help="Adam learning rate")
    p.add_argument(
        "--lr-schedule",
        default=None,
        choices=["constant", "cosine"],
        help="constant (the published) or cosine decay to --min-lr-ratio * lr",
    )
    p.add_argument(
        "--warmup-steps", type=int, default=None, help="linear learning-rate warm-up steps"
    )
    p.add_argument(
        "--min-lr-ratio",
        type=float,
        default=None,
        help="cosine schedule: final lr as a share of --lr",
    )
    p.add_argument("--queries", type=int, default=None, help="hypernet: query points per sample")
    p.add_argument(
        "--tolerance",
        type=float,
        default=None,
        help="hypernet: a query is positive within this distance of the ground truth (normalised units)",
    )
    p.add_argument(
        "--noise-std",
        type=float,
        default=None,
        help="hypernet: std of the near-surface queries' noise",
    )
    p.add_argument(
        "--input-noise",
        type=float,
        default=None,
        help="hypernet: Gaussian noise std on the input points",
    )
    p.add_argument("--val-every", type=int, default=None, help="validate every N epochs")
    p.add_argument(
        "--patience",
        type=int,
        default=None,
        help="early stopping after N validations without a better score",
    )
    p.add_argument("--threads", type=int, default=None, help="torch threads (default 2)")
    p.add_argument(
        "--workers", type=int, default=None, help="DataLoader worker processes (default 0)"
    )
    p.add_argument(
        "--device",
        default="auto",
        help="auto (CUDA when torch sees a GPU, else CPU; default), cpu, cuda or cuda:N",
    )
    p.add_argument(
        "--checkpoint-every",
        type=float,
        default=None,
        metavar="SECONDS",
        help="write last.pt at an epoch's end only after this many seconds since the last "
        "(default 0: every epoch; always when the run ends)",
    )
    p.add_argument("--resume", action="store_true", help="continue from RUN/last.pt")
    p.add_argument(
        "--no-check",
        action="store_true",
        help="skip the final check of a few val samples through the model's adapter",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_seed(p)
    p.set_defaults(func=run)


def _epochs(epochs: int | None, steps: int | None, default: int = 100) -> int:
    """--epochs as given; unset: the recipe's, or with --steps enough epochs for the steps
    (each epoch has at least one step), so --steps alone decides the run's length."""
    if epochs is not None:
        return epochs
    return default if steps is None else max(int(steps), 1)


#: flag -> TrainConfig field (taken only when the flag is given)
_FIELDS = {
    "steps": "max_steps", "max_minutes": "max_minutes", "batch_size": "batch_size", "lr": "lr",
    "lr_schedule": "lr_schedule", "warmup_steps": "warmup_steps", "min_lr_ratio": "min_lr_ratio",
    "input_noise": "input_noise_std", "val_every": "val_every", "patience": "patience",
    "threads": "num_threads", "workers": "workers", "checkpoint_every": "checkpoint_every_s",
}  # fmt: skip
_QUERY = {"queries": "n_query", "tolerance": "tolerance", "noise_std": "noise_std"}


def run(args: argparse.Namespace) -> int:
    try:
        import torch  # noqa: F401
    except ImportError:
        return die("scdata train needs torch: pip install 'scdata[model]'")
    from dataclasses import replace

    from scdata.models.config import default_preset, recipe
    from scdata.models.engine import TrainingError, resolve_device, train

    try:
        if args.steps is not None and args.steps < 1:
            raise ValueError(f"--steps must be >= 1, got {args.steps}")
        if args.max_minutes is not None and not args.max_minutes > 0:
            raise ValueError(f"--max-minutes must be > 0, got {args.max_minutes:g}")
        device = resolve_device(args.device)
        preset = args.config or default_preset(device)
        info(f"model: {args.model} ({preset}); device: {device} (--device {args.device})")
        base = recipe(args.model, preset)
        over: dict[str, Any] = {
            f: getattr(args, a) for a, f in _FIELDS.items() if getattr(args, a) is not None
        }
        q = {f: getattr(args, a) for a, f in _QUERY.items() if getattr(args, a) is not None}
        if q:
            over["query"] = replace(base.query, **q)
        if args.steps is not None or args.epochs is not None:
            over["epochs"] = _epochs(args.epochs, args.steps, base.epochs)
            if args.steps is not None and args.max_minutes is None:
                over["max_minutes"] = None  # --steps alone decides the run's length
        cfg = replace(base, seed=args.seed, device=device, **over)
        res = train(
            args.splits,
            args.out,
            cfg,
            resume=args.resume,
            progress=not args.no_progress,
            log=info,
        )
    except TrainingError as e:
        return die(str(e), 1)
    except (ValueError, FileNotFoundError) as e:
        return die(str(e))
    best = res.best_checkpoint or res.last_checkpoint
    score = (
        f"best {res.best_metric} {res.best_score:.4f}"
        if res.best_metric
        else "no validation split: best.pt is the final state"
    )
    print(
        f"trained {res.steps} steps ({res.epochs_done} epochs, {res.stopped}); {score}; "
        f"checkpoint {best}"
    )
    if not args.no_check and res.best_checkpoint is not None:
        from pathlib import Path

        from scdata.adapters.checks import check_run, run_check_summary

        val = Path(args.splits) / "val.h5"
        if val.is_file():
            try:
                print(run_check_summary(check_run(args.model, best, res.last_checkpoint, val)))
            except (ValueError, OSError) as e:
                print(f"check: could not run the adapter on {best}: {e}")
    return 0

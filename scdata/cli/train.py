"""``scdata train --config tiny SPLITS --out RUN``: train the seed's hypernetwork on scdata splits.

Trains on ``SPLITS/train_views.h5`` and selects the model on ``SPLITS/val.h5`` only (see
docs/HYPERNET.md). Needs torch (``pip install scdata[model]``).
"""

from __future__ import annotations

import argparse
from typing import Any

from scdata.cli.common import add_seed, die
from scdata.cli.logs import info


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "train",
        help="train the seed's hypernetwork (hyperpcr) on a folder of splits",
        description=(
            "Train on SPLITS/train_views.h5, select on SPLITS/val.h5 (never a test split); "
            "write config.json, last.pt, best.pt and history.json into --out. Needs torch "
            "(pip install scdata[model]). See docs/HYPERNET.md."
        ),
    )
    p.add_argument("splits", help="folder written by `scdata split` (train_views.h5, val.h5)")
    p.add_argument("--out", required=True, help="run folder (checkpoints, history)")
    p.add_argument(
        "--config", default="tiny", help="model configuration: tiny | paper (default tiny)"
    )
    p.add_argument(
        "--epochs",
        type=int,
        default=None,
        help="epochs (default 100; with --steps: as many as the steps need)",
    )
    p.add_argument("--steps", type=int, default=None, help="stop after this many optimiser steps")
    p.add_argument("--batch-size", type=int, default=32, help="samples per step (default 32)")
    p.add_argument("--lr", type=float, default=1e-4, help="Adam learning rate (default 1e-4)")
    p.add_argument(
        "--lr-schedule",
        default="constant",
        choices=["constant", "cosine"],
        help="constant (the seed's) or cosine decay to --min-lr-ratio * lr (default constant)",
    )
    p.add_argument(
        "--warmup-steps", type=int, default=0, help="linear learning-rate warm-up steps (default 0)"
    )
    p.add_argument(
        "--min-lr-ratio",
        type=float,
        default=0.0,
        help="cosine schedule: final lr as a share of --lr (default 0)",
    )
    p.add_argument(
        "--queries", type=int, default=2048, help="query points per sample (default 2048)"
    )
    p.add_argument(
        "--tolerance",
        type=float,
        default=0.005,
        help="a query is positive within this distance of the ground truth, normalised units (default 0.005)",
    )
    p.add_argument(
        "--noise-std",
        type=float,
        default=0.1,
        help="std of the near-surface queries' noise (default 0.1)",
    )
    p.add_argument(
        "--input-noise",
        type=float,
        default=0.0,
        help="Gaussian noise std on the input points (default 0)",
    )
    p.add_argument("--val-every", type=int, default=1, help="validate every N epochs (default 1)")
    p.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")
    p.add_argument(
        "--device",
        default="auto",
        help="auto (CUDA when torch sees a GPU, else CPU; default), cpu, cuda or cuda:N",
    )
    p.add_argument("--resume", action="store_true", help="continue from RUN/last.pt")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_seed(p)
    p.set_defaults(func=run)


def _epochs(epochs: int | None, steps: int | None) -> int:
    """--epochs as given; unset: 100, or with --steps enough epochs for the steps (each epoch
    has at least one step), so --steps alone decides the run's length."""
    if epochs is not None:
        return epochs
    return 100 if steps is None else max(int(steps), 1)


def run(args: argparse.Namespace) -> int:
    try:
        import torch  # noqa: F401
    except ImportError:
        return die("scdata train needs torch: pip install 'scdata[model]'")
    from scdata.adapters.hypernet.train import QueryConfig, TrainConfig, resolve_device, train

    try:
        device = resolve_device(args.device)
        info(f"device: {device} (--device {args.device})")
        cfg = TrainConfig(
            model=args.config,
            epochs=_epochs(args.epochs, args.steps),
            max_steps=args.steps,
            batch_size=args.batch_size,
            lr=args.lr,
            lr_schedule=args.lr_schedule,
            warmup_steps=args.warmup_steps,
            min_lr_ratio=args.min_lr_ratio,
            input_noise_std=args.input_noise,
            query=QueryConfig(
                n_query=args.queries, tolerance=args.tolerance, noise_std=args.noise_std
            ),
            seed=args.seed,
            num_threads=args.threads,
            device=device,
            val_every=args.val_every,
        )
        from scdata.adapters.hypernet.model import get_config

        get_config(cfg.model)
        res = train(
            args.splits,
            args.out,
            cfg,
            resume=args.resume,
            progress=not args.no_progress,
            log=info,
        )
    except (ValueError, FileNotFoundError) as e:
        return die(str(e))
    best = res.best_checkpoint or res.last_checkpoint
    print(
        f"trained {res.steps} steps ({res.epochs_done} epochs); best validation loss "
        f"{res.best_val_loss:.4f}; checkpoint {best}"
    )
    return 0

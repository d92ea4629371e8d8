"""The training configuration of every scdata model (``scdata train``), and its recipes.

:class:`TrainConfig` holds everything that determines a run (stored in ``config.json`` and in
every checkpoint). ``network`` names the model (``varley``, ``usn``, ``hypernet``: see
:mod:`scdata.models`) and ``model`` its named configuration (``paper``, ``tiny``, ``cpu``; the
field keeps the name it had when only the hypernetwork trained here). :func:`recipe` gives the
settings of a (network, configuration) pair: the published ones for ``paper`` and ``tiny``,
the CPU recipe for ``cpu`` (docs/TRAINING.md).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

#: The checkpoint format the hypernetwork's trainer wrote before :mod:`scdata.models.engine`
#: (still read).
CHECKPOINT_FORMAT = "scdata-hypernet"
CHECKPOINT_VERSION = 1
#: The format of every checkpoint :mod:`scdata.models.engine` writes (all three models).
MODEL_CHECKPOINT_FORMAT = "scdata-model"
MODEL_CHECKPOINT_VERSION = 1
#: The trainable models (``--model``).
NETWORKS = ("varley", "usn", "hypernet")
#: The named configurations (``--config``): architecture + training recipe (see :func:`recipe`).
PRESETS = ("paper", "tiny", "cpu")
#: The split used for model selection; no other split file is accepted for it.
VALIDATION_SPLIT = "val"
TRAIN_SPLIT = "train_views"


@dataclass(frozen=True)
class QueryConfig:
    """How the training queries are drawn (normalised frame units; defaults: the seed's code)."""

    n_query: int = 2048  #: per sample (the seed used 16,384)
    fractions: tuple[float, float, float] = (0.5, 0.4, 0.1)  #: surface, surface+noise, uniform
    noise_std: float = 0.1  #: std of the Gaussian added to surface points (seed: noise_rate)
    tolerance: float = 0.005  #: positive within this distance of the ground truth (seed: 0.005)
    uniform_low: tuple[float, float, float] = (-1.0, -1.0, -1.0)
    uniform_high: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        if self.n_query < 1:
            raise ValueError(f"QueryConfig.n_query must be >= 1, got {self.n_query}")
        if (
            len(self.fractions) != 3
            or min(self.fractions) < 0
            or not math.isclose(sum(self.fractions), 1.0)
        ):
            raise ValueError(
                f"QueryConfig.fractions must be 3 non-negative shares summing to 1, got {self.fractions}"
            )
        if not self.noise_std > 0 or not self.tolerance > 0:
            raise ValueError("QueryConfig: noise_std and tolerance must be > 0")
        if not all(lo < hi for lo, hi in zip(self.uniform_low, self.uniform_high)):
            raise ValueError("QueryConfig: uniform_low must be < uniform_high on every axis")

    def counts(self) -> tuple[int, int, int]:
        """``(surface, near-surface, uniform)`` query counts, summing to ``n_query``."""
        n_s = round(self.fractions[0] * self.n_query)
        n_n = round(self.fractions[1] * self.n_query)
        return n_s, n_n, self.n_query - n_s - n_n


#: Learning-rate schedules of :class:`TrainConfig` (see :func:`learning_rate`).
LR_SCHEDULES = ("constant", "cosine")


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a training run (stored in ``config.json`` and checkpoints).

    ``network``: the model (:data:`NETWORKS`); ``model``: its named configuration
    (:data:`PRESETS`; the field's name predates ``network``). ``max_minutes``: end cleanly, with
    a checkpoint, after this much training time (None: no limit; not part of the run's identity,
    a resumed run may change it). ``checkpoint_every_s``: write ``last.pt`` and ``history.json``
    at the end of an epoch only when this many seconds have passed since they were last written
    (0: every epoch; always when the run ends; a killed run loses at most this much training;
    for short epochs, e.g. a few samples; PyTorch Lightning's ``train_time_interval``; not part
    of the run's identity, a resumed run may change it). ``patience``: early stopping, after
    this many validations without a better validation score (None: never; needs ``val.h5``).
    ``workers``: DataLoader worker processes making the batches (0: in this process; the
    batches are the same).
    ``query`` / ``input_noise_std``: the hypernetwork's only.
    """

    model: str = "tiny"
    epochs: int = 100
    max_steps: int | None = None  #: stop after this many optimiser steps in all (None: epochs)
    network: str = "hypernet"
    max_minutes: float | None = None
    checkpoint_every_s: float = 0.0
    patience: int | None = None
    workers: int = 0
    batch_size: int = 32
    lr: float = 1e-4
    #: ``constant`` (the seed's) or ``cosine``: linear warm-up over ``warmup_steps``, then a
    #: cosine decay from ``lr`` to ``lr * min_lr_ratio`` at the run's last step (see
    #: :func:`learning_rate`). A function of the step and the run's length only, so resuming
    #: gives the same rates (unless ``epochs`` / ``max_steps`` are raised on resume).
    lr_schedule: str = "constant"
    warmup_steps: int = 0
    min_lr_ratio: float = 0.0
    weight_decay: float = 0.0
    grad_clip: float | None = 1.0  #: max gradient norm (the seed's clip_value) or None
    input_noise_std: float = 0.0  #: Gaussian noise on the normalised input points (robustness)
    query: QueryConfig = field(default_factory=QueryConfig)
    seed: int = 0
    num_threads: int = 2  #: torch intra-op threads (fixed: results depend on it in float32)
    device: str = "cpu"
    val_every: int = 1  #: validate every this many epochs (and at the end)
    val_max_samples: int | None = 512  #: validation samples used (evenly spaced), None: all
    val_batch_size: int = 32

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 1 or self.val_every < 1 or self.val_batch_size < 1:
            raise ValueError(
                "TrainConfig: epochs, batch_size, val_every, val_batch_size must be >= 1 (got "
                f"{self.epochs}, {self.batch_size}, {self.val_every}, {self.val_batch_size})"
            )
        if self.max_steps is not None and self.max_steps < 1:
            raise ValueError(f"TrainConfig.max_steps must be >= 1 or None, got {self.max_steps}")
        if not self.lr > 0:
            raise ValueError(f"TrainConfig.lr must be > 0, got {self.lr}")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(
                f"TrainConfig.lr_schedule={self.lr_schedule!r}: choose one of {LR_SCHEDULES}"
            )
        if self.warmup_steps < 0 or not 0.0 <= self.min_lr_ratio <= 1.0:
            raise ValueError("TrainConfig: warmup_steps must be >= 0, min_lr_ratio in [0, 1]")
        if self.input_noise_std < 0:
            raise ValueError("TrainConfig.input_noise_std must be >= 0")
        if self.num_threads < 1:
            raise ValueError("TrainConfig.num_threads must be >= 1")
        if self.network not in NETWORKS:
            raise ValueError(f"unknown model {self.network!r}: choose one of {', '.join(NETWORKS)}")
        if self.max_minutes is not None and not self.max_minutes > 0:
            raise ValueError(f"max_minutes must be > 0 (or None: no limit), got {self.max_minutes}")
        if not (math.isfinite(self.checkpoint_every_s) and self.checkpoint_every_s >= 0):
            raise ValueError(
                f"TrainConfig.checkpoint_every_s must be finite and >= 0, got {self.checkpoint_every_s}"
            )
        if self.patience is not None and self.patience < 1:
            raise ValueError(f"patience must be >= 1 (or None), got {self.patience}")
        if not 0 <= self.workers <= 64:
            raise ValueError(f"workers must be in [0, 64], got {self.workers}")

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict (stored in config.json and checkpoints)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict`. Unknown keys are ignored."""
        known = {f.name for f in fields(cls)}
        kw = {k: v for k, v in d.items() if k in known}
        q = dict(kw.pop("query", {}) or {})
        q = {k: tuple(v) if isinstance(v, list) else v for k, v in q.items()}
        return cls(query=QueryConfig(**q), **kw)


def cpu_recipe(max_steps: int = 300, batch_size: int = 2, **overrides: Any) -> TrainConfig:
    """The short-run recipe for CPUs (docs/HYPERNET.md; the learning test and ``scdata demo
    --hypernet-steps`` use it): the tiny config, Adam at 1e-3 with ``min(20, max_steps // 2)``
    warm-up steps and a cosine decay to 0, 4096 queries per sample, tolerance 0.03 and
    near-surface noise 0.05 (normalised units), ``max_steps`` steps whatever the epoch count;
    ``last.pt`` at an epoch's end at most every 30 s (``checkpoint_every_s``: a small split's
    epochs are a step or two, and a checkpoint per step would cost more than the step).

    The seed's own settings (lr 1e-4 constant, batch 32, tolerance 0.005, noise 0.1) are
    :class:`TrainConfig`'s defaults; they need a GPU-length run. ``overrides``: any other
    :class:`TrainConfig` field.

    Parameters
    ----------
    max_steps : int, default 300
        Optimiser steps.
    batch_size : int, default 2
        Samples per step.
    **overrides
        Other :class:`TrainConfig` fields.

    Returns
    -------
    TrainConfig
        The hypernetwork's CPU settings.
    """
    base = TrainConfig(
        model="tiny",
        epochs=max(int(max_steps), 1),
        max_steps=max_steps,
        batch_size=batch_size,
        lr=1e-3,
        lr_schedule="cosine",
        warmup_steps=min(20, max_steps // 2),
        query=QueryConfig(n_query=4096, tolerance=0.03, noise_std=0.05),
        checkpoint_every_s=30.0,
    )
    return replace(base, **overrides)


def learning_rate(cfg: TrainConfig, step: int, total_steps: int) -> float:
    """The learning rate of optimiser step ``step`` (0-based) of a ``total_steps`` run.

    ``constant``: ``lr`` (after the warm-up). ``cosine``: ``lr * (r + (1 - r) * (1 + cos(pi *
    t)) / 2)`` with ``r = min_lr_ratio`` and ``t`` going from 0 after the warm-up to 1 at the
    last step. Warm-up (both): ``lr * (step + 1) / warmup_steps`` for the first steps.

    Parameters
    ----------
    cfg : TrainConfig
        ``lr``, ``lr_schedule``, ``warmup_steps``, ``min_lr_ratio``.
    step : int
        The optimiser step, 0-based.
    total_steps : int
        The run's steps.

    Returns
    -------
    float
        The learning rate.

    Examples
    --------
    >>> cfg = TrainConfig(lr=1e-3, lr_schedule="cosine", warmup_steps=2, min_lr_ratio=0.0)
    >>> [round(learning_rate(cfg, s, 5), 6) for s in range(5)]
    [0.0005, 0.001, 0.001, 0.0005, 0.0]
    """
    if step < cfg.warmup_steps:
        return cfg.lr * (step + 1) / cfg.warmup_steps
    if cfg.lr_schedule == "constant":
        return cfg.lr
    span = max(total_steps - 1 - cfg.warmup_steps, 1)
    t = min(max(step - cfg.warmup_steps, 0) / span, 1.0)
    r = cfg.min_lr_ratio
    return cfg.lr * (r + (1.0 - r) * 0.5 * (1.0 + math.cos(math.pi * t)))


@dataclass
class TrainResult:
    """What a run did: ``history`` (one dict per epoch), the step count and the files.

    ``best_metric`` / ``best_score``: the validation score that chose ``best.pt`` and its value
    (None / NaN without ``val.h5``); ``best_val_loss``: the validation loss of that checkpoint;
    ``stopped``: ``done``, ``max_steps``, ``max_minutes`` or ``early stopping``."""

    out_dir: Path
    steps: int
    epochs_done: int
    best_val_loss: float
    history: list[dict[str, Any]]
    last_checkpoint: Path
    best_checkpoint: Path | None
    best_metric: str | None = None
    best_score: float = math.nan
    stopped: str = "done"


#: Training settings of every (network, configuration) pair that differ from
#: :class:`TrainConfig`'s defaults (the seed's hypernetwork settings).
_RECIPES: dict[tuple[str, str], dict[str, Any]] = {
    # Varley et al.: Adam 1e-4, batch 32, no gradient clipping.
    ("varley", "paper"): {"grad_clip": None},
    ("varley", "tiny"): {"grad_clip": None},
    # USN: Adam 1e-3 (the published code's effective rate), batch 256, 10 epochs.
    ("usn", "paper"): {"lr": 1e-3, "batch_size": 256, "epochs": 10, "grad_clip": None},
    ("usn", "tiny"): {"lr": 1e-3, "batch_size": 256, "epochs": 10, "grad_clip": None},
    # The CPU recipes: a usable model on 2 cores in minutes (docs/TRAINING.md): the tiny
    # networks (the paper ones make a handful of steps in 8 minutes on 2 shared cores: Varley
    # 0.08 samples/s measured), Adam at 1e-3, batch 8, an 8-minute budget.
    ("varley", "cpu"): {
        "lr": 1e-3, "grad_clip": None, "batch_size": 8, "max_minutes": 8.0, "val_max_samples": 64,
    },
    ("usn", "cpu"): {
        "lr": 1e-3, "grad_clip": None, "batch_size": 8, "max_minutes": 8.0, "val_max_samples": 64,
    },
}  # fmt: skip


def recipe(network: str, preset: str, **overrides: Any) -> TrainConfig:
    """The :class:`TrainConfig` of ``network`` (``varley`` / ``usn`` / ``hypernet``) under the
    named configuration ``preset``: ``paper`` and ``tiny`` train with the published settings
    (Varley: Adam 1e-4, batch 32; USN: Adam 1e-3, batch 256, 10 epochs; the hypernetwork: the
    seed's, :class:`TrainConfig`'s defaults), ``cpu`` with the CPU recipe: the ``tiny``
    networks, Adam at 1e-3, batch 8 and an 8-minute budget (the hypernetwork: :func:`cpu_recipe`
    for 2,000 steps at batch 8, same budget). ``overrides``: any :class:`TrainConfig` field.

    Parameters
    ----------
    network : str
        ``varley``, ``usn`` or ``hypernet``.
    preset : str
        ``paper``, ``tiny`` or ``cpu``.
    **overrides
        Other :class:`TrainConfig` fields.

    Returns
    -------
    TrainConfig
        The settings.

    Raises
    ------
    ValueError
        An unknown network or preset.

    Examples
    --------
    >>> c = recipe("usn", "cpu")
    >>> c.network, c.model, c.batch_size, c.max_minutes
    ('usn', 'cpu', 8, 8.0)
    """
    if network not in NETWORKS:
        raise ValueError(f"unknown model {network!r}: choose one of {', '.join(NETWORKS)}")
    if preset not in PRESETS:
        raise ValueError(f"unknown config {preset!r} for {network}: choose one of {PRESETS}")
    if network == "hypernet" and preset == "cpu":
        base = cpu_recipe(2000, batch_size=8, val_every=5, val_max_samples=64, max_minutes=8.0)
        return replace(base, model="cpu", **overrides)
    kw: dict[str, Any] = {
        "model": preset,
        "network": network,
        **_RECIPES.get((network, preset), {}),
    }
    kw.update(overrides)
    return TrainConfig(**kw)


def default_preset(device: str) -> str:
    """The configuration ``scdata train`` uses when ``--config`` is not given: ``cpu`` (the CPU
    recipe, a usable model in minutes) on a CPU, ``paper`` on a GPU.

    Parameters
    ----------
    device : str
        The resolved device (``cpu``, ``cuda``, ``cuda:N``).

    Returns
    -------
    str
        ``"cpu"`` or ``"paper"``.
    """
    return "cpu" if str(device).startswith("cpu") else "paper"

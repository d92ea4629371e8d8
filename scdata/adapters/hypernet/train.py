"""Training the hypernetwork on scdata splits (``scdata train``).

Recipe (the seed's, every number a :class:`TrainConfig` / :class:`QueryConfig` field):

* Input: the sample's camera-frame partial cloud, ``n_input_points`` (2048) of its points
  (random subset or padding by repetition, drawn again every epoch), normalised by the
  **partial's** bounding box (:meth:`scdata.grids.Normalization.from_points` with
  ``"partial"``: centre of the box, divided by its largest extent). The ground truth is
  normalised by the same box, so the model learns the frame it will see at test time, where no
  ground truth exists. Optional Gaussian input noise (``input_noise_std``, normalised units).
* Queries, per sample (``n_query``): ``fractions[0]`` (50%) ground-truth surface points
  (positives); ``fractions[1]`` (40%) ground-truth points plus Gaussian noise
  (``noise_std``); ``fractions[2]`` (10%) uniform in the output box
  ``[uniform_low, uniform_high]``. A noisy or uniform query is positive when its nearest
  ground-truth point (KD-tree, pykdtree, in the object frame) is within ``tolerance`` (in
  normalised units, i.e. ``tolerance * scale`` metres).
* Loss: binary cross-entropy on the logits (``BCEWithLogits``, mean); Adam (lr 1e-4), batch 32,
  gradient-norm clip ``grad_clip``.
* Model selection on the validation split ONLY: the ``val`` split's mean BCE on fixed, seeded
  queries; a split file whose name is not ``val`` is refused as the validation split, so no
  test split (train_views' holdout views, holdout_models) can select a model.
* Reproducible: every random draw comes from numpy generators keyed by ``(seed, purpose, epoch,
  sample index)``; torch is seeded, set to deterministic algorithms and a fixed thread count.
  A resumed run continues the same sequence (the same weights as an uninterrupted run).

Run folder: ``config.json``, ``last.pt`` (every epoch and at the end; resume from it),
``best.pt`` (lowest validation loss), ``history.json`` (per-epoch losses). Checkpoints are
written to a temporary file and renamed into place (a crash never leaves a half-written one).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from scdata.grids import Normalization
from scdata.splits.reader import Sample, Split, fixed_size

CHECKPOINT_FORMAT = "scdata-hypernet"
CHECKPOINT_VERSION = 1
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
        n_s = round(self.fractions[0] * self.n_query)
        n_n = round(self.fractions[1] * self.n_query)
        return n_s, n_n, self.n_query - n_s - n_n


#: Learning-rate schedules of :class:`TrainConfig` (see :func:`learning_rate`).
LR_SCHEDULES = ("constant", "cosine")


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a training run (stored in ``config.json`` and checkpoints)."""

    model: str = "tiny"  #: a name of :data:`scdata.adapters.hypernet.model.CONFIGS`
    epochs: int = 100
    max_steps: int | None = None  #: stop after this many optimiser steps in all (None: epochs)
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
                "TrainConfig: epochs, batch_size, val_every, val_batch_size must be >= 1"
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

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        kw = {k: v for k, v in d.items() if k in known}
        q = dict(kw.pop("query", {}) or {})
        q = {k: tuple(v) if isinstance(v, list) else v for k, v in q.items()}
        return cls(query=QueryConfig(**q), **kw)


def cpu_recipe(max_steps: int = 300, batch_size: int = 2, **overrides: Any) -> TrainConfig:
    """The short-run recipe for CPUs (docs/HYPERNET.md; the learning test and ``scdata demo
    --hypernet-steps`` use it): the tiny config, Adam at 1e-3 with ``min(20, max_steps // 2)``
    warm-up steps and a cosine decay to 0, 4096 queries per sample, tolerance 0.03 and
    near-surface noise 0.05 (normalised units), ``max_steps`` steps whatever the epoch count.

    The seed's own settings (lr 1e-4 constant, batch 32, tolerance 0.005, noise 0.1) are
    :class:`TrainConfig`'s defaults; they need a GPU-length run. ``overrides``: any other
    :class:`TrainConfig` field.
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
    )
    return replace(base, **overrides)


def learning_rate(cfg: TrainConfig, step: int, total_steps: int) -> float:
    """The learning rate of optimiser step ``step`` (0-based) of a ``total_steps`` run.

    ``constant``: ``lr`` (after the warm-up). ``cosine``: ``lr * (r + (1 - r) * (1 + cos(pi *
    t)) / 2)`` with ``r = min_lr_ratio`` and ``t`` going from 0 after the warm-up to 1 at the
    last step. Warm-up (both): ``lr * (step + 1) / warmup_steps`` for the first steps.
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
    """What a run did: ``history`` (one dict per epoch), the step count and the files."""

    out_dir: Path
    steps: int
    epochs_done: int
    best_val_loss: float
    history: list[dict[str, Any]]
    last_checkpoint: Path
    best_checkpoint: Path | None


# ---------------------------------------------------------------------------------------------
# data


def _rng(seed: int, purpose: str, *keys: int) -> np.random.Generator:
    import zlib

    return np.random.default_rng(
        [int(seed) & 0xFFFFFFFF, zlib.crc32(purpose.encode()), *map(int, keys)]
    )


class _TreeCache:
    """KD-trees (pykdtree) of objects' ground-truth points (object frame), a few kept."""

    def __init__(self, size: int = 32) -> None:
        self.size = size
        self.trees: OrderedDict[tuple[str, int], Any] = OrderedDict()

    def get(self, split_path: str, s: Sample) -> Any:
        from pykdtree.kdtree import KDTree

        key = (split_path, s.object_index)
        t = self.trees.get(key)
        if t is None:
            t = KDTree(np.ascontiguousarray(s.gt_points_object, dtype=np.float64))
            self.trees[key] = t
            if len(self.trees) > self.size:
                self.trees.popitem(last=False)
        else:
            self.trees.move_to_end(key)
        return t


def normalized_input(
    s: Sample, n_points: int, rng: np.random.Generator, input_noise_std: float = 0.0
) -> tuple[NDArray[np.float32], Normalization]:
    """The model input of sample ``s``: ``n_points`` partial points in the partial-box frame."""
    norm = Normalization.from_points(s.partial_points, "partial")
    pts = fixed_size(s.partial_points, n_points, rng, where=s.sample_id)
    x = norm.apply(pts)
    if input_noise_std > 0:
        x = x + rng.normal(0.0, input_noise_std, size=x.shape)
    return x.astype(np.float32), norm


def make_queries(
    s: Sample,
    norm: Normalization,
    q: QueryConfig,
    rng: np.random.Generator,
    tree: Any,
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Queries ``(n_query, 3)`` in ``norm``'s frame and their 0/1 labels (see the module docstring)."""
    n_s, n_n, n_u = q.counts()
    gt = norm.apply(s.gt_points_camera)
    surf = gt[rng.integers(0, len(gt), n_s)]
    noisy = gt[rng.integers(0, len(gt), n_n)] + rng.normal(0.0, q.noise_std, size=(n_n, 3))
    unif = rng.uniform(q.uniform_low, q.uniform_high, size=(n_u, 3))
    others = np.concatenate([noisy, unif])
    # distances in the object frame (metres), compared with the tolerance scaled to metres
    cam = norm.invert(others)
    T = s.camera_from_object
    obj = (cam - T[:3, 3]) @ T[:3, :3]
    d, _ = tree.query(np.ascontiguousarray(obj), k=1)
    labels = np.concatenate(
        [np.ones(n_s), (np.asarray(d) <= q.tolerance * norm.scale).astype(np.float64)]
    )
    return np.concatenate([surf, others]).astype(np.float32), labels.astype(np.float32)


class BatchMaker:
    """Builds training / validation batches from a split (numpy, then torch tensors)."""

    def __init__(self, split: Split, cfg: TrainConfig, n_input_points: int) -> None:
        self.split = split
        self.cfg = cfg
        self.n_input = n_input_points
        self.trees = _TreeCache()

    def batch(self, indices: NDArray[np.int64], purpose: str, epoch: int) -> tuple[Any, Any, Any]:
        import torch

        xs, qs, ls = [], [], []
        noise = self.cfg.input_noise_std if purpose == "train" else 0.0
        for i in indices:
            s = self.split[int(i)]
            rng = _rng(self.cfg.seed, purpose, epoch, int(i))
            x, norm = normalized_input(s, self.n_input, rng, noise)
            qp, lab = make_queries(
                s, norm, self.cfg.query, rng, self.trees.get(str(self.split.path), s)
            )
            xs.append(x)
            qs.append(qp)
            ls.append(lab)
        dev = torch.device(self.cfg.device)
        return (
            torch.from_numpy(np.stack(xs)).to(dev),
            torch.from_numpy(np.stack(qs)).to(dev),
            torch.from_numpy(np.stack(ls)).to(dev),
        )


# ---------------------------------------------------------------------------------------------
# checkpoints


def _atomic_write_bytes(path: Path, write: Callable[[str], None]) -> None:
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    try:
        write(str(tmp))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _atomic_write_json(path: Path, obj: Any) -> None:
    def w(p: str) -> None:
        Path(p).write_text(json.dumps(obj, indent=2, sort_keys=True, default=_json_default))

    _atomic_write_bytes(path, w)


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def save_checkpoint(path: str | os.PathLike[str], state: dict[str, Any]) -> None:
    """Write a checkpoint dict atomically (``torch.save`` to a temporary file, then rename)."""
    import torch

    _atomic_write_bytes(Path(path), lambda p: torch.save(state, p))


def load_checkpoint(path: str | os.PathLike[str], device: str = "cpu") -> dict[str, Any]:
    """Read a checkpoint written by :func:`train` (tensors and plain values only: ``weights_only``)."""
    import torch

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such checkpoint")
    try:
        ck = torch.load(p, map_location=device, weights_only=True)
    except Exception as e:
        raise ValueError(f"{p}: not a readable hypernet checkpoint ({e})") from None
    if not isinstance(ck, dict) or ck.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{p}: not a hypernet checkpoint (format {CHECKPOINT_FORMAT!r} expected)")
    if int(ck.get("version", -1)) > CHECKPOINT_VERSION:
        raise ValueError(f"{p}: checkpoint version {ck.get('version')} is newer than supported")
    return ck


def model_from_checkpoint(path: str | os.PathLike[str], device: str = "cpu") -> Any:
    """The :class:`~scdata.adapters.hypernet.model.Hypernet` of a checkpoint, in eval mode."""
    from scdata.adapters.hypernet.model import Hypernet, HypernetConfig

    ck = load_checkpoint(path, device)
    model = Hypernet(HypernetConfig.from_dict(ck["model_config"]))
    model.load_state_dict(ck["model"])
    return model.to(device).eval()


# ---------------------------------------------------------------------------------------------
# training


def setup_torch(seed: int, num_threads: int) -> None:
    """Seed torch, force deterministic algorithms, fix the thread count."""
    import torch

    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(num_threads)


def _open(path: Path, expected: str) -> Split:
    split = Split(path, grids=None, n_points=None)
    if split.split_name != expected:
        split.close()
        raise ValueError(
            f"{path}: holds split {split.split_name!r}, expected {expected!r}"
            + (
                " (model selection uses the validation split only, never a test split)"
                if expected == VALIDATION_SPLIT
                else ""
            )
        )
    return split


def evaluate_loss(
    model: Any, maker: BatchMaker, indices: NDArray[np.int64], batch_size: int
) -> tuple[float, float]:
    """Mean BCE and label accuracy (logit > 0) of ``model`` on fixed, seeded queries."""
    import torch

    model.eval()
    tot = acc = 0.0
    n = 0
    with torch.no_grad():
        for a in range(0, len(indices), batch_size):
            x, q, lab = maker.batch(indices[a : a + batch_size], "val", 0)
            logit = model(x, q)
            tot += float(
                torch.nn.functional.binary_cross_entropy_with_logits(logit, lab, reduction="sum")
            )
            acc += float(((logit > 0).float() == lab).float().sum())
            n += lab.numel()
    model.train()
    return tot / max(n, 1), acc / max(n, 1)


def resolve_device(device: str) -> str:
    """The torch device a run uses: ``"auto"`` -> ``"cuda"`` when torch sees a CUDA GPU, else
    ``"cpu"``; ``"cpu"``; ``"cuda"`` / ``"cuda:N"`` (a ``ValueError`` saying why when torch has
    no usable CUDA device). What is chosen is recorded in the run's config."""
    import torch

    d = str(device).strip().lower()
    if d == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if d == "cpu":
        return "cpu"
    if d == "cuda" or d.startswith("cuda:"):
        if not torch.cuda.is_available():
            why = "a CPU-only torch build" if torch.version.cuda is None else "no CUDA GPU visible"
            raise ValueError(
                f"--device {device}: CUDA is not available here ({why}); use auto or cpu"
            )
        if ":" in d:
            try:
                k = int(d.split(":", 1)[1])
            except ValueError:
                raise ValueError(f"--device {device}: expected cuda:N") from None
            if not 0 <= k < torch.cuda.device_count():
                raise ValueError(
                    f"--device {device}: only {torch.cuda.device_count()} CUDA device(s) here"
                )
        return d
    raise ValueError(f"--device {device}: choose auto, cpu, cuda or cuda:N")


def train(
    splits_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    config: TrainConfig | None = None,
    *,
    resume: bool = False,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    train_file: str | os.PathLike[str] | None = None,
    val_file: str | os.PathLike[str] | None = None,
) -> TrainResult:
    """Train on ``splits_dir/train_views.h5``, select on ``splits_dir/val.h5``, write ``out_dir``.

    ``resume``: continue from ``out_dir/last.pt`` (its config is used; ``config`` may only
    raise ``epochs`` / ``max_steps``). ``train_file`` / ``val_file`` override the two paths (the
    validation file must still hold the ``val`` split). Returns a :class:`TrainResult`.
    """
    import torch
    from tqdm.auto import tqdm

    from scdata.adapters.hypernet.model import Hypernet, get_config

    say = log or (lambda m: None)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    last_path, best_path = out / "last.pt", out / "best.pt"
    cfg = config or TrainConfig()
    ck: dict[str, Any] | None = None
    if resume:
        if not last_path.is_file():
            raise FileNotFoundError(
                f"{last_path}: nothing to resume (train without --resume first)"
            )
        ck = load_checkpoint(last_path, cfg.device)
        old = TrainConfig.from_dict(ck["train_config"])
        cfg = replace(
            old,
            epochs=cfg.epochs if config else old.epochs,
            max_steps=cfg.max_steps if config else old.max_steps,
        )
        say(f"resuming {last_path} at epoch {ck['epoch']}, batch {ck['batch']}, step {ck['step']}")
    sd = Path(splits_dir)
    tr_path = Path(train_file) if train_file is not None else sd / f"{TRAIN_SPLIT}.h5"
    va_path = Path(val_file) if val_file is not None else sd / f"{VALIDATION_SPLIT}.h5"
    for p in (tr_path, va_path):
        if not p.is_file():
            raise FileNotFoundError(f"{p}: no such split file (make splits with `scdata split`)")
    mcfg = get_config(cfg.model)
    setup_torch(cfg.seed, cfg.num_threads)
    model = Hypernet(mcfg).to(cfg.device)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    epoch, batch0, step, best = 0, 0, 0, math.inf
    history: list[dict[str, Any]] = []
    if ck is not None:
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        epoch, batch0, step = int(ck["epoch"]), int(ck["batch"]), int(ck["step"])
        best = float(ck["best_val_loss"])
        history = list(json.loads(ck["history"]))
        torch.set_rng_state(ck["torch_rng"])
    _atomic_write_json(
        out / "config.json",
        {
            "train": cfg.to_dict(),
            "model": mcfg.to_dict(),
            "train_file": str(tr_path),
            "val_file": str(va_path),
        },
    )

    with _open(tr_path, TRAIN_SPLIT) as tr, _open(va_path, VALIDATION_SPLIT) as va:
        if len(tr) == 0 or len(va) == 0:
            raise ValueError(f"empty split: {tr_path} has {len(tr)} samples, {va_path} {len(va)}")
        tmaker = BatchMaker(tr, cfg, mcfg.n_input_points)
        vmaker = BatchMaker(va, cfg, mcfg.n_input_points)
        nv = len(va) if cfg.val_max_samples is None else min(len(va), cfg.val_max_samples)
        val_idx = np.unique(np.linspace(0, len(va) - 1, nv).round().astype(np.int64))
        n_batches = math.ceil(len(tr) / cfg.batch_size)
        total = (
            cfg.epochs * n_batches
            if cfg.max_steps is None
            else min(cfg.max_steps, cfg.epochs * n_batches)
        )
        bar = tqdm(
            total=total, initial=min(step, total), unit="step", disable=not progress, desc="train"
        )

        def state(e: int, b: int) -> dict[str, Any]:
            return {
                "format": CHECKPOINT_FORMAT,
                "version": CHECKPOINT_VERSION,
                "model_config": mcfg.to_dict(),
                "train_config": cfg.to_dict(),
                "model": model.state_dict(),
                "optimizer": opt.state_dict(),
                "epoch": e,
                "batch": b,
                "step": step,
                "best_val_loss": best,
                "history": json.dumps(history, default=_json_default),
                "torch_rng": torch.get_rng_state(),
            }

        model.train()
        stop = False
        try:
            while epoch < cfg.epochs and not stop:
                t0 = time.perf_counter()
                perm = _rng(cfg.seed, "order", epoch).permutation(len(tr))
                losses: list[float] = []
                b = batch0
                for b in range(batch0, n_batches):
                    if cfg.max_steps is not None and step >= cfg.max_steps:
                        stop = True
                        break
                    x, q, lab = tmaker.batch(
                        perm[b * cfg.batch_size : (b + 1) * cfg.batch_size], "train", epoch
                    )
                    loss = torch.nn.functional.binary_cross_entropy_with_logits(model(x, q), lab)
                    for group in opt.param_groups:
                        group["lr"] = learning_rate(cfg, step, total)
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    if cfg.grad_clip is not None:
                        torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
                    opt.step()
                    step += 1
                    losses.append(float(loss.detach()))
                    bar.update(1)
                    bar.set_postfix(epoch=epoch, loss=f"{losses[-1]:.4f}")
                else:
                    b = n_batches
                partial = stop and b < n_batches  # max_steps reached mid-epoch
                epoch_done = epoch + 1
                rec: dict[str, Any] = {
                    "epoch": epoch,
                    "step": step,
                    "train_loss": float(np.mean(losses)) if losses else float("nan"),
                    "time_s": time.perf_counter() - t0,
                }
                if partial:
                    rec["batches"] = f"{batch0}..{b - 1} of {n_batches}"
                last_epoch = (
                    partial
                    or epoch_done >= cfg.epochs
                    or (cfg.max_steps is not None and step >= cfg.max_steps)
                )
                if epoch_done % cfg.val_every == 0 or last_epoch:
                    vl, vacc = evaluate_loss(model, vmaker, val_idx, cfg.val_batch_size)
                    rec.update(val_loss=vl, val_accuracy=vacc)
                    history.append(rec)
                    if vl < best:
                        best = vl
                        save_checkpoint(
                            best_path, state(epoch, b) if partial else state(epoch_done, 0)
                        )
                else:
                    history.append(rec)
                if partial:
                    save_checkpoint(last_path, state(epoch, b))
                    say(json.dumps(rec, default=_json_default))
                    _atomic_write_json(out / "history.json", history)
                    break
                say(json.dumps(rec, default=_json_default))
                epoch, batch0 = epoch_done, 0
                save_checkpoint(last_path, state(epoch, 0))
                _atomic_write_json(out / "history.json", history)
                if cfg.max_steps is not None and step >= cfg.max_steps:
                    stop = True
        finally:
            bar.close()
    _atomic_write_json(out / "history.json", history)
    return TrainResult(
        out_dir=out,
        steps=step,
        epochs_done=epoch,
        best_val_loss=best,
        history=history,
        last_checkpoint=last_path,
        best_checkpoint=best_path if best_path.is_file() else None,
    )

"""The one training engine of scdata's models (``scdata train``): Varley, USN, the hypernetwork.

:func:`train` runs any :data:`~scdata.models.config.NETWORKS` member on a folder of splits:
``train_views.h5`` for training, ``val.h5`` (when present) for model selection only. What
differs between the models is a small :class:`~scdata.models.tasks.Task` (how one sample
becomes tensors, the loss, the validation score: :mod:`scdata.models.tasks`); the loop, the
checkpoints (:mod:`scdata.models.checkpoints`), resume, the time budget and the history
(:mod:`scdata.models.history`) are shared.

* **Data**: the split reader (:class:`scdata.splits.reader.Split`), one item per sample made by
  the task and seeded by ``(seed, purpose, epoch, index)`` (the hypernetwork's input points and
  queries are drawn again each epoch), batched by a torch ``DataLoader`` over a per-epoch seeded
  permutation (``workers`` processes; the batches do not depend on their number). Varley and
  USN read the ``varley`` convention's ``partial_surface`` grid (1 where a voxel holds an
  observed point) and train against its ``gt_filled`` grid.
* **Losses**: Varley, per-voxel BCE with the prediction clipped to [1e-6, 1 - 1e-6], summed over
  the 64,000 voxels and averaged over the batch; USN, the same summed over the batch too; the
  hypernetwork, BCE with logits (mean) on its queries. Adam throughout.
* **Validation** (every ``val_every`` epochs and at the end, on ``val_max_samples`` evenly spaced
  ``val`` samples): Varley and USN, the mean 40^3 Jaccard of the prediction (> 0.5; USN with its
  dropout off) against ``gt_filled`` (higher is better); the hypernetwork, the mean BCE on fixed
  seeded queries (the seed's protocol; lower is better). ``best.pt`` is the best validation
  score. Without ``val.h5`` the run trains without validation, model selection or early
  stopping, says so, and ``best.pt`` is the final state.
* **Determinism**: torch seeded, deterministic algorithms, a fixed thread count; the same
  command gives the same weights on the same machine, and a resumed run the same weights as an
  uninterrupted one.
* **Run folder**: ``config.json``; ``last.pt`` (every epoch, or every
  ``checkpoint_every_s`` seconds at an epoch's end, and whenever ``max_steps`` / ``max_minutes``
  / early stopping / the last epoch ends a run), ``best.pt``; ``history.json`` (``provenance``,
  ``epochs``: per-epoch losses, validation scores and samples/s, ``steps``: the loss, learning
  rate and samples/s of every step); ``loss_curve.png``. Every file is written to a temporary
  and renamed into place; each checkpoint carries a fingerprint (model, config, architecture,
  the splits' sha256, seed, scdata and torch versions) and ``--resume`` refuses a run whose
  model, config, splits or seed differ, naming each difference.
* **Failures**: a non-finite loss stops the run (:class:`TrainingDiverged`) before the optimiser
  step, keeping the last good state in ``last.pt``.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from scdata.jobs import atomic_write_json, sha256_file
from scdata.models.checkpoints import (
    fingerprint_of,
    load_checkpoint,
    resume_differences,
    save_checkpoint,
)
from scdata.models.config import (
    MODEL_CHECKPOINT_FORMAT,
    MODEL_CHECKPOINT_VERSION,
    TRAIN_SPLIT,
    VALIDATION_SPLIT,
    TrainConfig,
    TrainResult,
    learning_rate,
)
from scdata.models.factory import arch_config
from scdata.models.history import json_default, plot_history
from scdata.models.runtime import TrainingDiverged, TrainingError, seeded_rng, setup_torch
from scdata.models.tasks import EpochItems, make_task, stack_items
from scdata.splits.reader import GridSel, Split


def resolve_device(device: str) -> str:
    """The torch device a run uses (recorded in the run's config).

    Parameters
    ----------
    device : str
        ``"auto"`` (``"cuda"`` when torch sees a CUDA GPU, else ``"cpu"``), ``"cpu"``,
        ``"cuda"`` or ``"cuda:N"``; case and surrounding blanks are ignored.

    Returns
    -------
    str
        ``"cpu"``, ``"cuda"`` or ``"cuda:N"``.

    Raises
    ------
    ValueError
        CUDA asked for where torch has no usable CUDA device (saying why), or an unknown name.
    """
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


def _open(path: Path, expected: str, grids: GridSel | None) -> Split:
    split = Split(path, grids=grids, n_points=None)
    if split.split_name != expected:
        split.close()
        raise TrainingError(
            f"{path}: holds split {split.split_name!r}, expected {expected!r}"
            + (
                " (model selection uses the validation split only, never a test split)"
                if expected == VALIDATION_SPLIT
                else ""
            )
        )
    return split


@dataclass
class _State:
    epoch: int = 0
    batch: int = 0
    step: int = 0
    best: float = math.nan
    since_best: int = 0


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
    """Train ``config.network`` on ``splits_dir/train_views.h5``, select on ``splits_dir/val.h5``
    (when present), write ``out_dir`` (module docstring).

    ``resume``: continue from ``out_dir/last.pt``: its settings are used (``config`` may change
    only ``epochs``, ``max_steps``, ``max_minutes`` and ``checkpoint_every_s``); a checkpoint
    whose model, config, architecture, splits or seed differ from ``config``'s is refused naming
    each difference.
    Without ``resume`` an ``out_dir`` holding a ``last.pt`` is refused (nothing is overwritten).
    ``train_file`` / ``val_file`` override the two paths (the validation file must hold the
    ``val`` split).

    Parameters
    ----------
    splits_dir : str or os.PathLike
        The folder of split files (``train_views.h5``, optionally ``val.h5``).
    out_dir : str or os.PathLike
        The run folder (module docstring: ``config.json``, ``last.pt``, ``best.pt``,
        ``history.json``, ``loss_curve.png``).
    config : TrainConfig, optional
        The run's settings (default ``TrainConfig()``).
    resume : bool, default False
        Continue the run in ``out_dir`` (above).
    progress : bool, default True
        Show a progress bar (tqdm).
    log : callable, optional
        Receives one line of text per event (epochs as JSON); default: silent.
    train_file, val_file : str or os.PathLike, optional
        Split files other than ``splits_dir``'s.

    Returns
    -------
    TrainResult
        Steps and epochs done, the history, the checkpoints, the best validation score and why
        the run stopped (:class:`~scdata.models.config.TrainResult`).

    Raises
    ------
    FileNotFoundError
        A missing split file, or nothing to resume.
    TrainingError
        A run that cannot start or resume (the message names the file or flag at fault).
    TrainingDiverged
        The training loss became non-finite (the last good state is kept in ``last.pt``).
    """
    import torch
    from tqdm.auto import tqdm

    say = log or (lambda m: None)
    out = Path(out_dir)
    last_path, best_path = out / "last.pt", out / "best.pt"
    cfg = config or TrainConfig()
    sd = Path(splits_dir)
    tr_path = Path(train_file) if train_file is not None else sd / f"{TRAIN_SPLIT}.h5"
    va_path: Path | None = Path(val_file) if val_file is not None else sd / f"{VALIDATION_SPLIT}.h5"
    if not tr_path.is_file():
        raise FileNotFoundError(f"{tr_path}: no such split file (make splits with `scdata split`)")
    if val_file is not None and not Path(val_file).is_file():
        raise FileNotFoundError(f"{val_file}: no such split file")
    if va_path is not None and not va_path.is_file():
        say(
            f"no validation split ({va_path} is missing): training without validation, model "
            "selection or early stopping; best.pt will be the final state"
        )
        va_path = None
    train_sha = sha256_file(tr_path)
    val_sha = sha256_file(va_path) if va_path is not None else None

    ck: dict[str, Any] | None = None
    if resume:
        if not last_path.is_file():
            raise FileNotFoundError(
                f"{last_path}: nothing to resume (train without --resume first)"
            )
        ck = load_checkpoint(last_path, "cpu")
        old = TrainConfig.from_dict(ck["train_config"])
        old_fp = dict(
            ck.get("fingerprint") or {"model": ck["network"], "config": old.model, "seed": old.seed}
        )
        new_arch = arch_config(cfg.network, cfg.model).to_dict()
        new_fp = fingerprint_of(cfg, new_arch, train_sha, val_sha)
        diff = resume_differences(old_fp, new_fp)
        if diff:
            raise TrainingError(
                f"{last_path}: cannot resume, this command differs from the run: "
                + "; ".join(diff)
                + " (use another --out for a new run)"
            )
        for k in ("scdata_version", "torch_version"):
            if k in old_fp and old_fp[k] != new_fp[k]:
                say(f"note: the run was made with {k} {old_fp[k]}, this is {new_fp[k]}")
        cfg = replace(
            old,
            epochs=cfg.epochs if config else old.epochs,
            max_steps=cfg.max_steps if config else old.max_steps,
            max_minutes=cfg.max_minutes if config else old.max_minutes,
            checkpoint_every_s=cfg.checkpoint_every_s if config else old.checkpoint_every_s,
            device=cfg.device,
        )
        say(f"resuming {last_path} at epoch {ck['epoch']}, batch {ck['batch']}, step {ck['step']}")
    elif last_path.is_file():
        raise TrainingError(
            f"{out}: already holds a run (last.pt); pass --resume to continue it, "
            "or choose another --out"
        )
    out.mkdir(parents=True, exist_ok=True)
    task = make_task(cfg)
    arch = arch_config(cfg.network, cfg.model)
    fp = fingerprint_of(cfg, arch.to_dict(), train_sha, val_sha)
    setup_torch(cfg.seed, cfg.num_threads)
    dev = torch.device(cfg.device)
    model = task.build(cfg).to(dev)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    st = _State()
    epochs_hist: list[dict[str, Any]] = []
    steps_hist: list[dict[str, Any]] = []
    if ck is not None:
        try:
            model.load_state_dict(ck["model"])
            opt.load_state_dict(ck["optimizer"])
        except (RuntimeError, ValueError, KeyError) as e:
            raise TrainingError(
                f"{last_path}: its weights do not fit {cfg.network} ({cfg.model}): {e}"
            ) from None
        st.epoch, st.batch, st.step = int(ck["epoch"]), int(ck["batch"]), int(ck["step"])
        st.best = float(ck.get("best", ck.get("best_val_loss", math.nan)))
        st.since_best = int(ck.get("since_best", 0))
        h = json.loads(ck["history"])
        if isinstance(h, dict):
            epochs_hist, steps_hist = list(h.get("epochs", [])), list(h.get("steps", []))
        else:  # the hypernetwork trainer's per-epoch list
            epochs_hist = list(h)
        torch.set_rng_state(ck["torch_rng"])
    provenance = {
        **fp,
        "val_key": task.val_key if va_path is not None else None,
        "higher_is_better": task.higher_is_better,
        "train_file": str(tr_path),
        "val_file": str(va_path) if va_path is not None else None,
        "device": cfg.device,
    }
    atomic_write_json(
        out / "config.json",
        {
            "train": cfg.to_dict(),
            "model": arch.to_dict(),
            "network": cfg.network,
            "fingerprint": fp,
            "train_file": str(tr_path),
            "val_file": str(va_path) if va_path is not None else None,
        },
    )

    def history() -> dict[str, Any]:
        return {"provenance": provenance, "epochs": epochs_hist, "steps": steps_hist}

    def state(e: int, b: int) -> dict[str, Any]:
        return {
            "format": MODEL_CHECKPOINT_FORMAT,
            "version": MODEL_CHECKPOINT_VERSION,
            "network": cfg.network,
            "fingerprint": fp,
            "model_config": arch.to_dict(),
            "train_config": cfg.to_dict(),
            "model": model.state_dict(),
            "optimizer": opt.state_dict(),
            "epoch": e,
            "batch": b,
            "step": st.step,
            "best": st.best,
            "best_key": task.val_key,
            "best_val_loss": st.best if task.val_key == "val_loss" else math.nan,
            "since_best": st.since_best,
            "history": json.dumps(history(), default=json_default),
            "torch_rng": torch.get_rng_state(),
        }

    def better(v: float) -> bool:
        if math.isnan(st.best):
            return True
        return v > st.best if task.higher_is_better else v < st.best

    va: Split | None = None
    t_begin = t_saved = time.perf_counter()
    budget_s = None if cfg.max_minutes is None else cfg.max_minutes * 60.0
    with _open(tr_path, TRAIN_SPLIT, task.grids) as tr:
        if va_path is not None:
            va = _open(va_path, VALIDATION_SPLIT, task.grids)
        try:
            if len(tr) == 0 or (va is not None and len(va) == 0):
                raise TrainingError(
                    f"empty split: {tr_path} has {len(tr)} samples"
                    + (f", {va_path} {len(va)}" if va is not None else "")
                )
            val_idx = np.zeros(0, np.int64)
            if va is not None:
                nv = len(va) if cfg.val_max_samples is None else min(len(va), cfg.val_max_samples)
                val_idx = np.unique(np.linspace(0, len(va) - 1, nv).round().astype(np.int64))
            n_batches = math.ceil(len(tr) / cfg.batch_size)
            total = (
                cfg.epochs * n_batches
                if cfg.max_steps is None
                else min(cfg.max_steps, cfg.epochs * n_batches)
            )
            bar = tqdm(
                total=total, initial=min(st.step, total), unit="step", disable=not progress,
                desc=f"train {cfg.network}",
            )  # fmt: skip
            model.train()
            stop_reason = ""
            try:
                while st.epoch < cfg.epochs and not stop_reason:
                    t0 = time.perf_counter()
                    perm = seeded_rng(cfg.seed, "order", st.epoch).permutation(len(tr))
                    batches = [
                        perm[b * cfg.batch_size : (b + 1) * cfg.batch_size].tolist()
                        for b in range(st.batch, n_batches)
                    ]
                    loader: Any = torch.utils.data.DataLoader(
                        EpochItems(task, tr, "train", st.epoch),  # type: ignore[arg-type]
                        batch_sampler=batches,
                        num_workers=cfg.workers,
                        collate_fn=stack_items,
                    )
                    losses: list[float] = []
                    n_samples = 0
                    b = st.batch
                    it = iter(loader)
                    for b in range(st.batch, n_batches):
                        if cfg.max_steps is not None and st.step >= cfg.max_steps:
                            stop_reason = "max_steps"
                            break
                        if budget_s is not None and time.perf_counter() - t_begin >= budget_s:
                            stop_reason = "max_minutes"
                            break
                        ts = time.perf_counter()
                        batch = [t.to(dev) for t in next(it)]
                        loss = task.loss(model, batch)
                        lv = float(loss.detach())
                        if not math.isfinite(lv):
                            ok = all(bool(torch.isfinite(p).all()) for p in model.parameters())
                            if ok:
                                save_checkpoint(last_path, state(st.epoch, b))
                            epochs_hist.append(
                                {"epoch": st.epoch, "step": st.step, "stopped": "non-finite loss"}
                            )
                            atomic_write_json(out / "history.json", history())
                            raise TrainingDiverged(
                                f"{cfg.network} ({cfg.model}): the training loss is {lv} at step "
                                f"{st.step + 1} (epoch {st.epoch}, batch {b}); stopped before the "
                                "optimiser step. "
                                + (
                                    f"The last good state (step {st.step}) is in {last_path}."
                                    if ok
                                    else f"The weights are no longer finite; {last_path} keeps "
                                    "the last checkpoint written before."
                                )
                                + " Try a lower --lr."
                            )
                        lr = learning_rate(cfg, st.step, total)
                        for group in opt.param_groups:
                            group["lr"] = lr
                        opt.zero_grad(set_to_none=True)
                        loss.backward()
                        if cfg.grad_clip is not None:
                            torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
                        opt.step()
                        st.step += 1
                        nb = len(batch[0])
                        n_samples += nb
                        sps = nb / max(time.perf_counter() - ts, 1e-9)
                        losses.append(lv)
                        steps_hist.append(
                            {"step": st.step, "epoch": st.epoch, "loss": lv, "lr": lr,
                             "samples_per_s": sps}
                        )  # fmt: skip
                        bar.update(1)
                        bar.set_postfix(epoch=st.epoch, loss=f"{lv:.4g}", samples_s=f"{sps:.1f}")
                    else:
                        b = n_batches
                    partial = bool(stop_reason) and b < n_batches
                    epoch_done = st.epoch + 1
                    dt = time.perf_counter() - t0
                    rec: dict[str, Any] = {
                        "epoch": st.epoch,
                        "step": st.step,
                        "train_loss": float(np.mean(losses)) if losses else float("nan"),
                        "time_s": dt,
                        "samples_per_s": n_samples / dt if dt > 0 else float("nan"),
                    }
                    if partial:
                        rec["batches"] = f"{st.batch}..{b - 1} of {n_batches}"
                        rec["stopped"] = stop_reason
                    last_epoch = (
                        partial
                        or epoch_done >= cfg.epochs
                        or (cfg.max_steps is not None and st.step >= cfg.max_steps)
                    )
                    resume_at = (st.epoch, b) if partial else (epoch_done, 0)
                    if va is not None and (epoch_done % cfg.val_every == 0 or last_epoch):
                        scores = task.validate(model, va, val_idx, cfg.val_batch_size, cfg.device)
                        rec.update(scores)
                        if better(scores[task.val_key]):
                            st.best, st.since_best = scores[task.val_key], 0
                            save_checkpoint(best_path, state(*resume_at))
                        else:
                            st.since_best += 1
                            if cfg.patience is not None and st.since_best >= cfg.patience:
                                stop_reason = "early stopping"
                                rec["stopped"] = (
                                    f"early stopping: no better {task.val_key} in "
                                    f"{st.since_best} validations"
                                )
                    epochs_hist.append(rec)
                    say(json.dumps(rec, default=json_default))
                    st.epoch, st.batch = resume_at
                    if cfg.max_steps is not None and st.step >= cfg.max_steps:
                        stop_reason = stop_reason or "max_steps"
                    now = time.perf_counter()
                    # the run's end (its last epoch, max_steps, early stopping) always saves
                    if last_epoch or stop_reason or now - t_saved >= cfg.checkpoint_every_s:
                        save_checkpoint(last_path, state(st.epoch, st.batch))
                        atomic_write_json(out / "history.json", history())
                        t_saved = now
                    if partial:
                        break
            finally:
                bar.close()
            if stop_reason == "max_minutes":
                say(
                    f"--max-minutes {cfg.max_minutes:g} reached at step {st.step}; {last_path} written"
                )
            if va is None:
                save_checkpoint(best_path, state(st.epoch, st.batch))
        finally:
            if va is not None:
                va.close()
    atomic_write_json(out / "history.json", history())
    try:
        plot_history(history(), out / "loss_curve.png")
    except (ImportError, OSError, ValueError) as e:  # a plot never fails a finished run
        say(f"loss_curve.png not written: {e}")
    best_rec = next(
        (e for e in reversed(epochs_hist) if task.val_key in e and e[task.val_key] == st.best),
        None,
    )
    return TrainResult(
        out_dir=out,
        steps=st.step,
        epochs_done=st.epoch,
        best_val_loss=float(best_rec["val_loss"])
        if best_rec and "val_loss" in best_rec
        else math.nan,
        history=epochs_hist,
        last_checkpoint=last_path,
        best_checkpoint=best_path if best_path.is_file() else None,
        best_metric=task.val_key if va is not None else None,
        best_score=st.best,
        stopped=stop_reason or "done",
    )

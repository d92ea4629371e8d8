"""A PyTorch-style ``Dataset`` over a split file, and a ``collate`` for variable-size clouds.

torch is imported only when items are made. The HDF5 file is opened lazily, in the process
that reads (each ``DataLoader`` worker opens its own handle on first use; a handle is never
inherited across ``fork`` nor pickled), and the input points are drawn afresh each epoch
(:meth:`SplitDataset.set_epoch`), seeded by ``(seed, epoch, index)``: the same item for the
same epoch whatever the worker, order or batch.

>>> ds = SplitDataset("splits/train_views.h5", n_points=2048)     # doctest: +SKIP
>>> loader = torch.utils.data.DataLoader(ds, batch_size=8, num_workers=2, collate_fn=collate)
>>> for epoch in range(10):
...     ds.set_epoch(epoch)                                        # before iterating
...     for batch in loader: ...
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from scdata.splits.reader import DEFAULT_INPUT_POINTS, GridSel, Sample, Split, fixed_size


def epoch_rng(seed: int, epoch: int, index: int) -> np.random.Generator:
    """The input-point RNG of sample ``index`` in ``epoch``: Philox keyed by
    ``(seed, epoch, index)``; epoch 0 is :func:`scdata.splits.reader.sample_rng` ``(seed, index)``
    (the draw of ``open_split(..., n_points=N, seed=seed)`` and of the bench)."""
    if not 0 <= int(seed) < 2**32 or not 0 <= int(epoch) < 2**32:
        raise ValueError(f"seed and epoch must be in [0, 2**32), got {seed}, {epoch}")
    key = (((int(epoch) << 32) | int(seed)) << 64) | (int(index) & (2**64 - 1))
    return np.random.Generator(np.random.Philox(key=key))


class SplitDataset:
    """``len`` / ``__getitem__`` over a split, returning dicts of tensors.

    Each item: ``partial`` (n_points, 3) float32 camera frame (a fixed-size draw, default 2048,
    see :func:`scdata.splits.reader.fixed_size`, redrawn each epoch; ``n_points=None``: the
    whole cloud, variable size: batch with :func:`collate`), ``gt`` (S, 3) float32 in
    ``gt_frame``, ``camera_from_object`` (4, 4) float64, ``grid/<convention>/<kind>``
    (40, 40, 40) bool for the selected grids, ``index``, ``sample_id`` and ``epoch``.

    Safe with ``DataLoader(num_workers > 0)`` under fork or spawn: the split file is opened
    on first access in the process that reads (the parent's handle, if any, is never used in a
    child: the owning process id is checked), and pickling sends only the path and settings.
    It is a duck-typed map-style dataset, so torch is not needed to build it.

    Epochs: call :meth:`set_epoch` before each epoch's iteration (as with torch's
    ``DistributedSampler``). A ``DataLoader`` with ``persistent_workers=True`` keeps the
    workers' copies, which then do not see the new epoch: use the default
    ``persistent_workers=False`` for fresh draws.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        n_points: int | None = DEFAULT_INPUT_POINTS,
        grids: GridSel | str | None = None,
        seed: int = 0,
        gt_frame: str = "camera",
    ) -> None:
        if gt_frame not in ("camera", "object"):
            raise ValueError(f"gt_frame must be 'camera' or 'object', got {gt_frame!r}")
        if n_points is not None and n_points <= 0:
            raise ValueError(f"n_points must be positive, got {n_points}")
        self.path = Path(path)
        self.n_points = n_points
        self.grids = grids
        self.seed = int(seed)
        self.gt_frame = gt_frame
        self.epoch = 0
        # read the length (and check the file) now, then close: no handle outlives this call
        with Split(self.path, grids=grids, n_points=None, seed=seed) as sp:
            self._n = len(sp)
        self._split: Split | None = None
        self._pid = -1

    # -- the lazily opened handle ------------------------------------------------------------
    @property
    def split(self) -> Split:
        """The split, opened in this process on first use."""
        if self._split is None or self._pid != os.getpid():
            # A handle made in another process (inherited under fork) is dropped unused.
            self._split = Split(self.path, grids=self.grids, n_points=None, seed=self.seed)
            self._pid = os.getpid()
        return self._split

    def close(self) -> None:
        if self._split is not None and self._pid == os.getpid():
            self._split.close()
        self._split = None

    def __getstate__(self) -> dict[str, Any]:
        st = dict(self.__dict__)
        st["_split"], st["_pid"] = None, -1
        return st

    def __setstate__(self, st: dict[str, Any]) -> None:
        self.__dict__.update(st)

    # -- items -------------------------------------------------------------------------------
    def set_epoch(self, epoch: int) -> None:
        """Draw the input points of ``epoch`` from now on."""
        if int(epoch) < 0:
            raise ValueError(f"epoch must be >= 0, got {epoch}")
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, i: int) -> dict[str, Any]:
        if not -self._n <= int(i) < self._n:
            raise IndexError(f"index {i} out of range for {self._n} samples")
        return self.to_item(self.split[int(i) % self._n])

    def to_item(self, s: Sample) -> dict[str, Any]:
        import torch

        gt = s.gt_points_camera if self.gt_frame == "camera" else s.gt_points_object
        pts = s.partial_points
        if self.n_points is not None:
            rng = epoch_rng(self.seed, self.epoch, s.index)
            pts = fixed_size(pts, self.n_points, rng, s.sample_id)
        item: dict[str, Any] = {
            "index": s.index,
            "sample_id": s.sample_id,
            "epoch": self.epoch,
            "partial": torch.from_numpy(np.array(pts, np.float32, copy=True)),
            "gt": torch.from_numpy(np.array(gt, np.float32, copy=True)),
            "camera_from_object": torch.from_numpy(s.camera_from_object.copy()),
        }
        for c, k in s.packed_grids:
            item[f"grid/{c}/{k}"] = torch.from_numpy(s.grid(c, k))
        return item


def collate(items: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Batch :class:`SplitDataset` items whose clouds may differ in size.

    Tensors of one shape across the batch are stacked (``(B, ...)``). Point clouds of
    different sizes (``partial`` with ``n_points=None``, ``gt`` of objects with different
    sample counts) are zero-padded to the longest: ``key`` (B, N_max, 3), ``key_lengths``
    (B,) int64 and ``key_mask`` (B, N_max) bool (True on real points), the padded layout of
    PyTorch3D's ``Pointclouds.points_padded``. Every other value (ids, ints) becomes a list,
    ``index`` and ``epoch`` a (B,) int64 tensor."""
    import torch

    if not items:
        raise ValueError("collate: empty batch")
    out: dict[str, Any] = {}
    for k in items[0]:
        vals = [it[k] for it in items]
        if isinstance(vals[0], torch.Tensor):
            shapes = {tuple(v.shape) for v in vals}
            if len(shapes) == 1:
                out[k] = torch.stack(vals)
                continue
            if any(v.ndim != 2 for v in vals) or len({v.shape[1] for v in vals}) != 1:
                raise ValueError(f"collate: {k!r} has shapes {sorted(shapes)}: cannot pad")
            lengths = torch.tensor([len(v) for v in vals], dtype=torch.int64)
            n = int(lengths.max())
            pad = vals[0].new_zeros((len(vals), n, vals[0].shape[1]))
            for b, v in enumerate(vals):
                pad[b, : len(v)] = v
            out[k] = pad
            out[f"{k}_lengths"] = lengths
            out[f"{k}_mask"] = torch.arange(n)[None, :] < lengths[:, None]
        elif k in ("index", "epoch"):
            out[k] = torch.tensor(vals, dtype=torch.int64)
        else:
            out[k] = list(vals)
    return out

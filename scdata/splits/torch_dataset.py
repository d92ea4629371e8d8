"""A PyTorch-style ``Dataset`` over a split file; torch is imported only when items are made."""

from __future__ import annotations

import os
from typing import Any

from scdata.splits.reader import DEFAULT_INPUT_POINTS, GridSel, Sample, Split


class SplitDataset:
    """``len`` / ``__getitem__`` over a split, returning dicts of tensors.

    Each item: ``partial`` (n_points, 3) float32 camera frame (fixed size, default 2048, see
    :func:`scdata.splits.reader.fixed_size`), ``gt`` (S, 3) float32 camera frame,
    ``camera_from_object`` (4, 4) float64, ``grid/<convention>/<kind>`` (40, 40, 40) bool for the
    selected grids, ``index`` and ``sample_id``. Safe with ``DataLoader(num_workers > 0)``: the
    file is reopened in each worker. It is a duck-typed map-style dataset, so torch is not
    needed to build it; pass it to ``torch.utils.data.DataLoader`` as is.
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
        self.split = Split(path, grids=grids, n_points=n_points, seed=seed)
        self.gt_frame = gt_frame

    def __len__(self) -> int:
        return len(self.split)

    def __getitem__(self, i: int) -> dict[str, Any]:
        return self.to_item(self.split[i])

    def to_item(self, s: Sample) -> dict[str, Any]:
        import torch

        gt = s.gt_points_camera if self.gt_frame == "camera" else s.gt_points_object
        item: dict[str, Any] = {
            "index": s.index,
            "sample_id": s.sample_id,
            "partial": torch.from_numpy(s.partial_points.copy()),
            "gt": torch.from_numpy(gt.copy()),
            "camera_from_object": torch.from_numpy(s.camera_from_object.copy()),
        }
        for c, k in s.packed_grids:
            item[f"grid/{c}/{k}"] = torch.from_numpy(s.grid(c, k))
        return item

"""The bench's figures: the gallery (as in the seed's Figure 1) and per-object bars by model.

The gallery has one row per sample and the columns *partial* | one completion per model,
coloured by its per-point confidence (viridis, 0 to 1; grey when the model gives none) |
*ground truth*, drawn as 3-D scatter plots in the camera frame (metres; the camera looks along
+z, shown from an oblique viewpoint so the completed back side is visible). Every figure is a
``matplotlib.figure.Figure`` on the Agg canvas: no pyplot state.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from scdata.report.plots import _figure, _save

#: Points drawn per panel (a seeded subset).
PANEL_POINTS = 2500


def _subset(p: NDArray[Any], n: int, seed: int = 0) -> NDArray[np.intp]:
    if len(p) <= n:
        return np.arange(len(p))
    return np.sort(np.random.default_rng(seed).choice(len(p), n, replace=False))


def _scatter(
    ax: Any,
    pts: NDArray[Any],
    conf: NDArray[Any] | None,
    title: str,
    lims: tuple[NDArray[np.float64], NDArray[np.float64]],
) -> Any:
    idx = _subset(pts, PANEL_POINTS)
    p = np.asarray(pts)[idx]
    sc = None
    if len(p):
        # Plot (x, z, -y): camera z (depth) becomes the plot's y axis, image up is up.
        if conf is None:
            ax.scatter(p[:, 0], p[:, 2], -p[:, 1], s=0.6, c="0.35", depthshade=False)
        else:
            sc = ax.scatter(p[:, 0], p[:, 2], -p[:, 1], s=0.6, c=np.asarray(conf)[idx],
                            cmap="viridis", vmin=0.0, vmax=1.0, depthshade=False)  # fmt: skip
    lo, hi = lims
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[2], hi[2])
    ax.set_zlim(-hi[1], -lo[1])
    ax.view_init(elev=20, azim=-60)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_zticks([])
    ax.set_title(title, fontsize="small")
    return sc


def plot_gallery(
    samples: Sequence[Any],
    completions: Mapping[str, Mapping[int, tuple[NDArray[Any], NDArray[Any] | None]]],
    path: str | os.PathLike[str],
    dpi: int = 90,
) -> Path:
    """``samples``: :class:`~scdata.splits.Sample` objects; ``completions[model][index]`` =
    ``(points, confidence or None)`` in the camera frame (absent: the model failed there)."""
    models = list(completions)
    ncol = len(models) + 2
    nrow = max(1, len(samples))
    fig = _figure(2.3 * ncol, 2.4 * nrow + 0.4)
    last = None
    for r, s in enumerate(samples):
        gt = np.asarray(s.gt_points_camera)
        part = np.asarray(s.partial_points)
        lo, hi = gt.min(axis=0), gt.max(axis=0)
        half = 0.55 * float((hi - lo).max())
        mid = (lo + hi) / 2
        lims = (mid - half, mid + half)
        panels: list[tuple[str, NDArray[Any], NDArray[Any] | None]] = [
            (f"partial\n{s.sample_id}", part, None)
        ]
        for m in models:
            got = completions[m].get(s.index)
            if got is None:
                panels.append((f"{m}\n(failed)", np.zeros((0, 3)), None))
            else:
                panels.append((m, got[0], got[1]))
        panels.append(("ground truth", gt, None))
        for c, (title, pts, conf) in enumerate(panels):
            ax = fig.add_subplot(nrow, ncol, r * ncol + c + 1, projection="3d")
            sc = _scatter(ax, pts, conf, title, lims)
            last = sc if sc is not None else last
    if last is not None:
        cax = fig.add_axes((0.3, 0.01, 0.4, 0.012))
        fig.colorbar(last, cax=cax, orientation="horizontal", label="confidence")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    fig.savefig(tmp, format="png", dpi=dpi)
    os.replace(tmp, out)
    return out


def plot_models_per_object(
    summaries: Mapping[str, Mapping[str, Any]],
    split: str,
    metric: str,
    path: str | os.PathLike[str],
    dpi: int = 100,
) -> Path:
    """Grouped horizontal bars: per object of ``split``, each model's mean ``metric`` with its
    95% bootstrap CI (from :func:`scdata.report.tables.bench_summaries`)."""
    models = list(summaries)
    objs: list[str] = []
    for s in summaries.values():
        for o in s.get("splits", {}).get(split, {}).get("by_object", {}):
            if o not in objs:
                objs.append(o)
    objs.sort()
    fig = _figure(7.5, max(2.5, 0.22 * len(objs) * max(1, len(models)) * 0.6 + 1.5))
    ax = fig.add_subplot(1, 1, 1)
    h = 0.8 / max(1, len(models))
    for k, m in enumerate(models):
        by = summaries[m].get("splits", {}).get(split, {}).get("by_object", {})
        y, mean, lo, hi = [], [], [], []
        for i, o in enumerate(objs):
            d = by.get(o, {}).get("metrics", {}).get(metric)
            if not d or d.get("mean") is None or not math.isfinite(float(d["mean"])):
                continue
            y.append(i + (k - (len(models) - 1) / 2) * h)
            mean.append(float(d["mean"]))
            lo.append(float(d["ci_low"]))
            hi.append(float(d["ci_high"]))
        if y:
            mu = np.array(mean)
            ax.barh(y, mu, height=h, label=m, color=f"C{k % 10}", alpha=0.85)
            ax.errorbar(mu, y, xerr=[mu - np.array(lo), np.array(hi) - mu], fmt="none",
                        ecolor="k", capsize=1.5, lw=0.7)  # fmt: skip
    ax.set_yticks(range(len(objs)), objs, fontsize="x-small")
    ax.invert_yaxis()
    ax.set_xlabel(f"{metric} (mean, 95% CI)")
    ax.set_title(f"{split}: {metric} per object", fontsize="small")
    if models:
        ax.legend(fontsize="x-small", loc="best")
    return _save(fig, path, dpi)

"""PNG plots of scores: distributions per split, per-object bars with CIs, paired comparisons.

Every function draws on a fresh ``matplotlib.figure.Figure`` with the Agg canvas (no pyplot, no
global state, safe in worker processes) and returns the path written. Inputs are the rows of
:mod:`scdata.metrics.scoring` (dicts with ``split``, ``object`` and metric columns), the summary
of :func:`scdata.metrics.scoring.summarize_rows`, or :class:`~scdata.metrics.stats.PairedComparison`
objects. NaN scores (missing / invalid samples) are left out of every plot and counted in titles.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

DEFAULT_DPI = 110


def _figure(w: float, h: float) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h))
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, path: str | os.PathLike[str], dpi: int) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    fig.tight_layout()
    fig.savefig(tmp, format="png", dpi=dpi)
    os.replace(tmp, out)
    return out


def _values(rows: Sequence[Mapping[str, Any]], metric: str) -> NDArray[np.float64]:
    v = np.array(
        [float(r[metric]) if isinstance(r.get(metric), int | float) else np.nan for r in rows],
        dtype=np.float64,
    )
    return v


def _groups(rows: Sequence[Mapping[str, Any]], key: str) -> dict[str, list[Mapping[str, Any]]]:
    g: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        g.setdefault(str(r.get(key, "")), []).append(r)
    return g


def safe_name(s: str) -> str:
    """A file-name-safe form of a metric name (``fscore@0.01`` -> ``fscore_at_0.01``)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", s.replace("@", "_at_"))


def plot_distributions(
    rows: Sequence[Mapping[str, Any]],
    metrics: Sequence[str],
    path: str | os.PathLike[str],
    group: str = "split",
    dpi: int = DEFAULT_DPI,
) -> Path:
    """One panel per metric: a violin (with median and mean marks) per ``group`` value."""
    if not metrics:
        raise ValueError("plot_distributions: no metrics given")
    groups = _groups(rows, group)
    names = sorted(groups)
    ncol = min(3, len(metrics))
    nrow = math.ceil(len(metrics) / ncol)
    fig = _figure(4.2 * ncol, 3.4 * nrow)
    for i, m in enumerate(metrics):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        data, labels = [], []
        for n in names:
            v = _values(groups[n], m)
            f = v[np.isfinite(v)]
            if len(f):
                data.append(f)
                labels.append(f"{n or '-'}\n(n={len(f)}, nan={len(v) - len(f)})")
        if not data:
            ax.text(0.5, 0.5, "no finite scores", ha="center", va="center", transform=ax.transAxes)
        elif all(len(d) >= 2 and np.ptp(d) > 0 for d in data):
            ax.violinplot(data, showmedians=True, showextrema=True)
            ax.plot(range(1, len(data) + 1), [d.mean() for d in data], "k^", ms=5, label="mean")
            ax.set_xticks(range(1, len(data) + 1), labels, fontsize="x-small", rotation=25)
        else:  # a violin of constant values is degenerate: a histogram says the same
            for d, lab in zip(data, labels):
                ax.hist(d, bins=20, alpha=0.6, label=lab.replace("\n", " "))
            ax.legend(fontsize="x-small")
        ax.set_title(m)
    return _save(fig, path, dpi)


def plot_histograms(
    rows: Sequence[Mapping[str, Any]],
    metric: str,
    path: str | os.PathLike[str],
    group: str = "split",
    bins: int = 30,
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Overlaid histograms of one metric, one per ``group`` value."""
    fig = _figure(5.5, 3.8)
    ax = fig.add_subplot(1, 1, 1)
    for n, rs in sorted(_groups(rows, group).items()):
        v = _values(rs, metric)
        f = v[np.isfinite(v)]
        if len(f):
            ax.hist(f, bins=bins, alpha=0.55, label=f"{n or '-'} (n={len(f)})")
    ax.set_xlabel(metric)
    ax.set_ylabel("samples")
    ax.legend(fontsize="small")
    return _save(fig, path, dpi)


def plot_per_object(
    summary: Mapping[str, Any],
    metric: str,
    path: str | os.PathLike[str],
    split: str | None = None,
    max_objects: int = 40,
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Horizontal bars: per-object mean of ``metric`` with its bootstrap CI, one split (default:
    the first). With more than ``max_objects`` objects the lowest and highest means are shown."""
    splits = summary.get("splits", {})
    if not splits:
        raise ValueError("plot_per_object: the summary has no splits")
    s = split if split is not None else next(iter(splits))
    objs = splits[s].get("by_object", {})
    items = []
    for name, e in objs.items():
        d = e["metrics"].get(metric)
        if d and d.get("mean") is not None and np.isfinite(d["mean"]):
            items.append((name, float(d["mean"]), d.get("ci_low"), d.get("ci_high"), int(d["n"])))
    items.sort(key=lambda t: t[1])
    title = (
        f"{s}: {metric} per object (mean, {int(100 * float(summary.get('confidence', 0.95)))}% CI)"
    )
    if len(items) > max_objects:
        k = max_objects // 2
        title += f"; lowest and highest {k} of {len(items)}"
        items = items[:k] + items[-k:]
    fig = _figure(7.0, max(2.5, 0.28 * len(items) + 1.2))
    ax = fig.add_subplot(1, 1, 1)
    if items:
        y = np.arange(len(items))
        means = np.array([t[1] for t in items])
        lo = np.array([t[2] if t[2] is not None else t[1] for t in items], dtype=np.float64)
        hi = np.array([t[3] if t[3] is not None else t[1] for t in items], dtype=np.float64)
        ax.barh(y, means, color="C0", alpha=0.75)
        ax.errorbar(means, y, xerr=[means - lo, hi - means], fmt="none", ecolor="k", capsize=2)
        ax.set_yticks(y, [f"{t[0]} (n={t[4]})" for t in items], fontsize="x-small")
    else:
        ax.text(0.5, 0.5, "no finite scores", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel(metric)
    ax.set_title(title, fontsize="small")
    return _save(fig, path, dpi)


def save_score_plots(
    rows: Sequence[Mapping[str, Any]],
    summary: Mapping[str, Any],
    out_dir: str | os.PathLike[str],
    metrics: Sequence[str] | None = None,
    curves: Mapping[str, Any] | None = None,
    calibrations: Mapping[str, Mapping[str, Any]] | None = None,
    dpi: int = DEFAULT_DPI,
) -> dict[str, Path]:
    """The standard plots of a score folder: distributions (Jaccard, chamfer) per split,
    per-object bars of the headline metrics per split, and the pooled confidence plots
    (``curves``: split -> PrecisionCurve or None; ``calibrations``: split -> convention ->
    Calibration). Returns ``{name: path}``."""
    from scdata.metrics.confidence import save_confidence_plots

    out = Path(out_dir)
    present = [m for m in (summary.get("metrics") or [])]
    if metrics is None:
        metrics = [m for m in present if m.startswith(("jaccard_surface_", "jaccard_filled_"))]
        metrics += [m for m in ("chamfer_l1", "chamfer_l2") if m in present]
        metrics = [m for m in metrics if np.isfinite(_values(rows, m)).any()]
    files: dict[str, Path] = {}
    if metrics:
        files["distributions"] = plot_distributions(
            rows, metrics, out / "distributions.png", dpi=dpi
        )
    for s, e in summary.get("splits", {}).items():
        objs = e.get("by_object", {})
        heads = sorted({m for o in objs.values() for m in o["metrics"]})
        for m in heads:
            if not any(o["metrics"][m].get("n", 0) for o in objs.values() if m in o["metrics"]):
                continue
            key = f"per_object_{s}_{safe_name(m)}"
            files[key] = plot_per_object(summary, m, out / f"{key}.png", split=s, dpi=dpi)
    for s, c in (curves or {}).items():
        if c is not None:
            key = f"confidence_{s}"
            files[key] = save_confidence_plots(
                out / f"{key}.png", curve=c, title=f"{s}: pooled", dpi=dpi
            )
    for s, cals in (calibrations or {}).items():
        for conv, cal in cals.items():
            key = f"calibration_{s}_{conv}"
            files[key] = save_confidence_plots(
                out / f"{key}.png", calibration=cal, title=f"{s}: {conv} grid", dpi=dpi
            )
    return files


def plot_paired_differences(
    comparisons: Mapping[str, Mapping[str, Any]],
    path: str | os.PathLike[str],
    label_a: str = "A",
    label_b: str = "B",
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Mean difference (A - B) with its bootstrap CI, per split, one panel per metric.

    ``comparisons``: metric -> split -> :class:`~scdata.metrics.stats.PairedComparison` (or its
    ``as_dict()``)."""
    metrics = list(comparisons)
    if not metrics:
        raise ValueError("plot_paired_differences: nothing to plot")
    ncol = min(3, len(metrics))
    nrow = math.ceil(len(metrics) / ncol)
    fig = _figure(4.2 * ncol, 3.2 * nrow)
    for i, m in enumerate(metrics):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        splits = list(comparisons[m])
        ds = [_as_dict(comparisons[m][s]) for s in splits]
        y = np.arange(len(splits))
        mean = np.array([_f(d["mean_diff"]) for d in ds])
        lo = np.array([_f(d["ci_low"]) for d in ds])
        hi = np.array([_f(d["ci_high"]) for d in ds])
        ok = np.isfinite(mean)
        ax.errorbar(mean[ok], y[ok], xerr=[(mean - lo)[ok], (hi - mean)[ok]], fmt="o", capsize=3)
        ax.axvline(0.0, color="k", lw=1, ls="--")
        labels = [f"{s}\n(n={d['n']}, p={_f(d['wilcoxon_p']):.2g})" for s, d in zip(splits, ds)]
        ax.set_yticks(y, labels, fontsize="x-small")
        ax.set_title(f"{m}: {label_a} - {label_b}", fontsize="small")
    return _save(fig, path, dpi)


def plot_paired_scatter(
    pairs: Mapping[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
    path: str | os.PathLike[str],
    metric: str,
    label_a: str = "A",
    label_b: str = "B",
    dpi: int = DEFAULT_DPI,
) -> Path:
    """Per-sample scatter of ``metric``: A on x, B on y, one colour per split, and the diagonal."""
    fig = _figure(5.0, 5.0)
    ax = fig.add_subplot(1, 1, 1)
    lo, hi = np.inf, -np.inf
    for s, (a, b) in pairs.items():
        ok = np.isfinite(a) & np.isfinite(b)
        if ok.any():
            ax.scatter(a[ok], b[ok], s=6, alpha=0.5, label=f"{s} (n={int(ok.sum())})")
            lo = min(lo, float(a[ok].min()), float(b[ok].min()))
            hi = max(hi, float(a[ok].max()), float(b[ok].max()))
    if np.isfinite(lo):
        ax.plot([lo, hi], [lo, hi], "k--", lw=1)
        ax.legend(fontsize="small")
    ax.set_xlabel(f"{metric} ({label_a})")
    ax.set_ylabel(f"{metric} ({label_b})")
    return _save(fig, path, dpi)


def _as_dict(x: Any) -> Mapping[str, Any]:
    return x if isinstance(x, Mapping) else x.as_dict()


def _f(v: Any) -> float:
    return float(v) if v is not None else float("nan")

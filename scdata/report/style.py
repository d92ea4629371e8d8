"""One look for every figure: a colour and an order per model, axis labels with units.

Every figure of a report takes its models in the same order (the order the bench ran them) and
each model keeps its colour in every figure (:func:`model_colours`): the built-in references
have fixed colours (``partial`` grey, ``oracle`` black), every other model takes the next
colour of matplotlib's ``tab10`` cycle in order. Metric values are stored in SI units (metres,
metres^2); :func:`metric_axis` says how a metric is shown: its label with the unit, and the
factor from the stored value (chamfer and Hausdorff distances are shown in millimetres).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

#: Fixed colours of the built-in reference adapters (the same in every report).
REFERENCE_COLOURS = {"partial": "#7f7f7f", "oracle": "#000000"}
#: matplotlib's tab10 without its grey (taken by ``partial``).
_CYCLE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
    "#8c564b", "#e377c2", "#bcbd22", "#17becf",
)  # fmt: skip


def model_colours(models: Sequence[str]) -> dict[str, str]:
    """``{model: colour}`` for ``models`` in their order (see the module docstring)."""
    out: dict[str, str] = {}
    k = 0
    for m in models:
        if m in out:
            continue
        if m in REFERENCE_COLOURS:
            out[m] = REFERENCE_COLOURS[m]
        else:
            out[m] = _CYCLE[k % len(_CYCLE)]
            k += 1
    return out


@dataclass(frozen=True)
class MetricAxis:
    """How a metric is drawn: ``label`` (with the unit), ``scale`` (shown = stored x scale),
    ``lo`` / ``hi`` (the metric's natural range, None when unbounded), ``higher_is_better``."""

    label: str
    unit: str
    scale: float
    lo: float | None
    hi: float | None
    higher_is_better: bool

    def text(self) -> str:
        return f"{self.label} [{self.unit}]"


_JACC = re.compile(r"^(jaccard|voxel_precision|voxel_recall)_(surface|filled)_(\w+)$")
_TAU = re.compile(r"^(fscore|precision|recall|conf_auc|conf_precision_all)@(.+)$")


def _tau_text(t: str) -> str:
    try:
        v = float(t)
    except ValueError:
        return t
    return f"{v * 100:g} cm" if v < 1 else f"{v:g} m"


def metric_axis(metric: str) -> MetricAxis:
    """The display of a score column (see :mod:`scdata.metrics.schema` for the columns)."""
    m = _JACC.match(metric)
    if m:
        what = {"jaccard": "Jaccard", "voxel_precision": "voxel precision",
                "voxel_recall": "voxel recall"}[m.group(1)]  # fmt: skip
        return MetricAxis(f"{what}, {m.group(2)}, {m.group(3)} 40³ grid", "unitless",
                          1.0, 0.0, 1.0, True)  # fmt: skip
    m = _TAU.match(metric)
    if m:
        what = {"fscore": "F-score", "precision": "precision", "recall": "recall",
                "conf_auc": "precision-vs-confidence area",
                "conf_precision_all": "precision, all points"}[m.group(1)]  # fmt: skip
        return MetricAxis(f"{what} at τ = {_tau_text(m.group(2))}", "unitless",
                          1.0, 0.0, 1.0, True)  # fmt: skip
    if metric == "chamfer_l1":
        return MetricAxis("chamfer L1 (CD-L1)", "mm", 1000.0, 0.0, None, False)
    if metric == "chamfer_l2":
        return MetricAxis("chamfer L2 (CD-L2)", "mm²", 1e6, 0.0, None, False)
    if metric in ("d1_mean", "d2_mean"):
        side = "prediction → ground truth" if metric == "d1_mean" else "ground truth → prediction"
        return MetricAxis(f"mean squared distance, {side}", "mm²", 1e6, 0.0, None, False)
    if metric in ("d1_l1_mean", "d2_l1_mean"):
        side = (
            "prediction → ground truth" if metric == "d1_l1_mean" else "ground truth → prediction"
        )
        return MetricAxis(f"mean distance, {side}", "mm", 1000.0, 0.0, None, False)
    if metric.startswith("hausdorff"):
        what = "Hausdorff distance" + (" (95th percentile)" if metric.endswith("p95") else "")
        return MetricAxis(what, "mm", 1000.0, 0.0, None, False)
    if metric.startswith("ece_"):
        return MetricAxis(f"expected calibration error, {metric[4:]} grid", "unitless",
                          1.0, 0.0, 1.0, False)  # fmt: skip
    return MetricAxis(metric, "as stored", 1.0, None, None, True)


def short_metric(metric: str) -> str:
    """A panel-title abbreviation: ``J``, ``CD-L1``, ``F@1cm`` ..."""
    if metric.startswith("jaccard_"):
        return "J"
    if metric == "chamfer_l1":
        return "CD-L1"
    m = _TAU.match(metric)
    if m and m.group(1) == "fscore":
        return f"F@{_tau_text(m.group(2)).replace(' ', '')}"
    return metric


def format_value(metric: str, value: float) -> str:
    """``value`` (stored units) as shown, with the unit: ``0.312``, ``12.1 mm``."""
    ax = metric_axis(metric)
    v = value * ax.scale
    if ax.unit == "unitless":
        return f"{v:.3f}"
    return f"{v:.1f} {ax.unit}"


def ordered(models: Sequence[str], present: Mapping[str, object] | Sequence[str]) -> list[str]:
    """The models of ``models`` (the report's order) that are in ``present``."""
    return [m for m in models if m in present]

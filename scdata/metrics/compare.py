"""Paired comparison of two score runs (``scdata compare A B``) on their common samples.

Samples pair on ``(split, sample_id)``. For each metric and split,
:func:`scdata.metrics.stats.paired_compare` gives the mean / median difference ``A - B``, its
bootstrap CI and the two-sided Wilcoxon signed-rank p-value; pairs where either side is NaN
(missing, invalid or failed samples; empty unions) are dropped and counted, and samples scored
by one run only are counted (``n_only_a`` / ``n_only_b``), never compared.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from scdata.metrics.scoring import (
    _jsonable,
    atomic_write_text,
    metric_columns,
    read_rows_csv,
)
from scdata.metrics.stats import PairedComparison, paired_compare

#: Metrics compared when none are named (those present in both runs).
DEFAULT_COMPARE_PREFIXES = ("jaccard_surface_", "jaccard_filled_", "chamfer_l1", "fscore@0.01")
ALL_SPLITS = "all"


def load_results(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Rows of a score folder (its ``scores.csv``) or of a scores CSV file."""
    p = Path(path)
    csv = p / "scores.csv" if p.is_dir() else p
    if not csv.is_file():
        raise ValueError(f"{p}: no scores.csv (run `scdata score ... --out {p}` first)")
    return read_rows_csv(csv)


def _label(path: str | os.PathLike[str], rows: Sequence[Mapping[str, Any]]) -> str:
    p = Path(path)
    summ = (p if p.is_dir() else p.parent) / "summary.json"
    if summ.is_file():
        try:
            lab = json.loads(summ.read_text()).get("run", {}).get("label")
            if lab:
                return str(lab)
        except (OSError, ValueError):
            pass
    return p.name if p.is_dir() else p.stem


@dataclass
class CompareResult:
    """``comparisons[metric][split]`` (``split`` may be :data:`ALL_SPLITS`)."""

    label_a: str
    label_b: str
    metrics: list[str]
    comparisons: dict[str, dict[str, PairedComparison]]
    pairs: dict[str, dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]]
    files: dict[str, Path] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "label_a": self.label_a,
            "label_b": self.label_b,
            "difference": "A - B",
            "metrics": self.metrics,
            "comparisons": {
                m: {s: c.as_dict() for s, c in d.items()} for m, d in self.comparisons.items()
            },
        }


def _scores(rows: Sequence[Mapping[str, Any]], metric: str) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for r in rows:
        v = r.get(metric)
        try:
            f = float(v) if v is not None and v != "" else float("nan")
        except (TypeError, ValueError):
            f = float("nan")
        out.setdefault(str(r.get("split", "")), {})[str(r["sample_id"])] = f
    return out


def compare_rows(
    rows_a: Sequence[Mapping[str, Any]],
    rows_b: Sequence[Mapping[str, Any]],
    metrics: Sequence[str] | None = None,
    n_boot: int = 1000,
    seed: int = 0,
    label_a: str = "A",
    label_b: str = "B",
) -> CompareResult:
    """Paired comparisons per metric and split (plus ``all`` when there are several splits)."""
    ca, cb = metric_columns(rows_a), metric_columns(rows_b)
    if metrics is None:
        ms = [m for m in ca if m in cb and m.startswith(DEFAULT_COMPARE_PREFIXES)]
    else:
        ms = list(metrics)
        for m in ms:
            for lab, cols in ((label_a, ca), (label_b, cb)):
                if m not in cols:
                    raise ValueError(
                        f"metric {m!r} is not in {lab}'s scores (has: {', '.join(cols)})"
                    )
    if not ms:
        raise ValueError("no metric is present in both runs")
    comps: dict[str, dict[str, PairedComparison]] = {}
    pairs: dict[str, dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]] = {}
    for m in ms:
        sa, sb = _scores(rows_a, m), _scores(rows_b, m)
        splits = sorted(set(sa) | set(sb))
        comps[m], pairs[m] = {}, {}
        for s in splits:
            a, b = sa.get(s, {}), sb.get(s, {})
            comps[m][s] = paired_compare(a, b, n_boot=n_boot, seed=seed)
            common = sorted(set(a) & set(b))
            pairs[m][s] = (
                np.array([a[k] for k in common], dtype=np.float64),
                np.array([b[k] for k in common], dtype=np.float64),
            )
        if len(splits) > 1:
            a_all = {f"{s}|{k}": v for s, d in sa.items() for k, v in d.items()}
            b_all = {f"{s}|{k}": v for s, d in sb.items() for k, v in d.items()}
            comps[m][ALL_SPLITS] = paired_compare(a_all, b_all, n_boot=n_boot, seed=seed)
    return CompareResult(label_a, label_b, ms, comps, pairs)


def compare_markdown(res: CompareResult) -> str:
    def g(v: Any) -> str:
        return "n/a" if v is None or not np.isfinite(v) else f"{float(v):.5g}"

    lines = [
        f"# {res.label_a} (A) vs {res.label_b} (B): paired differences A - B",
        "",
        "Paired on (split, sample id); pairs with a NaN on either side are dropped and counted. "
        "CI: percentile bootstrap of the mean difference; p: two-sided Wilcoxon signed-rank.",
        "",
    ]
    for m, d in res.comparisons.items():
        conf = round(100 * next(iter(d.values())).confidence) if d else 95
        lines += [
            f"## {m}",
            "",
            f"| split | n | mean A | mean B | mean A-B | median A-B | {conf}% CI | Wilcoxon p "
            "| NaN pairs | only A | only B |",
            "| --- | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: |",
        ]
        for s, c in d.items():
            lines.append(
                f"| {s} | {c.n} | {g(c.mean_a)} | {g(c.mean_b)} | {g(c.mean_diff)} "
                f"| {g(c.median_diff)} | [{g(c.ci_low)}, {g(c.ci_high)}] | {g(c.wilcoxon_p)} "
                f"| {c.n_nan_pairs} | {c.n_only_a} | {c.n_only_b} |"
            )
        lines.append("")
    return "\n".join(lines)


def write_compare(
    res: CompareResult, out_dir: str | os.PathLike[str], plots: bool = True
) -> dict[str, Path]:
    """``compare.json``, ``compare.md`` and (``plots``) ``compare_differences.png`` plus one
    scatter per metric (``scatter_<metric>.png``) into ``out_dir``."""
    out = Path(out_dir)
    files = {
        "json": atomic_write_text(
            out / "compare.json", json.dumps(_jsonable(res.to_dict()), indent=2) + "\n"
        ),
        "md": atomic_write_text(out / "compare.md", compare_markdown(res)),
    }
    if plots:
        from scdata.report.plots import plot_paired_differences, plot_paired_scatter, safe_name

        files["differences"] = plot_paired_differences(
            res.comparisons, out / "compare_differences.png", res.label_a, res.label_b
        )
        for m, pr in res.pairs.items():
            files[f"scatter_{m}"] = plot_paired_scatter(
                pr, out / f"scatter_{safe_name(m)}.png", m, res.label_a, res.label_b
            )
    res.files.update(files)
    return files


def compare_results(
    a: str | os.PathLike[str],
    b: str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    metrics: Sequence[str] | None = None,
    n_boot: int = 1000,
    seed: int = 0,
    plots: bool = True,
) -> CompareResult:
    """Compare two score folders (or scores CSVs); write the outputs when ``out_dir`` is given."""
    ra, rb = load_results(a), load_results(b)
    res = compare_rows(ra, rb, metrics, n_boot, seed, _label(a, ra), _label(b, rb))
    if res.label_a == res.label_b:
        res.label_a, res.label_b = f"A:{res.label_a}", f"B:{res.label_b}"
    if out_dir is not None:
        write_compare(res, out_dir, plots)
    return res

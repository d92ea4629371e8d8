"""The bench's tables: the paper-style table (rows: models, columns: splits) and its companions.

Input: the bench rows (scoring rows plus an ``adapter`` column). Statistics come from
:func:`scdata.metrics.summary.summarize_rows` per adapter (mean, 95% percentile-bootstrap CI of
the mean; samples that are not ``ok`` have NaN metrics, are left out and counted). Tables are
returned as a small :class:`Table` (header + rows of strings) so that the Markdown and the HTML
report show exactly the same cells.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from scdata.metrics.summary import summarize_rows

#: Chamfer distances are shown in millimetres (the rows are in metres).
CHAMFER_SCALE = 1000.0


@dataclass(frozen=True)
class Table:
    title: str
    header: list[str]
    rows: list[list[str]]
    note: str = ""

    def markdown(self) -> str:
        lines = [f"**{self.title}**", "", "| " + " | ".join(self.header) + " |"]
        lines.append("| --- |" + " ---: |" * (len(self.header) - 1))
        lines += ["| " + " | ".join(r) + " |" for r in self.rows]
        if self.note:
            lines += ["", self.note]
        return "\n".join(lines)


BenchSummary = dict[str, dict[str, Any]]  # adapter -> summarize_rows(...) of its rows


def bench_summaries(
    rows: Sequence[Mapping[str, Any]], n_boot: int = 1000, seed: int = 0
) -> BenchSummary:
    """:func:`summarize_rows` of each adapter's rows, adapters in first-seen order."""
    by: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        by.setdefault(str(r.get("adapter", "")), []).append(r)
    return {a: summarize_rows(rs, n_boot=n_boot, seed=seed) for a, rs in by.items()}


def _num(v: Any, digits: int = 3, scale: float = 1.0) -> str:
    if v is None or not isinstance(v, int | float) or not math.isfinite(float(v)):
        return "n/a"
    return f"{float(v) * scale:.{digits}f}"


def _metric(summary: Mapping[str, Any], split: str, metric: str) -> Mapping[str, Any] | None:
    e = summary.get("splits", {}).get(split)
    if not e:
        return None
    d = e.get("metrics", {}).get(metric)
    return d if d else None


def cell(d: Mapping[str, Any] | None, digits: int = 3, scale: float = 1.0, ci: bool = True) -> str:
    """``mean [ci_low, ci_high]`` of a summary entry (``n/a`` without finite scores)."""
    if d is None or d.get("n", 0) == 0:
        return "n/a"
    s = _num(d["mean"], digits, scale)
    if ci:
        s += f" [{_num(d['ci_low'], digits, scale)}, {_num(d['ci_high'], digits, scale)}]"
    return s


def n_ok_cell(summary: Mapping[str, Any], split: str) -> str:
    """``n_ok / n_samples`` of one split of a summary (``n/a`` when the split was not run)."""
    e = summary.get("splits", {}).get(split)
    return f"{e['n_ok']} / {e['n_samples']}" if e else "n/a"


def primary_jaccard(summaries: BenchSummary) -> str:
    """The headline Jaccard: surface occupancy on the hyperpcr grid (the seed's table) when
    scored, else the first Jaccard column found."""
    metrics: list[str] = []
    for s in summaries.values():
        metrics += [m for m in s.get("metrics", []) if m not in metrics]
    for m in ("jaccard_surface_hyperpcr", "jaccard_surface_varley"):
        if m in metrics:
            return m
    js = [m for m in metrics if m.startswith("jaccard_")]
    return js[0] if js else "jaccard_surface_hyperpcr"


def paper_table(
    summaries: BenchSummary,
    splits: Sequence[str],
    jaccard: str | None = None,
    chamfer: str = "chamfer_l1",
    fscore: str = "fscore@0.01",
) -> Table:
    """Rows: models; per split: Jaccard mean [95% CI], CD-L1 (mm), F-score."""
    j = jaccard or primary_jaccard(summaries)
    header = ["model"]
    for s in splits:
        header += [f"{s}: {j} [95% CI]", f"{s}: CD-L1 mm", f"{s}: {fscore}", f"{s}: n ok / n"]
    rows = []
    for a, summ in summaries.items():
        r = [a]
        for s in splits:
            r.append(cell(_metric(summ, s, j)))
            r.append(cell(_metric(summ, s, chamfer), 2, CHAMFER_SCALE, ci=False))
            r.append(cell(_metric(summ, s, fscore), ci=False))
            r.append(n_ok_cell(summ, s))
        rows.append(r)
    note = (
        f"{j}: mean over samples with the percentile-bootstrap 95% CI of the mean. CD-L1 = "
        "0.5 (mean |p - g| + mean |g - p|) in millimetres (camera frame). "
        f"{fscore}: F-score at that distance in metres. Samples that failed are excluded from "
        "the means and counted in the failures table; n ok / n: samples scored ok of those run."
    )
    return Table(f"Completion quality by split ({j})", header, rows, note)


def metric_table(
    summaries: BenchSummary, splits: Sequence[str], metric: str, scale: float = 1.0
) -> Table:
    """Rows: models; columns: splits; cells ``mean [95% CI] (n)``."""
    digits = 2 if scale != 1.0 else 4
    rows = []
    for a, summ in summaries.items():
        r = [a]
        for s in splits:
            d = _metric(summ, s, metric)
            total = summ.get("splits", {}).get(s, {}).get("n_samples", 0)
            r.append(cell(d, digits, scale) + (f" (n={d['n']}/{total})" if d else ""))
        rows.append(r)
    unit = " (x1000)" if scale == 1000.0 else ""
    return Table(f"{metric}{unit}", ["model", *splits], rows)


def failures_table(summaries: BenchSummary, splits: Sequence[str]) -> Table:
    """Rows: models; per split ``ok / samples`` and the not-ok counts."""
    rows = []
    for a, summ in summaries.items():
        r = [a]
        for s in splits:
            e = summ.get("splits", {}).get(s)
            if not e:
                r.append("n/a")
                continue
            bad = e["n_samples"] - e["n_ok"]
            r.append(
                f"{e['n_ok']}/{e['n_samples']} ok"
                + (
                    f" ({e['n_failed']} failed, {e['n_invalid']} invalid, {e['n_missing']} missing)"
                    if bad
                    else ""
                )
            )
        rows.append(r)
    return Table("Samples scored", ["model", *splits], rows)


def timings_table(timings: Mapping[str, Mapping[str, Any]]) -> Table:
    """``timings[adapter]`` = summed :class:`scdata.runs.bench.Timings` fields over the splits."""
    header = [
        "model",
        "samples",
        "model samples/s",
        "convert samples/s",
        "scoring samples/s",
        "wall s",
        "scdata share of wall",
    ]
    rows = []
    for a, t in timings.items():
        n = int(t.get("n", 0))

        def rate(k: str, t: Mapping[str, Any] = t, n: int = n) -> str:
            v = float(t.get(k, 0.0))
            return f"{n / v:.1f}" if v > 0 else "n/a"

        wall = float(t.get("wall_s", 0.0))
        share = (wall - float(t.get("model_s", 0.0))) / wall if wall > 0 else float("nan")
        rows.append(
            [
                a,
                str(n),
                rate("model_s"),
                rate("convert_s"),
                rate("score_s"),
                f"{wall:.1f}",
                _num(share, 2),
            ]
        )
    note = (
        "model: time inside the adapter's complete(); convert: checking outputs and sampling "
        "implicit functions (the seed's sampler calls the model's function); scoring runs on "
        "threads while the model works, so its rate is per thread; scdata share = 1 - model "
        "time / wall time."
    )
    return Table("Timings", header, rows, note)

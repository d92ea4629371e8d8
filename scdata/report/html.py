"""The bench report folder: ``report.md``, a static ``report.html`` and their files.

:func:`write_report` writes, under the bench's output folder:

``scores.csv``          every row (one per adapter x sample; ``adapter`` column first)
``summary.json``        per adapter: :func:`scdata.metrics.scoring.summarize_rows` of its rows
``timings.json``        per adapter and split: model / convert / prepare / scoring / wall seconds
``failures.csv``        adapter, split, sample, status, reason of every sample not scored ``ok``
``figures/``            gallery.png, per-object bars and distributions (PNG)
``report.md``           the tables and links to the figures (relative paths)
``report.html``         the same, one self-contained file (figures embedded as base64 PNG),
                        no scripts, no network: opens offline
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from scdata.metrics.scoring import atomic_write_text, write_rows_csv
from scdata.report.tables import (
    CHAMFER_SCALE,
    Table,
    bench_summaries,
    failures_table,
    metric_table,
    paper_table,
    primary_jaccard,
    timings_table,
)


def _jsonable(x: Any) -> Any:
    from scdata.metrics.scoring import _jsonable as j

    return j(x)


def _timings(result: Any) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Any]]]:
    from scdata.bench import Timings

    per: dict[str, dict[str, Any]] = {}
    tot: dict[str, Timings] = {}
    for run in result.runs:
        per.setdefault(run.adapter, {})[run.split] = asdict(run.timings)
        tot.setdefault(run.adapter, Timings()).add(run.timings)
    return per, {a: asdict(t) for a, t in tot.items()}


def _figures(
    result: Any, summaries: dict[str, Any], fig_dir: Path, log: Any
) -> list[tuple[str, Path]]:
    import numpy as np

    from scdata.report.gallery import plot_gallery, plot_models_per_object
    from scdata.report.plots import plot_distributions, safe_name
    from scdata.splits.reader import open_split

    figs: list[tuple[str, Path]] = []
    rows = result.rows
    # gallery
    for split, idx in result.gallery.items():
        if not idx:
            continue
        with open_split(result.split_paths[split], grids=None) as sp:
            samples = [sp[i] for i in idx]
        comps: dict[str, dict[int, Any]] = {}
        for a in result.adapters:
            comps[a] = {}
            gdir = result.out_dir / "runs" / a / split / "gallery"
            for i in idx:
                f = gdir / f"{i}.npz"
                if f.is_file():
                    with np.load(f, allow_pickle=False) as z:
                        conf = z["confidence"] if bool(z["has_confidence"]) else None
                        comps[a][i] = (z["points"], conf)
        p = plot_gallery(samples, comps, fig_dir / "gallery.png")
        figs.append(
            (f"Gallery ({split}): partial, completions coloured by confidence, ground truth", p)
        )
    j = primary_jaccard(summaries)
    headline = [m for m in (j, "chamfer_l1", "fscore@0.01") if any(m in r for r in rows[:1])]
    for split in result.splits:
        for m in (j, "fscore@0.01"):
            try:
                p = plot_models_per_object(
                    summaries, split, m, fig_dir / f"per_object_{split}_{safe_name(m)}.png"
                )
                figs.append((f"{split}: {m} per object, by model", p))
            except Exception as e:  # a figure must never sink the report
                log(f"figure per_object {split} {m}: {type(e).__name__}: {e}")
        srows = [r for r in rows if r.get("split") == split]
        if srows and headline:
            try:
                p = plot_distributions(
                    srows, headline, fig_dir / f"distributions_{split}.png", group="adapter"
                )
                figs.append((f"{split}: distributions by model", p))
            except Exception as e:
                log(f"figure distributions {split}: {type(e).__name__}: {e}")
    return figs


def write_report(result: Any, log: Any = None, figures: bool = True) -> dict[str, Path]:
    """Write the report of a :class:`scdata.bench.BenchResult` into ``result.out_dir``."""
    from scdata.bench import bench_columns

    say = log or (lambda m: None)
    out = Path(result.out_dir)
    rows = result.rows
    cfg = result.config
    summaries = bench_summaries(rows, seed=cfg.seed)
    per, tot = _timings(result)
    files: dict[str, Path] = {}
    files["scores"] = write_rows_csv(rows, out / "scores.csv", bench_columns(cfg.score))
    fails = [
        {k: r.get(k) for k in ("adapter", "split", "sample_id", "status", "reason")}
        for r in rows
        if r.get("status") != "ok"
    ]
    files["failures"] = write_rows_csv(
        fails, out / "failures.csv", ["adapter", "split", "sample_id", "status", "reason"]
    )
    files["summary"] = atomic_write_text(
        out / "summary.json", json.dumps(_jsonable(summaries), indent=2) + "\n"
    )
    files["timings"] = atomic_write_text(
        out / "timings.json", json.dumps(_jsonable({"per_split": per, "total": tot}), indent=2)
    )
    splits = list(result.splits)
    j = primary_jaccard(summaries)
    metrics_seen = [m for m in (rows[0] if rows else {}) if m.startswith("jaccard_")]
    tables: list[Table] = [paper_table(summaries, splits, j)]
    for m in metrics_seen:
        if m != j and any(
            (e := s.get("splits", {}).get(sp, {}).get("metrics", {}).get(m)) and e.get("n")
            for s in summaries.values()
            for sp in splits
        ):
            tables.append(metric_table(summaries, splits, m))
    tables.append(metric_table(summaries, splits, "chamfer_l1", CHAMFER_SCALE))
    for t in cfg.score.taus:
        tables.append(metric_table(summaries, splits, f"fscore@{t:g}"))
    tables.append(failures_table(summaries, splits))
    tables.append(timings_table(tot))
    figs: list[tuple[str, Path]] = []
    if figures:
        figs = _figures(result, summaries, out / "figures", say)
    n_fail = len(fails)
    intro = _intro(result, n_fail)
    files["report_md"] = atomic_write_text(out / "report.md", _markdown(intro, tables, figs, out))
    files["report_html"] = atomic_write_text(out / "report.html", _html(intro, tables, figs))
    for _, p in figs:
        files[p.stem] = p
    return files


def _intro(result: Any, n_fail: int) -> list[str]:
    cfg = result.config
    n = {run.split: len(run.rows) for run in result.runs}
    lim = f"a seeded random subset of at most {cfg.limit} samples per split (seed {cfg.seed})"
    return [
        f"Models: {', '.join(result.adapters)}. Splits: "
        + ", ".join(f"{s} ({n.get(s, 0)} samples)" for s in result.splits)
        + ("; " + lim if cfg.limit else "; whole splits")
        + ".",
        f"Scoring: grid conventions {', '.join(cfg.score.conventions)}; surface Jaccard on points "
        f"farthest-point sampled to {cfg.score.fps_points}; F-score thresholds "
        f"{', '.join(f'{t:g}' for t in cfg.score.taus)} m; all distances in the camera frame.",
        f"Samples not scored ok: {n_fail} (listed in failures.csv with the reason).",
    ]


def _markdown(
    intro: Sequence[str], tables: Sequence[Table], figs: Sequence[tuple[str, Path]], out: Path
) -> str:
    lines = ["# scdata bench report", ""]
    lines += [*intro, ""]
    for t in tables:
        lines += [t.markdown(), ""]
    if figs:
        lines += ["## Figures", ""]
        for cap, p in figs:
            rel = p.relative_to(out).as_posix()
            lines += [f"### {cap}", "", f"![{cap}]({rel})", ""]
    lines += ["Files: scores.csv (every sample), summary.json, timings.json, failures.csv.", ""]
    return "\n".join(lines)


_CSS = """body{font-family:sans-serif;max-width:1400px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em;font-size:0.85em}
th,td{border:1px solid #bbb;padding:3px 7px;text-align:right}th{background:#eee}
td:first-child,th:first-child{text-align:left}img{max-width:100%;border:1px solid #ddd}
p.note{font-size:0.85em;color:#555;max-width:1000px}"""


def _table_html(t: Table) -> str:
    e = html.escape
    head = "".join(f"<th>{e(h)}</th>" for h in t.header)
    body = "".join("<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in t.rows)
    note = f'<p class="note">{e(t.note)}</p>' if t.note else ""
    return f"<h3>{e(t.title)}</h3><table><tr>{head}</tr>{body}</table>{note}"


def _html(intro: Sequence[str], tables: Sequence[Table], figs: Sequence[tuple[str, Path]]) -> str:
    e = html.escape
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>scdata bench report</title>",
        f"<style>{_CSS}</style></head><body><h1>scdata bench report</h1>",
    ]
    parts += [f"<p>{e(s)}</p>" for s in intro]
    parts += [_table_html(t) for t in tables]
    if figs:
        parts.append("<h2>Figures</h2>")
        for cap, p in figs:
            data = base64.b64encode(p.read_bytes()).decode("ascii")
            parts.append(
                f"<h3>{e(cap)}</h3><img alt='{e(cap)}' src='data:image/png;base64,{data}'>"
            )
    parts.append("</body></html>\n")
    return "\n".join(parts)

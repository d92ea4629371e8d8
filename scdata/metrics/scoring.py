"""Scoring completions against a split: one flat row per sample, summaries, resumable runs.

Row schema (:func:`score_columns`; every metric in metres / metres^2, nothing x1000):

``split, sample_id, object, view, source, status, reason, kind, frame, normalization,
n_pred, n_gt, bounds_warning``, then per grid convention ``C``:
``jaccard_surface_C`` (the predicted points, FPS'd to ``fps_points``, voxelized into the sample's
grid ``C`` vs the stored ``gt_surface`` grid), ``voxel_precision_surface_C``,
``voxel_recall_surface_C``, ``empty_union_surface_C``; ``jaccard_filled_C`` (+ precision, recall,
empty_union: grid and mesh completions only, vs ``gt_filled``; NaN otherwise, with a note in
``reason``); ``ece_C`` (probability grids in convention ``C`` only); then ``chamfer_l1``,
``chamfer_l2``, ``d1_mean``, ``d2_mean`` (squared, pred->gt and gt->pred), ``d1_l1_mean``,
``d2_l1_mean`` (Euclidean), ``fscore@t``, ``precision@t``, ``recall@t`` per tau, ``hausdorff``,
``hausdorff_p95``, and for completions with per-point confidence ``conf_auc@t`` /
``conf_precision_all@t`` (precision-vs-confidence curve at ``confidence_tau``).

``status``: ``ok``; ``missing`` (no completion: every metric NaN, never 0); ``invalid`` (the
completion is malformed: NaN / inf points, empty, bad grid, unreadable file: NaN metrics and the
reason); ``failed`` (an unexpected exception while scoring: NaN metrics, the exception in
``reason``). A bad sample never stops a run.

Point metrics are computed on all predicted points (meshes: ``mesh_points`` sampled points;
grids: boundary-voxel centres), against the split's ground-truth surface points in the camera
frame. Surface Jaccard follows the hyperpcr protocol: predicted points are farthest-point sampled
to ``fps_points`` first.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import os
import shutil
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from scdata.completion import Completion, CompletionError
from scdata.grids import (
    DEFAULT_CONVENTIONS,
    GRID_CONVENTIONS,
    Occupancy,
    check_conventions,
    resample_occupancy,
)
from scdata.metrics.completions import (
    CompletionSource,
    _to_camera,
    check_bounds,
    completion_occupancy,
    grid_spec_of,
    to_camera_points,
)
from scdata.metrics.confidence import (
    Calibration,
    PrecisionCurve,
    _curve_area,
    calibration,
    precision_confidence_curve,
)
from scdata.metrics.points import point_metrics
from scdata.metrics.stats import summarize
from scdata.metrics.voxels import jaccard, voxelize_points
from scdata.parallel import ExecutorSpec, parallel_map
from scdata.splits.reader import Sample, Split, open_split

#: Samples per parallel task: each task opens the split itself and reads its chunk in one go.
DEFAULT_CHUNK_SIZE = 256
#: Fixed thresholds at which per-sample precision-vs-confidence counts are pooled per split.
POOLED_CONFIDENCE_THRESHOLDS = np.round(np.linspace(0.0, 1.0, 41), 10)
STATUSES = ("ok", "missing", "invalid", "failed")
_STR_COLS = (
    "split",
    "sample_id",
    "object",
    "view",
    "source",
    "status",
    "reason",
    "kind",
    "frame",
    "normalization",
    "bounds_warning",
)
_INT_COLS = ("n_pred", "n_gt")
METRIC_PREFIXES = (
    "jaccard_",
    "voxel_precision_",
    "voxel_recall_",
    "ece_",
    "chamfer_",
    "d1_",
    "d2_",
    "fscore@",
    "precision@",
    "recall@",
    "hausdorff",
    "conf_",
)
#: Metrics given per-object bars (with CI) in summaries and plots, when present.
HEADLINE_PREFIXES = ("jaccard_surface_", "chamfer_l1", "fscore@0.01")


@dataclass(frozen=True)
class ScoreConfig:
    """What a score means: grid conventions, F-score thresholds (metres, camera frame), FPS size
    for surface Jaccard (``None``: all points), points sampled on mesh completions, the robust
    Hausdorff percentile and the seed (mesh sampling). ``confidence_tau``: the distance (metres)
    under which a point counts as precise in the confidence curve; ``calibration_bins``: bins of
    the reliability diagram."""

    conventions: tuple[str, ...] = DEFAULT_CONVENTIONS
    taus: tuple[float, ...] = (0.005, 0.01, 0.02)
    fps_points: int | None = 16384
    mesh_points: int = 16384
    hausdorff_percentile: float = 95.0
    seed: int = 0
    confidence_tau: float = 0.01
    calibration_bins: int = 10
    fps_method: str = "bucket"

    def __post_init__(self) -> None:
        if not self.conventions:
            raise ValueError("ScoreConfig: give at least one grid convention")
        check_conventions(self.conventions, "ScoreConfig.conventions")
        if not self.taus or any(not (t > 0 and math.isfinite(t)) for t in self.taus):
            raise ValueError(f"ScoreConfig: taus must be positive distances, got {self.taus}")
        if self.fps_points is not None and self.fps_points < 1:
            raise ValueError(f"ScoreConfig: fps_points must be >= 1 or None, got {self.fps_points}")
        if self.mesh_points < 1:
            raise ValueError(f"ScoreConfig: mesh_points must be >= 1, got {self.mesh_points}")
        if not 0 <= self.hausdorff_percentile <= 100:
            raise ValueError("ScoreConfig: hausdorff_percentile must be in [0, 100]")
        if not (self.confidence_tau > 0 and math.isfinite(self.confidence_tau)):
            raise ValueError(
                f"ScoreConfig: confidence_tau must be a positive distance in metres, got "
                f"{self.confidence_tau!r}"
            )
        if self.calibration_bins < 1:
            raise ValueError(
                f"ScoreConfig: calibration_bins must be >= 1, got {self.calibration_bins}"
            )
        from scdata.grids import CONVENTIONS

        bad = [c for c in self.conventions if c not in CONVENTIONS]
        if bad:
            raise ValueError(
                f"ScoreConfig: unknown grid conventions {bad}; known: {', '.join(CONVENTIONS)}"
            )

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["conventions"] = list(self.conventions)
        d["taus"] = list(self.taus)
        d["units"] = "metres (camera frame); chamfer_l2, d1_mean, d2_mean in metres^2; no x1000"
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ScoreConfig:
        names = set(cls.__dataclass_fields__)
        kw = {k: v for k, v in d.items() if k in names}
        for k in ("conventions", "taus"):
            if k in kw:
                kw[k] = tuple(kw[k])
        return cls(**kw)


def _tau_s(t: float) -> str:
    return f"{t:g}"


def score_columns(config: ScoreConfig) -> list[str]:
    """The CSV columns of a row under ``config``, in order."""
    cols = [
        "split",
        "sample_id",
        "object",
        "view",
        "source",
        "status",
        "reason",
        "kind",
        "frame",
        "normalization",
        "n_pred",
        "n_gt",
        "bounds_warning",
    ]
    for c in config.conventions:
        for occ in ("surface", "filled"):
            cols += [
                f"jaccard_{occ}_{c}",
                f"voxel_precision_{occ}_{c}",
                f"voxel_recall_{occ}_{c}",
                f"empty_union_{occ}_{c}",
            ]
        cols.append(f"ece_{c}")
    cols += ["chamfer_l1", "chamfer_l2", "d1_mean", "d2_mean", "d1_l1_mean", "d2_l1_mean"]
    for t in config.taus:
        cols += [f"fscore@{_tau_s(t)}", f"precision@{_tau_s(t)}", f"recall@{_tau_s(t)}"]
    cols += ["hausdorff", f"hausdorff_p{config.hausdorff_percentile:g}"]
    ct = _tau_s(config.confidence_tau)
    cols += [f"conf_auc@{ct}", f"conf_precision_all@{ct}"]
    return cols


def _empty_row(sample: Sample, config: ScoreConfig) -> dict[str, Any]:
    row: dict[str, Any] = {}
    for c in score_columns(config):
        if c in _STR_COLS:
            row[c] = ""
        elif c.startswith("empty_union_"):
            row[c] = None
        elif c in _INT_COLS:
            row[c] = 0
        else:
            row[c] = float("nan")
    row.update(
        sample_id=sample.sample_id,
        object=sample.object_name,
        view=sample.view_id,
        source=sample.object_source,
        n_gt=len(sample.gt_points_object),
    )
    return row


@dataclass
class _Extras:
    """Per-sample data pooled per split: confidence counts and calibration bins."""

    conf_kept: NDArray[np.int64] | None = None
    conf_hits: NDArray[np.int64] | None = None
    conf_total: int = 0
    conf_hits_all: int = 0
    calibrations: dict[str, Calibration] = field(default_factory=dict)


def score_sample(
    sample: Sample, completion: Completion | None, config: ScoreConfig
) -> dict[str, Any]:
    """One flat row of scores for ``sample`` (see the module docstring for the columns)."""
    return _score(sample, completion, config)[0]


def _score(
    sample: Sample, completion: Completion | None, config: ScoreConfig
) -> tuple[dict[str, Any], _Extras]:
    row = _empty_row(sample, config)
    ex = _Extras()
    if completion is None:
        row.update(status="missing", reason="no completion for this sample")
        return row, ex
    row.update(
        kind=completion.kind,
        frame=completion.frame
        if completion.kind != "grid"
        else f"grid:{completion.grid_convention}",
        normalization=completion.normalization or "",
    )
    try:
        pts, conf = to_camera_points(completion, sample, config.mesh_points, config.seed)
        _validate(pts, conf, sample.sample_id)
    except CompletionError as e:
        row.update(status="invalid", reason=str(e))
        return row, ex
    try:
        notes = _fill_metrics(row, ex, sample, completion, pts, conf, config)
    except Exception as e:  # any failure: NaN row with the reason; the run goes on
        clean = _empty_row(sample, config)
        clean.update({k: row[k] for k in ("kind", "frame", "normalization")})
        clean.update(status="failed", reason=f"{type(e).__name__}: {e}")
        return clean, _Extras()
    row.update(status="ok", reason="; ".join(notes))
    return row, ex


def _validate(pts: NDArray[np.float64], conf: NDArray[np.float64] | None, sid: str) -> None:
    if len(pts) == 0:
        raise CompletionError(f"{sid}: the completion has no points")
    if not np.isfinite(pts).all():
        bad = int((~np.isfinite(pts).all(axis=1)).sum())
        raise CompletionError(f"{sid}: {bad} of {len(pts)} points have NaN or inf coordinates")
    if conf is not None:
        if not np.isfinite(conf).all():
            raise CompletionError(f"{sid}: confidence has NaN or inf values")
        if conf.min() < 0 or conf.max() > 1:
            raise CompletionError(
                f"{sid}: confidence must lie in [0, 1], got [{conf.min():g}, {conf.max():g}]"
            )


def _fill_metrics(
    row: dict[str, Any],
    ex: _Extras,
    sample: Sample,
    completion: Completion,
    pts: NDArray[np.float64],
    conf: NDArray[np.float64] | None,
    config: ScoreConfig,
) -> list[str]:
    notes: list[str] = []
    gt = np.asarray(sample.gt_points_camera, dtype=np.float64)
    row["n_pred"], row["n_gt"] = len(pts), len(gt)
    row["bounds_warning"] = check_bounds(pts, gt)

    pm = point_metrics(pts, gt, config.taus, percentile=config.hausdorff_percentile)
    for k, v in pm.as_dict().items():
        if k in row and k not in ("n_pred", "n_gt"):
            row[k] = v

    # surface Jaccard: FPS'd points (hyperpcr protocol) vs the stored gt_surface grid
    pj = pts
    if config.fps_points is not None and len(pts) > config.fps_points:
        from scdata.adapters.fps import farthest_point_sample

        pj = pts[farthest_point_sample(pts, config.fps_points, method=config.fps_method)]  # type: ignore[arg-type]
    filled = _filled_predictions(sample, completion, pts, config)
    for c in config.conventions:
        spec = sample.grid_specs.get(c)
        if spec is None:
            notes.append(f"no {c} grid for this sample")
            continue
        vs = jaccard(voxelize_points(pj, spec, "pred"), sample.grid(c, "gt_surface"))
        _put_voxels(row, "surface", c, vs)
        if filled is None:
            continue
        vf = jaccard(filled[c], sample.grid(c, "gt_filled"))
        _put_voxels(row, "filled", c, vf)
    if filled is None:
        notes.append("jaccard_filled needs a grid or mesh completion")

    if completion.kind == "grid" and completion.grid is not None and completion.grid.dtype != bool:
        gc = str(completion.grid_convention)
        cal = calibration(completion.grid, sample.grid(gc, "gt_filled"), config.calibration_bins)
        ex.calibrations[gc] = cal
        if f"ece_{gc}" in row:
            row[f"ece_{gc}"] = cal.ece

    if conf is not None:
        ct = _tau_s(config.confidence_tau)
        curve = precision_confidence_curve(pts, conf, gt, config.confidence_tau)
        row[f"conf_auc@{ct}"] = curve.area
        row[f"conf_precision_all@{ct}"] = curve.precision_all
        ex.conf_kept, ex.conf_hits = _pooled_counts(curve)
        ex.conf_total = len(pts)
        ex.conf_hits_all = round(curve.precision_all * len(pts))
    return notes


def _put_voxels(row: dict[str, Any], occ: str, c: str, vs: Any) -> None:
    row[f"jaccard_{occ}_{c}"] = vs.jaccard
    row[f"voxel_precision_{occ}_{c}"] = vs.precision
    row[f"voxel_recall_{occ}_{c}"] = vs.recall
    row[f"empty_union_{occ}_{c}"] = bool(vs.empty_union)


def _filled_predictions(
    sample: Sample, completion: Completion, pts: NDArray[np.float64], config: ScoreConfig
) -> dict[str, NDArray[np.bool_]] | None:
    """Filled occupancy of a grid / mesh completion in each convention's grid (else None)."""
    specs = {c: sample.grid_specs.get(c) for c in config.conventions}
    if completion.kind == "grid":
        gc = str(completion.grid_convention)
        src = grid_spec_of(sample, gc)
        occ = completion_occupancy(completion)
        out = {}
        for c, spec in specs.items():
            if spec is None:
                continue
            if c == gc:
                out[c] = occ
            else:  # same camera frame: resample the grid's voxels into the other placement
                out[c] = resample_occupancy(Occupancy(occ, src, "filled"), np.eye(4), spec)
        return out
    if completion.kind == "mesh":
        import igl  # libigl: generalized winding numbers, robust to holes in the mesh

        assert completion.mesh_vertices is not None and completion.mesh_faces is not None
        V = np.ascontiguousarray(_to_camera(completion.mesh_vertices, completion, sample))
        F = np.ascontiguousarray(completion.mesh_faces, dtype=np.int64)
        out = {}
        for c, spec in specs.items():
            if spec is None:
                continue
            w = np.asarray(igl.fast_winding_number(V, F, spec.voxel_centers()))
            # inside (winding number), or holding a sampled surface point or a vertex
            out[c] = (w > 0.5).reshape(spec.shape) | spec.voxelize(pts) | spec.voxelize(V)
        return out
    return None


def _pooled_counts(curve: PrecisionCurve) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Kept points and kept hits at :data:`POOLED_CONFIDENCE_THRESHOLDS`, from the exact curve
    (kept at t = kept at the smallest distinct confidence >= t)."""
    # Completions store confidence as float32: compare against float32 thresholds, so that a
    # confidence of 0.9 is kept at the threshold 0.9.
    t = POOLED_CONFIDENCE_THRESHOLDS.astype(np.float32).astype(np.float64)
    pos = np.searchsorted(curve.thresholds, t, side="left")
    ok = pos < len(curve.thresholds)
    kept = np.zeros(len(t), np.int64)
    hits = np.zeros(len(t), np.int64)
    kept[ok] = curve.n_kept[pos[ok]]
    prec = np.nan_to_num(curve.precision[pos[ok]])
    hits[ok] = np.rint(prec * kept[ok]).astype(np.int64)
    return kept, hits


# -- CSV --------------------------------------------------------------------------------------
def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool | np.bool_):
        return "True" if v else "False"
    if isinstance(v, float | np.floating):
        return repr(float(v))  # shortest round-trip repr: the CSV reads back exactly
    return str(v)


def rows_to_csv_text(
    rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None
) -> str:
    cols = list(columns) if columns is not None else _columns_of(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_fmt(r.get(c)) for c in cols])
    return buf.getvalue()


def _columns_of(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    cols: list[str] = []
    seen: set[str] = set()
    for r in rows:
        for k in r:
            if k not in seen:
                seen.add(k)
                cols.append(k)
    return cols


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` via a temporary file renamed into place."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.tmp-{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, p)
    return p


def write_rows_csv(
    rows: Sequence[Mapping[str, Any]],
    path: str | os.PathLike[str],
    columns: Sequence[str] | None = None,
) -> Path:
    """Write score rows as CSV, atomically (temporary file + rename). Floats are written with
    their shortest round-trip repr, so :func:`read_rows_csv` gives back the same numbers."""
    return atomic_write_text(path, rows_to_csv_text(rows, columns))


def _parse(col: str, s: str) -> Any:
    if col in _STR_COLS:
        return s
    if col.startswith("empty_union_") or col == "valid":
        return None if s == "" else s == "True"
    if col in _INT_COLS:
        return int(s) if s else 0
    try:
        return float(s) if s != "" else float("nan")
    except ValueError:
        return s


def read_rows_csv(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Rows written by :func:`write_rows_csv` (numbers as float, flags as bool / None)."""
    p = Path(path)
    try:
        with p.open(newline="") as f:
            r = csv.reader(f)
            header = next(r)
            return [{c: _parse(c, v) for c, v in zip(header, line)} for line in r]
    except (OSError, StopIteration) as e:
        raise ValueError(f"{p}: not a readable scores CSV ({e})") from None


# -- summaries --------------------------------------------------------------------------------
def metric_columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The metric columns present in ``rows`` (by :data:`METRIC_PREFIXES`), in column order."""
    return [c for c in _columns_of(rows) if c.startswith(METRIC_PREFIXES)]


def _values(rows: Sequence[Mapping[str, Any]], m: str) -> NDArray[np.float64]:
    out = np.empty(len(rows), dtype=np.float64)
    for i, r in enumerate(rows):
        v = r.get(m)
        try:
            out[i] = float(v) if v is not None and v != "" else np.nan
        except (TypeError, ValueError):
            out[i] = np.nan
    return out


def _group_summary(
    rows: Sequence[Mapping[str, Any]], metrics: Sequence[str], n_boot: int, seed: int
) -> dict[str, Any]:
    st = [str(r.get("status", "")) for r in rows]
    return {
        "n_samples": len(rows),
        "n_ok": st.count("ok"),
        "n_missing": st.count("missing"),
        "n_invalid": st.count("invalid"),
        "n_failed": st.count("failed"),
        "metrics": {
            m: summarize(_values(rows, m), n_boot=n_boot, seed=seed).as_dict() for m in metrics
        },
    }


def summarize_rows(
    rows: Sequence[Mapping[str, Any]],
    metrics: Sequence[str] | None = None,
    n_boot: int = 1000,
    seed: int = 0,
) -> dict[str, Any]:
    """Per split, per object source within each split, and per object (headline metrics only):
    mean, median, std (ddof=1), n (finite scores), n_nan, bootstrap 95% CI of the mean.

    Missing / invalid / failed samples have NaN metrics: they are excluded from the statistics
    and counted (``n_missing``, ``n_invalid``, ``n_failed``), never scored 0.
    """
    ms = list(metrics) if metrics is not None else metric_columns(rows)
    headline = [m for m in ms if m.startswith(HEADLINE_PREFIXES)]
    by_split: dict[str, list[Mapping[str, Any]]] = {}
    for r in rows:
        by_split.setdefault(str(r.get("split", "")), []).append(r)
    out: dict[str, Any] = {"metrics": ms, "n_boot": n_boot, "seed": seed, "confidence": 0.95}
    splits: dict[str, Any] = {}
    for s, rs in by_split.items():
        entry = _group_summary(rs, ms, n_boot, seed)
        by_src: dict[str, list[Mapping[str, Any]]] = {}
        by_obj: dict[str, list[Mapping[str, Any]]] = {}
        for r in rs:
            by_src.setdefault(str(r.get("source", "")), []).append(r)
            by_obj.setdefault(str(r.get("object", "")), []).append(r)
        entry["by_source"] = {k: _group_summary(v, ms, n_boot, seed) for k, v in by_src.items()}
        entry["by_object"] = {
            k: {
                "n_samples": len(v),
                "metrics": {
                    m: summarize(_values(v, m), n_boot=n_boot, seed=seed).as_dict()
                    for m in headline
                },
            }
            for k, v in sorted(by_obj.items())
        }
        splits[s] = entry
    out["splits"] = splits
    return out


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, float | np.floating):
        f = float(x)
        return f if math.isfinite(f) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, Path):
        return str(x)
    return x


def _g(v: Any, digits: int = 5) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, int):
        return str(v)
    return f"{float(v):.{digits}g}"


def summary_markdown(summary: Mapping[str, Any]) -> str:
    """The Markdown tables of a :func:`summarize_rows` result (plus its ``run`` record, if any)."""
    lines = ["# Scores", ""]
    run = summary.get("run")
    conf = round(100 * float(summary.get("confidence", 0.95)))
    for s, e in summary.get("splits", {}).items():
        lines += [
            f"## {s or '(no split)'}",
            "",
            f"{e['n_samples']} samples: {e['n_ok']} ok, {e['n_missing']} missing, "
            f"{e['n_invalid']} invalid, {e['n_failed']} failed.",
            "",
            f"| metric | n | mean | median | std | {conf}% CI |",
            "| --- | ---: | ---: | ---: | ---: | --- |",
        ]
        for m, d in e["metrics"].items():
            lines.append(
                f"| {m} | {d['n']} | {_g(d['mean'])} | {_g(d['median'])} | {_g(d['std'])} "
                f"| [{_g(d['ci_low'])}, {_g(d['ci_high'])}] |"
            )
        srcs = e.get("by_source", {})
        if srcs:
            lines += ["", f"### {s}: by object source (mean [{conf}% CI], n)", ""]
            names = sorted(srcs)
            lines.append("| metric | " + " | ".join(names) + " |")
            lines.append("| --- |" + " --- |" * len(names))
            for m in e["metrics"]:
                cells = []
                for n in names:
                    d = srcs[n]["metrics"][m]
                    cells.append(
                        f"{_g(d['mean'])} [{_g(d['ci_low'], 4)}, {_g(d['ci_high'], 4)}], {d['n']}"
                    )
                lines.append(f"| {m} | " + " | ".join(cells) + " |")
        cc = (e.get("confidence") or {}).get("confidence_curve")
        if cc:
            lines += [
                "",
                f"### {s}: precision vs confidence (pooled, tau = {_g(cc['tau'])} m)",
                "",
                f"area {_g(cc['area'])}; precision with every point kept {_g(cc['precision_all'])}",
            ]
        cal = e.get("calibration")
        if cal:
            lines += ["", f"### {s}: calibration of occupancy probabilities", "",
                      "| grid convention | ECE | voxels |", "| --- | ---: | ---: |"]  # fmt: skip
            for c, d in cal.items():
                lines.append(f"| {c} | {_g(d['ece'])} | {d['n_voxels']} |")
        lines.append("")
    if run:
        lines += ["## Parameters", "", "```json", json.dumps(_jsonable(run), indent=2), "```", ""]
    return "\n".join(lines)


def write_summary(summary: Mapping[str, Any], out_dir: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Write ``summary.json`` (NaN as null) and ``summary.md`` into ``out_dir``, atomically."""
    d = Path(out_dir)
    j = atomic_write_text(d / "summary.json", json.dumps(_jsonable(summary), indent=2) + "\n")
    m = atomic_write_text(d / "summary.md", summary_markdown(summary))
    return j, m


# -- whole splits ------------------------------------------------------------------------------
@dataclass
class ScoreRun:
    """The result of :func:`score_split`: rows (split order), summary, and what was written."""

    split: str
    split_path: Path
    out_dir: Path
    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    config: ScoreConfig
    missing: list[str]
    unknown: list[str]
    bounds_warnings: list[tuple[str, str]]
    chunks_total: int
    chunks_resumed: int
    files: dict[str, Path] = field(default_factory=dict)
    confidence_curve: PrecisionCurve | None = None
    calibrations: dict[str, Calibration] = field(default_factory=dict)


@dataclass(frozen=True)
class _ChunkTask:
    split_path: str
    split_name: str
    start: int
    count: int
    completions: Any  # CompletionSource or dict subset
    config: ScoreConfig
    partial_dir: str


def _chunk_csv(partial: Path, start: int) -> Path:
    return partial / f"chunk_{start:010d}.csv"


def _run_chunk(task: _ChunkTask) -> tuple[int, int]:
    """Score one chunk and write its rows (CSV) and pooled extras (NPZ) atomically."""
    cfg = task.config
    with open_split(task.split_path, grids=_grid_selection(task.split_path)) as sp:
        samples = sp.get_chunk(task.start, task.count)
    rows: list[dict[str, Any]] = []
    extras: list[_Extras] = []
    for s in samples:
        try:
            comp = task.completions.get(s.sample_id)
        except CompletionError as e:
            row = _empty_row(s, cfg)
            row.update(status="invalid", reason=str(e))
            rows.append(row)
            continue
        row, ex = _score(s, comp, cfg)
        row["split"] = task.split_name
        rows.append(row)
        extras.append(ex)
    for r in rows:
        r["split"] = task.split_name
    partial = Path(task.partial_dir)
    arrays = _pool_extras(extras, cfg)
    tmp = partial / f".chunk_{task.start:010d}.npz.tmp-{os.getpid()}"
    with open(tmp, "wb") as f:
        np.savez(f, **arrays)  # type: ignore[arg-type]
    os.replace(tmp, partial / f"chunk_{task.start:010d}.npz")
    write_rows_csv(rows, _chunk_csv(partial, task.start), score_columns(cfg))  # the "done" marker
    return task.start, len(rows)


def _grid_selection(split_path: str) -> list[tuple[str, str]]:
    with open_split(split_path, grids=None) as sp:
        convs = list(sp.conventions)
    return [(c, k) for c in convs for k in ("gt_surface", "gt_filled")]


def _pool_extras(extras: Iterable[_Extras], cfg: ScoreConfig) -> dict[str, NDArray[Any]]:
    nt = len(POOLED_CONFIDENCE_THRESHOLDS)
    kept = np.zeros(nt, np.int64)
    hits = np.zeros(nt, np.int64)
    tot = np.zeros(3, np.int64)  # points, hits with every point kept, samples
    cal: dict[str, list[Calibration]] = {}
    for e in extras:
        if e.conf_kept is not None and e.conf_hits is not None:
            kept += e.conf_kept
            hits += e.conf_hits
            tot += (e.conf_total, e.conf_hits_all, 1)
        for c, v in e.calibrations.items():
            cal.setdefault(c, []).append(v)
    out: dict[str, NDArray[Any]] = {"conf_kept": kept, "conf_hits": hits, "conf_tot": tot}
    for c, vs in cal.items():
        k = Calibration.combine(vs)
        out[f"cal_{c}"] = np.stack([k.count.astype(np.float64), k.sum_predicted, k.sum_observed])
    return out


def _fingerprint(
    split_path: Path, n: int, comp_info: Mapping[str, Any], cfg: ScoreConfig, chunk: int
) -> str:
    st = split_path.stat()
    d = {
        "split": str(split_path.resolve()),
        "size": st.st_size,
        "mtime_ns": st.st_mtime_ns,
        "n_samples": n,
        "completions": comp_info,
        "config": cfg.to_dict(),
        "chunk_size": chunk,
    }
    return hashlib.sha256(json.dumps(_jsonable(d), sort_keys=True).encode()).hexdigest()


def _completions_info(completions: Any) -> dict[str, Any]:
    if isinstance(completions, CompletionSource):
        info = completions.describe()
        try:
            st = completions.path.stat()
            info["size"], info["mtime_ns"] = st.st_size, st.st_mtime_ns
        except OSError:
            pass
        return info
    ids = sorted(completions)
    h = hashlib.sha256("\n".join(ids).encode()).hexdigest()
    frames = sorted({f"{c.kind}:{c.frame}:{c.normalization}" for c in completions.values()})
    return {
        "format": "in-memory mapping",
        "n_completions": len(ids),
        "ids_sha256": h,
        "kinds": frames,
    }


def uses_gt_normalization(info: Mapping[str, Any]) -> bool:
    """Whether the declared completions depend on the ground truth to place them (gt_bbox)."""
    s = json.dumps(_jsonable(info))
    return "gt_bbox" in s


def score_split(
    split: str | Path | Split,
    completions: Mapping[str, Completion] | CompletionSource,
    out_dir: str | Path,
    config: ScoreConfig | None = None,
    executor: ExecutorSpec | None = None,
    progress: bool = True,
    resume: bool = True,
    label: str | None = None,
    *,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    warn_unknown: bool = True,
    plots: bool = True,
    n_boot: int = 1000,
    log: Callable[[str], None] | None = None,
) -> ScoreRun:
    """Score every sample of one split; write ``scores.csv``, ``summary.json`` / ``.md``,
    ``missing.txt``, ``unknown.txt``, ``warnings.txt`` and plots into ``out_dir``.

    Samples are scored in chunks of ``chunk_size`` (each task opens the split itself) over
    ``executor`` (:func:`scdata.parallel.parallel_map`). Every finished chunk is written under
    ``out_dir/.partial/<split>/``; with ``resume`` a rerun skips the chunks already there
    (if the split, completions and config are unchanged), so the final CSV is identical to
    an uninterrupted run. ``label`` names the completions in the record (e.g. the model).

    On Dask (``executor`` with a scheduler or a LocalCluster) every worker must see the split,
    the completions and ``out_dir`` at the same paths (tasks carry absolute paths; a relative
    completions path is resolved by the worker). ``out_dir`` is locked for the run
    (:func:`scdata.locking.output_lock`): a second run on it raises
    :class:`~scdata.locking.LockError` (an ``OSError``) naming the holder; ``log`` is told when
    the stale lock of a killed run is taken over.
    """
    cfg = config or ScoreConfig()
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    split_path = Path(split.path if isinstance(split, Split) else split)
    with open_split(split_path, grids=None) as sp:
        split_name = sp.split_name
        n = len(sp)
        ids = sp.sample_ids()
        split_convs = list(sp.conventions)
    for c in cfg.conventions:
        if c not in split_convs:
            raise ValueError(f"{split_path}: no grid convention {c!r} (has {split_convs})")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    from scdata.locking import output_lock

    with output_lock(out, "score", log):
        return _score_locked(
            split_path, split_name, n, ids, completions, out, cfg, executor, progress, resume,
            label, chunk_size, warn_unknown, plots, n_boot,
        )  # fmt: skip


def _remove_stale_temporaries(folder: Path) -> None:
    """Temporaries (``.<name>.tmp-<pid>``) left in ``folder`` by a killed run; safe to remove
    under the output lock (no other run writes here)."""
    for p in folder.glob(".*.tmp-*"):
        with contextlib.suppress(OSError):
            p.unlink()


def _score_locked(
    split_path: Path,
    split_name: str,
    n: int,
    ids: list[str],
    completions: Mapping[str, Completion] | CompletionSource,
    out: Path,
    cfg: ScoreConfig,
    executor: ExecutorSpec | None,
    progress: bool,
    resume: bool,
    label: str | None,
    chunk_size: int,
    warn_unknown: bool,
    plots: bool,
    n_boot: int,
) -> ScoreRun:
    for d in (out, out / "plots"):
        _remove_stale_temporaries(d)
    comp_ids = set(completions.ids() if isinstance(completions, CompletionSource) else completions)
    known = set(ids)
    unknown = sorted(comp_ids - known)
    missing = [s for s in ids if s not in comp_ids]
    if unknown and warn_unknown:
        warnings.warn(
            f"{len(unknown)} completion id(s) are not samples of split {split_name} "
            f"(listed in {out / 'unknown.txt'}): {', '.join(unknown[:5])}"
            + (" ..." if len(unknown) > 5 else ""),
            stacklevel=3,
        )

    info = _completions_info(completions)
    partial = out / ".partial" / split_name
    fp = _fingerprint(split_path, n, info, cfg, chunk_size)
    meta = partial / "meta.json"
    if partial.exists():
        old = json.loads(meta.read_text()).get("fingerprint") if meta.is_file() else None
        if not resume or old != fp:
            shutil.rmtree(partial)
    partial.mkdir(parents=True, exist_ok=True)
    atomic_write_text(meta, json.dumps({"fingerprint": fp}))

    starts = list(range(0, n, chunk_size))
    done = {s for s in starts if _chunk_csv(partial, s).is_file()}
    tasks = []
    for s in starts:
        if s in done:
            continue
        cnt = min(chunk_size, n - s)
        if isinstance(completions, CompletionSource):
            comp: Any = completions
        else:
            comp = {k: completions[k] for k in ids[s : s + cnt] if k in completions}
        # absolute paths: a Dask worker may run in another working directory
        tasks.append(
            _ChunkTask(str(split_path.resolve()), split_name, s, cnt, comp, cfg,
                       str(partial.resolve()))
        )  # fmt: skip

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, initial=sum(min(chunk_size, n - s) for s in done), unit="sample",
                   desc=f"score {split_name}")  # fmt: skip
    for _, k in parallel_map(_run_chunk, tasks, executor):
        if bar is not None:
            bar.update(k)
    if bar is not None:
        bar.close()

    rows: list[dict[str, Any]] = []
    arrays: list[dict[str, NDArray[Any]]] = []
    for s in starts:
        rows.extend(read_rows_csv(_chunk_csv(partial, s)))
        with np.load(partial / f"chunk_{s:010d}.npz", allow_pickle=False) as z:
            arrays.append({k: z[k] for k in z.files})
    curve, cals = _pooled_results(arrays, cfg)

    files: dict[str, Path] = {}
    files["scores"] = write_rows_csv(rows, out / "scores.csv", score_columns(cfg))
    files["missing"] = atomic_write_text(out / "missing.txt", "".join(f"{s}\n" for s in missing))
    files["unknown"] = atomic_write_text(out / "unknown.txt", "".join(f"{s}\n" for s in unknown))
    bw = [(str(r["sample_id"]), str(r["bounds_warning"])) for r in rows if r.get("bounds_warning")]
    files["warnings"] = atomic_write_text(
        out / "warnings.txt", "".join(f"{s}\t{m}\n" for s, m in bw)
    )
    if bw:
        warnings.warn(
            f"{len(bw)} completion(s) of split {split_name} lie far outside the expected bounds "
            f"(wrong --frame or units?): "
            + ", ".join(f"{s} ({m})" for s, m in bw[:5])
            + (" ..." if len(bw) > 5 else "")
            + f"; all in {files['warnings']}",
            stacklevel=3,
        )
    summary = summarize_rows(rows, n_boot=n_boot, seed=cfg.seed)
    entry = summary["splits"].setdefault(split_name, {})
    if curve is not None:
        entry["confidence"] = {"confidence_curve": _curve_record(curve)}
    if cals:
        entry["calibration"] = {
            c: {"ece": k.ece, "n_voxels": k.n, "count": k.count.tolist()} for c, k in cals.items()
        }
    summary["run"] = run_record(
        cfg, info, label, {split_name: str(split_path)}, missing, unknown, bw
    )
    files["summary_json"], files["summary_md"] = write_summary(summary, out)
    if plots:
        from scdata.report.plots import save_score_plots

        files.update(save_score_plots(rows, summary, out / "plots", curves={split_name: curve},
                                      calibrations={split_name: cals}))  # fmt: skip
    shutil.rmtree(partial, ignore_errors=True)
    try:
        (out / ".partial").rmdir()
    except OSError:
        pass
    return ScoreRun(
        split=split_name,
        split_path=split_path,
        out_dir=out,
        rows=rows,
        summary=summary,
        config=cfg,
        missing=missing,
        unknown=unknown,
        bounds_warnings=bw,
        chunks_total=len(starts),
        chunks_resumed=len(done),
        files=files,
        confidence_curve=curve,
        calibrations=cals,
    )


def _curve_record(c: PrecisionCurve) -> dict[str, Any]:
    return {
        "tau": c.tau,
        "area": c.area,
        "precision_all": c.precision_all,
        "thresholds": c.thresholds.tolist(),
        "precision": c.precision.tolist(),
        "fraction_kept": c.fraction_kept.tolist(),
    }


def _pooled_results(
    arrays: Sequence[Mapping[str, NDArray[Any]]], cfg: ScoreConfig
) -> tuple[PrecisionCurve | None, dict[str, Calibration]]:
    t = POOLED_CONFIDENCE_THRESHOLDS
    kept = np.zeros(len(t), np.int64)
    hits = np.zeros(len(t), np.int64)
    tot = np.zeros(3, np.int64)
    cal: dict[str, NDArray[np.float64]] = {}
    for a in arrays:
        kept += a["conf_kept"]
        hits += a["conf_hits"]
        tot += a["conf_tot"]
        for k, v in a.items():
            if k.startswith("cal_"):
                c = k[4:]
                cal[c] = cal[c] + v if c in cal else np.array(v, dtype=np.float64)
    curve = None
    if tot[2] > 0 and tot[0] > 0:
        with np.errstate(invalid="ignore", divide="ignore"):
            prec = np.where(kept > 0, hits / np.maximum(kept, 1), np.nan)
        frac = kept / tot[0]
        curve = PrecisionCurve(
            thresholds=t.astype(np.float64),
            precision=prec.astype(np.float64),
            fraction_kept=frac.astype(np.float64),
            n_kept=kept,
            tau=cfg.confidence_tau,
            area=_curve_area(frac.astype(np.float64), prec.astype(np.float64)),
            precision_all=float(tot[1] / tot[0]),
        )
    edges = np.linspace(0.0, 1.0, cfg.calibration_bins + 1)
    cals = {
        c: Calibration(edges, np.rint(v[0]).astype(np.int64), v[1], v[2]) for c, v in cal.items()
    }
    return curve, cals


def run_record(
    cfg: ScoreConfig,
    completions_info: Mapping[str, Any],
    label: str | None,
    splits: Mapping[str, str],
    missing: Sequence[str],
    unknown: Sequence[str],
    bounds_warnings: Sequence[tuple[str, str]],
) -> dict[str, Any]:
    """Everything a score depends on: config, versions, the declared frame, the splits."""
    from scdata import __version__

    return {
        "scdata_version": __version__,
        "label": label,
        "config": cfg.to_dict(),
        "completions": dict(completions_info),
        "normalization_uses_ground_truth": uses_gt_normalization(completions_info),
        "grid_conventions": {c.name: c.description for c in GRID_CONVENTIONS.values()},
        "jaccard_surface": "predicted points (FPS to fps_points) voxelized vs gt_surface",
        "jaccard_filled": "filled prediction (grid / mesh completions) vs gt_filled",
        "splits": dict(splits),
        "n_missing": len(missing),
        "n_unknown": len(unknown),
        "n_bounds_warnings": len(bounds_warnings),
    }

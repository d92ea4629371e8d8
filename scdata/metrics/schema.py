"""The score row: its columns, the scoring configuration, and the row read back from CSV text.

Row schema (:func:`score_columns`; every metric in metres / metres^2, nothing x1000):

``split, sample_id, object, view, source, status, reason, kind, frame, normalization,
n_pred, n_gt, bounds_warning``, then per grid convention ``C``:
``jaccard_surface_C`` (the predicted points, FPS'd to ``fps_points``, voxelized into the sample's
grid ``C`` vs the stored ``gt_surface`` grid), ``voxel_precision_surface_C``,
``voxel_recall_surface_C``, ``empty_union_surface_C``; ``jaccard_filled_C`` (+ precision, recall,
empty_union: grid and mesh completions only, vs ``gt_filled``; NaN otherwise, with a note in
``reason``); ``ece_C`` (probability grids in convention ``C`` only); with ``mesh_jaccard_usn``
``jaccard_mesh_usn`` (USN's mesh Jaccard, :mod:`scdata.metrics.mesh_jaccard`: mesh and grid
completions vs the ground-truth mesh; NaN with a note for points); then ``chamfer_l1``,
``chamfer_l2``, ``d1_mean``, ``d2_mean`` (squared, pred->gt and gt->pred), ``d1_l1_mean``,
``d2_l1_mean`` (Euclidean), ``fscore@t``, ``precision@t``, ``recall@t`` per tau, ``hausdorff``,
``hausdorff_p95``, and for completions with per-point confidence ``conf_auc@t`` /
``conf_precision_all@t`` (precision-vs-confidence curve at ``confidence_tau``).

``status``: ``ok``; ``missing`` (no completion: every metric NaN, never 0); ``invalid`` (the
completion is malformed: NaN / inf points, empty, bad grid, unreadable file: NaN metrics and the
reason); ``failed`` (an unexpected exception while scoring: NaN metrics, the exception in
``reason``). A bad sample never stops a run.

Bench rows (:func:`bench_columns`) add ``adapter`` first and ``model_s`` last. Pure: no file
I/O here (the files: :mod:`scdata.runs.files`; rows are written as CSV by the one writer,
:func:`scdata.jobs.write_rows_csv` / :func:`scdata.jobs.rows_to_csv_text`).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from scdata.docstrings import fill_doc
from scdata.grids import DEFAULT_CONVENTIONS, check_conventions
from scdata.jobs import columns_of

STATUSES = ("ok", "missing", "invalid", "failed")
#: The text columns that open every row (which sample, its status, what the completion was).
_LEAD_COLS = (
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
)
STR_COLS = (*_LEAD_COLS, "bounds_warning")
INT_COLS = ("n_pred", "n_gt")
#: The columns before the metrics, in row order.
_HEAD_COLS = (*_LEAD_COLS, *INT_COLS, "bounds_warning")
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
    #: add USN's mesh Jaccard column ``jaccard_mesh_usn`` (needs the ground-truth meshes:
    #: :func:`scdata.runs.score.score_split`'s ``gt_meshes``)
    mesh_jaccard_usn: bool = False
    #: how a grid completion is meshed for ``jaccard_mesh_usn``: ``varley`` (the published
    #: program, USN's protocol), ``varley-corrected`` or ``marching-cubes``
    #: (:mod:`scdata.reconstruction`)
    mesh_method: str = "varley"

    def __post_init__(self) -> None:
        from scdata.reconstruction.methods import check_method

        check_method(self.mesh_method)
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
        """The fields as a JSON-ready dict (tuples as lists)."""
        d = asdict(self)
        d["conventions"] = list(self.conventions)
        d["taus"] = list(self.taus)
        d["units"] = "metres (camera frame); chamfer_l2, d1_mean, d2_mean in metres^2; no x1000"
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ScoreConfig:
        """Inverse of :meth:`to_dict`; unknown keys are ignored."""
        names = set(cls.__dataclass_fields__)
        kw = {k: v for k, v in d.items() if k in names}
        for k in ("conventions", "taus"):
            if k in kw:
                kw[k] = tuple(kw[k])
        return cls(**kw)


def tau_s(t: float) -> str:
    """A threshold as it appears in a column name (``%g``).

    Parameters
    ----------
    t : float
        A distance threshold (metres).

    Returns
    -------
    str
        E.g. ``"0.01"``.

    Examples
    --------
    >>> tau_s(0.010), tau_s(1e-5)
    ('0.01', '1e-05')
    """
    return f"{t:g}"


@fill_doc
def score_columns(config: ScoreConfig) -> list[str]:
    """The CSV columns of a row under ``config``, in order.

    %(parameters_score_config)s

    Returns
    -------
    list of str
        The columns (module docstring).

    Examples
    --------
    >>> score_columns(ScoreConfig(conventions=("varley",), taus=(0.01,)))[13:15]
    ['jaccard_surface_varley', 'voxel_precision_surface_varley']
    """
    cols = list(_HEAD_COLS)
    for c in config.conventions:
        for occ in ("surface", "filled"):
            cols += [
                f"jaccard_{occ}_{c}",
                f"voxel_precision_{occ}_{c}",
                f"voxel_recall_{occ}_{c}",
                f"empty_union_{occ}_{c}",
            ]
        cols.append(f"ece_{c}")
    if config.mesh_jaccard_usn:
        cols.append("jaccard_mesh_usn")
    cols += ["chamfer_l1", "chamfer_l2", "d1_mean", "d2_mean", "d1_l1_mean", "d2_l1_mean"]
    for t in config.taus:
        cols += [f"fscore@{tau_s(t)}", f"precision@{tau_s(t)}", f"recall@{tau_s(t)}"]
    cols += ["hausdorff", f"hausdorff_p{config.hausdorff_percentile:g}"]
    ct = tau_s(config.confidence_tau)
    cols += [f"conf_auc@{ct}", f"conf_precision_all@{ct}"]
    return cols


def empty_row(sample: Any, config: ScoreConfig) -> dict[str, Any]:
    """The row of a sample before scoring: every metric NaN, counts 0, flags None.

    Parameters
    ----------
    sample : Sample
        The split sample (its id, object, view, source and ground-truth size are filled in).
    config : ScoreConfig
        The scoring configuration (conventions, taus, percentile, confidence tau).

    Returns
    -------
    dict
        Column -> value, for every column of :func:`score_columns`.
    """
    row: dict[str, Any] = {}
    for c in score_columns(config):
        if c in STR_COLS:
            row[c] = ""
        elif c.startswith("empty_union_"):
            row[c] = None
        elif c in INT_COLS:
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


@fill_doc
def bench_columns(config: ScoreConfig) -> list[str]:
    """The bench's CSV columns: ``adapter``, the scoring columns, ``model_s`` per sample.

    %(parameters_score_config)s

    Returns
    -------
    list of str
        ``["adapter", *score_columns(config), "model_s"]``.
    """
    return ["adapter", *score_columns(config), "model_s"]


# -- CSV text read back (written by scdata.jobs.rows_to_csv_text) ---------------------------------
def parse_cell(col: str, s: str) -> Any:
    """One CSV cell back as a value (inverse of :func:`format_cell`).

    Parameters
    ----------
    col : str
        The column (it decides the type: text, flag, integer or float).
    s : str
        The cell text.

    Returns
    -------
    str, bool, None, int or float
        The value (an empty float cell is NaN, an empty flag None).
    """
    if col in STR_COLS:
        return s
    if col.startswith("empty_union_") or col == "valid":
        return None if s == "" else s == "True"
    if col in INT_COLS:
        return int(s) if s else 0
    try:
        return float(s) if s != "" else float("nan")
    except ValueError:
        return s


def rows_from_csv_text(text: str) -> list[dict[str, Any]]:
    """Rows of :func:`rows_to_csv_text` text (numbers as float, flags as bool / None).

    Parameters
    ----------
    text : str
        CSV text with a header line.

    Returns
    -------
    list of dict
        One row per line, column -> value (:func:`parse_cell`).
    """
    r = csv.reader(io.StringIO(text, newline=""))
    header = next(r)
    return [{c: parse_cell(c, v) for c, v in zip(header, line)} for line in r]


# -- metric columns --------------------------------------------------------------------------------
def metric_columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The metric columns present in ``rows`` (by :data:`METRIC_PREFIXES`), in column order.

    Parameters
    ----------
    rows : sequence of mapping
        Score rows (column -> value).

    Returns
    -------
    list of str
        The metric columns.
    """
    return [c for c in columns_of(rows) if c.startswith(METRIC_PREFIXES)]


def values(rows: Sequence[Mapping[str, Any]], m: str) -> NDArray[np.float64]:
    """One column of ``rows`` as floats (missing, empty or non-numeric cells: NaN).

    Parameters
    ----------
    rows : sequence of mapping
        Score rows (column -> value).
    m : str
        The column.

    Returns
    -------
    numpy.ndarray, shape (len(rows),), float64
        The values, in the column's unit.
    """
    out = np.empty(len(rows), dtype=np.float64)
    for i, r in enumerate(rows):
        v = r.get(m)
        try:
            out[i] = float(v) if v is not None and v != "" else np.nan
        except (TypeError, ValueError):
            out[i] = np.nan
    return out

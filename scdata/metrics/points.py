"""Point-cloud metrics: directional NN terms, chamfer (L1 / L2), F-score, Hausdorff.

Conventions (see docs/METRICS.md for the formulas and how other codebases name them):

* ``d1`` = squared Euclidean distance from each *predicted* point to its nearest ground-truth
  point; ``d2`` = the same from each *ground-truth* point to the prediction.
* Every distance is in the units of the input coordinates (metres in the camera frame, or unit
  cube units for normalised shapes). Nothing is multiplied by 1000: scale for display yourself.
* Nearest neighbours are exact, on **float64** copies of the inputs (:mod:`scdata.metrics.nn`:
  both directions in one compiled call; pykdtree without numba), so the squared distances are
  exact float64 sums of squared coordinate differences (float32 inputs are upcast first; their
  distances are those of the float32 coordinates, computed in float64).
* Thresholds ``tau`` are Euclidean distances, compared as ``sqrt(d) < tau`` (strictly less, as
  Tatarchenko et al. 2019 and PoinTr); never applied to squared distances.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from scdata.docstrings import fill_doc
from scdata.metrics import nn

#: Default F-score threshold: 0.01 in the units of the inputs (PoinTr's tau on unit shapes).
DEFAULT_TAUS: tuple[float, ...] = (0.01,)
#: Default upper percentile for the robust Hausdorff distance.
DEFAULT_HAUSDORFF_PERCENTILE = 95.0
OnInvalid = Literal["raise", "nan"]


# -- input checking ---------------------------------------------------------------------------
def as_points(points: ArrayLike, name: str) -> NDArray[np.float64]:
    """Check a point cloud and return it as a C-contiguous float64 ``(N, 3)`` array.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Coordinates of any real integer or floating dtype.
    name : str
        What the cloud is, for the messages (``"pred"``, ``"gt"``).

    Returns
    -------
    numpy.ndarray, shape (N, 3), float64
        The points (a copy unless already C-contiguous float64), in their frame and units.

    Raises
    ------
    ValueError
        Naming ``name``: a wrong shape, a non-numeric / boolean / complex dtype, an empty
        cloud, or NaN / inf coordinates.

    Examples
    --------
    >>> as_points([[0, 0, 1]], "pred")
    array([[0., 0., 1.]])
    """
    arr = np.asarray(points)
    if arr.dtype == np.bool_ or not (
        np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)
    ):
        raise ValueError(f"{name}: expected real numeric coordinates, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name}: points must have shape (N, 3), got {arr.shape}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name}: the point cloud is empty")
    out = np.ascontiguousarray(arr, dtype=np.float64)
    if not np.isfinite(out).all():  # whole-array check first: 25x cheaper than per row
        finite = np.isfinite(out).all(axis=1)
        bad = int((~finite).sum())
        raise ValueError(
            f"{name}: {bad} of {len(out)} points have NaN or inf coordinates "
            f"(first at row {int(np.argmin(finite))})"
        )
    return out


def _as_taus(tau: float | Sequence[float], name: str = "tau") -> NDArray[np.float64]:
    t = np.atleast_1d(np.asarray(tau, dtype=np.float64))
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"{name}: expected a number or a non-empty sequence, got {tau!r}")
    if not (np.isfinite(t).all() and (t > 0).all()):
        raise ValueError(f"{name}: thresholds must be positive finite distances, got {tau!r}")
    return t


# -- nearest neighbours (scdata.metrics.nn) -----------------------------------------------------
def _nn_sq(query: NDArray[np.float64], reference: NDArray[np.float64]) -> NDArray[np.float64]:
    return nn.nn_sq(query, reference)


def _terms_unordered(
    p: NDArray[np.float64], g: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.intp], NDArray[np.intp]]:
    """d1 and d2 in a spatial point order, with the two permutations used.

    ``d1[i]`` belongs to ``p[order_p[i]]``; aggregates (means, maxima, counts) need no unsorting.
    """
    return nn.both_directions(p, g)


def nn_sq_distances(query: ArrayLike, reference: ArrayLike) -> NDArray[np.float64]:
    """Squared Euclidean distance from each ``query`` point to its nearest ``reference`` point.

    Exact (float64; :mod:`scdata.metrics.nn`, single-threaded).

    Parameters
    ----------
    query : array_like, shape (N, 3)
        The points whose nearest neighbours are looked for.
    reference : array_like, shape (M, 3)
        The points searched, in the same frame and unit.

    Returns
    -------
    numpy.ndarray, shape (N,), float64
        Squared distances (input units squared), in ``query``'s order.

    Examples
    --------
    >>> nn_sq_distances([[0, 0, 0], [0, 0, 3]], [[0, 0, 1]])
    array([1., 4.])
    """
    return _nn_sq(as_points(query, "query"), as_points(reference, "reference"))


@dataclass(frozen=True)
class DirectionalTerms:
    """Per-point squared nearest-neighbour distances of two clouds, in input order.

    Attributes
    ----------
    d1 : numpy.ndarray, shape (N,), float64
        Squared distance from each predicted point to the ground truth (input units squared).
    d2 : numpy.ndarray, shape (M,), float64
        Squared distance from each ground-truth point to the prediction.
    """

    d1: NDArray[np.float64]
    d2: NDArray[np.float64]


@fill_doc
def directional_terms(pred: ArrayLike, gt: ArrayLike) -> DirectionalTerms:
    """Both directional squared nearest-neighbour distances, in the input point order.

    %(parameters_pred_gt)s

    Returns
    -------
    DirectionalTerms
        ``d1`` of shape (N,) (pred -> gt) and ``d2`` of shape (M,) (gt -> pred), float64,
        input units squared.

    Examples
    --------
    >>> t = directional_terms([[0, 0, 0], [2, 0, 0]], [[0, 0, 0]])
    >>> t.d1, t.d2
    (array([0., 4.]), array([0.]))
    """
    d1s, d2s, op, og = _terms_unordered(as_points(pred, "pred"), as_points(gt, "gt"))
    d1, d2 = np.empty_like(d1s), np.empty_like(d2s)
    d1[op], d2[og] = d1s, d2s
    return DirectionalTerms(d1, d2)


def _sqrt_terms(pred: ArrayLike, gt: ArrayLike) -> tuple[NDArray[np.float64], ...]:
    """(d1, d2, sqrt d1, sqrt d2) in sorted order: enough for every aggregate metric."""
    d1, d2, _, _ = _terms_unordered(as_points(pred, "pred"), as_points(gt, "gt"))
    return d1, d2, np.sqrt(d1), np.sqrt(d2)


# -- single metrics ---------------------------------------------------------------------------
@fill_doc
def chamfer_l1(pred: ArrayLike, gt: ArrayLike) -> float:
    """Chamfer distance CD-L1 (PCN, PoinTr): ``0.5 * (mean sqrt(d1) + mean sqrt(d2))``.

    ``d1`` / ``d2``: squared distances from each predicted point to the ground truth and back
    (module docstring); nearest neighbours are exact, in float64.

    %(parameters_pred_gt)s

    Returns
    -------
    float
        The mean Euclidean nearest-neighbour distance of the two directions, averaged, in the
        inputs' unit (metres for scdata's camera-frame clouds; not multiplied by 1000).

    %(raises_cloud)s

    See Also
    --------
    chamfer_l2, point_metrics

    Examples
    --------
    >>> pred = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
    >>> gt = [[0.0, 0.0, 0.0]]
    >>> chamfer_l1(pred, gt)  # 0.5 * ((0 + 1) / 2 + 0)
    0.25
    """
    _, _, s1, s2 = _sqrt_terms(pred, gt)
    return _cd_l1(s1, s2)


@fill_doc
def chamfer_l2(pred: ArrayLike, gt: ArrayLike) -> float:
    """Chamfer distance CD-L2 (PoinTr): ``mean d1 + mean d2`` (squared distances, no 0.5).

    %(parameters_pred_gt)s

    Returns
    -------
    float
        The sum of the two mean squared nearest-neighbour distances, in the inputs' unit
        squared (m^2 for scdata's camera-frame clouds).

    %(raises_cloud)s

    Examples
    --------
    >>> chamfer_l2([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]])  # (0 + 1) / 2 + 0
    0.5
    """
    d1, d2, _, _ = _sqrt_terms(pred, gt)
    return float(d1.mean() + d2.mean())


@dataclass(frozen=True)
class FScore:
    """F-score at one Euclidean threshold ``tau`` (Tatarchenko et al. 2019).

    ``precision`` = share of predicted points closer than ``tau`` to the ground truth,
    ``recall`` = share of ground-truth points closer than ``tau`` to the prediction,
    ``fscore`` = their harmonic mean (0 when both are 0).
    """

    tau: float
    fscore: float
    precision: float
    recall: float


@overload
def fscore(pred: ArrayLike, gt: ArrayLike, tau: float) -> FScore: ...
@overload
def fscore(pred: ArrayLike, gt: ArrayLike, tau: Sequence[float]) -> tuple[FScore, ...]: ...
@fill_doc
def fscore(
    pred: ArrayLike, gt: ArrayLike, tau: float | Sequence[float]
) -> FScore | tuple[FScore, ...]:
    """F-score of a prediction at a Euclidean distance threshold (Tatarchenko et al. 2019).

    A point counts when its nearest neighbour in the other cloud is strictly closer than
    ``tau`` (``sqrt(d) < tau``).

    %(parameters_pred_gt)s
    tau : float or sequence of float
        Threshold(s), positive Euclidean distances in the inputs' unit (0.01 on unit shapes is
        PoinTr's).

    Returns
    -------
    FScore or tuple of FScore
        One :class:`FScore` (``tau``, ``fscore``, ``precision``, ``recall``, each in
        ``[0, 1]``) for a number, one per threshold for a sequence.

    Raises
    ------
    ValueError
        A bad cloud, or a threshold that is not a positive finite number.

    Examples
    --------
    >>> pred = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
    >>> gt = [[0.0, 0.0, 0.0]]
    >>> fscore(pred, gt, 0.5)  # precision 1/2, recall 1/1
    FScore(tau=0.5, fscore=0.666..., precision=0.5, recall=1.0)
    >>> [f.fscore for f in fscore(pred, gt, [0.5, 2.0])]
    [0.666..., 1.0]
    """
    taus = _as_taus(tau)
    _, _, s1, s2 = _sqrt_terms(pred, gt)
    out = _fscores(s1, s2, taus)
    return out if isinstance(tau, Sequence | np.ndarray) else out[0]


@dataclass(frozen=True)
class Hausdorff:
    """Symmetric Hausdorff distance (Euclidean, input units).

    Attributes
    ----------
    max : float
        ``max(max sqrt(d1), max sqrt(d2))``.
    percentile_value : float
        The maximum of the two directional ``percentile``-th percentiles of the Euclidean
        distances (numpy's linear interpolation).
    percentile : float
        The percentile, in ``[0, 100]``.
    """

    max: float
    percentile_value: float
    percentile: float = DEFAULT_HAUSDORFF_PERCENTILE


@fill_doc
def hausdorff(
    pred: ArrayLike, gt: ArrayLike, percentile: float = DEFAULT_HAUSDORFF_PERCENTILE
) -> Hausdorff:
    """Symmetric Hausdorff distance: the maximum and a robust percentile.

    %(parameters_pred_gt)s
    percentile : float, default 95.0
        The robust variant's percentile, in ``[0, 100]``.

    Returns
    -------
    Hausdorff
        ``max`` and ``percentile_value``, Euclidean distances in the inputs' unit.

    Examples
    --------
    >>> hausdorff([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]]).max
    3.0
    """
    _check_percentile(percentile)
    _, _, s1, s2 = _sqrt_terms(pred, gt)
    return _hausdorff(s1, s2, percentile)


# -- everything at once -----------------------------------------------------------------------
@dataclass(frozen=True)
class PointScores:
    """All point metrics of one prediction against one ground truth (input units, no x1000).

    ``chamfer_l1``, ``d1_l1_mean``, ``d2_l1_mean``, ``hausdorff`` and
    ``hausdorff_percentile`` are Euclidean distances in the inputs' unit; ``chamfer_l2``,
    ``d1_mean`` and ``d2_mean`` squared ones; ``fscores`` one :class:`FScore` per threshold;
    ``n_pred`` / ``n_gt`` the cloud sizes. ``valid`` is False when the inputs were rejected
    (only with ``on_invalid="nan"``); every number is then NaN and ``reason`` says why.
    """

    chamfer_l1: float
    chamfer_l2: float
    d1_mean: float  # mean squared distance pred -> gt
    d2_mean: float  # mean squared distance gt -> pred
    d1_l1_mean: float  # mean Euclidean distance pred -> gt
    d2_l1_mean: float  # mean Euclidean distance gt -> pred
    hausdorff: float
    hausdorff_percentile: float
    fscores: tuple[FScore, ...]
    percentile: float = DEFAULT_HAUSDORFF_PERCENTILE
    n_pred: int = 0
    n_gt: int = 0
    valid: bool = True
    reason: str = ""

    def as_dict(self) -> dict[str, float | int | bool | str]:
        """Flat record for a CSV row.

        Returns
        -------
        dict
            Metric name -> value; F-score columns are ``fscore@{tau:g}``,
            ``precision@{tau:g}``, ``recall@{tau:g}``; the percentile's is
            ``hausdorff_p{percentile:g}``.
        """
        d: dict[str, float | int | bool | str] = {
            "chamfer_l1": self.chamfer_l1,
            "chamfer_l2": self.chamfer_l2,
            "d1_mean": self.d1_mean,
            "d2_mean": self.d2_mean,
            "d1_l1_mean": self.d1_l1_mean,
            "d2_l1_mean": self.d2_l1_mean,
            "hausdorff": self.hausdorff,
            f"hausdorff_p{self.percentile:g}": self.hausdorff_percentile,
        }
        for f in self.fscores:
            d[f"fscore@{f.tau:g}"] = f.fscore
            d[f"precision@{f.tau:g}"] = f.precision
            d[f"recall@{f.tau:g}"] = f.recall
        d.update(
            {"n_pred": self.n_pred, "n_gt": self.n_gt, "valid": self.valid, "reason": self.reason}
        )
        return d


@fill_doc
def point_metrics(
    pred: ArrayLike,
    gt: ArrayLike,
    taus: float | Sequence[float] = DEFAULT_TAUS,
    *,
    percentile: float = DEFAULT_HAUSDORFF_PERCENTILE,
    on_invalid: OnInvalid = "raise",
) -> PointScores:
    """Chamfer L1/L2, directional means, Hausdorff and F-scores from ONE pair of NN queries.

    The fast path for scoring. Bad *point clouds* (wrong shape or dtype, empty, NaN / inf)
    raise ``ValueError`` with ``on_invalid="raise"`` (default); with ``on_invalid="nan"`` they
    give a result with NaN numbers, ``valid=False`` and the error message in ``reason``. Bad
    *parameters* (``taus``, ``percentile``, ``on_invalid``) always raise.

    %(parameters_pred_gt)s
    taus : float or sequence of float, default (0.01,)
        F-score thresholds, Euclidean distances in the inputs' unit.
    percentile : float, default 95.0
        The robust Hausdorff percentile.
    on_invalid : {"raise", "nan"}, default "raise"
        What a bad cloud gives.

    Returns
    -------
    PointScores
        Every point metric (input units; squared ones for ``chamfer_l2``, ``d1_mean``,
        ``d2_mean``).

    Examples
    --------
    >>> s = point_metrics([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], taus=0.5)
    >>> s.chamfer_l1, s.chamfer_l2, s.hausdorff, s.fscores[0].precision
    (0.25, 0.5, 1.0, 0.5)
    """
    if on_invalid not in ("raise", "nan"):
        raise ValueError(f"on_invalid must be 'raise' or 'nan', got {on_invalid!r}")
    taus_a = _as_taus(taus, "taus")
    _check_percentile(percentile)
    try:
        p, g = as_points(pred, "pred"), as_points(gt, "gt")
    except ValueError as e:
        if on_invalid == "raise":
            raise
        nan = float("nan")
        return PointScores(
            nan,
            nan,
            nan,
            nan,
            nan,
            nan,
            nan,
            nan,
            tuple(FScore(float(t), nan, nan, nan) for t in taus_a),
            percentile,
            _safe_len(pred),
            _safe_len(gt),
            valid=False,
            reason=str(e),
        )
    d1, d2, _, _ = _terms_unordered(p, g)
    return _scores(d1, d2, taus_a, percentile)


def point_metrics_from_terms(
    terms: DirectionalTerms,
    taus: float | Sequence[float] = DEFAULT_TAUS,
    *,
    percentile: float = DEFAULT_HAUSDORFF_PERCENTILE,
) -> PointScores:
    """:func:`point_metrics` from the directional terms of the two clouds (no NN query).

    For callers that need ``d1`` / ``d2`` themselves too (e.g. the confidence curve, which takes
    ``terms.d1``): ``point_metrics_from_terms(directional_terms(pred, gt))`` equals
    ``point_metrics(pred, gt)`` up to the order of summation in the means (~1e-17).

    Parameters
    ----------
    terms : DirectionalTerms
        ``d1`` (N,) and ``d2`` (M,): non-negative squared distances (input units squared).
    taus : float or sequence of float, default (0.01,)
        F-score thresholds, Euclidean distances in the inputs' unit.
    percentile : float, default 95.0
        The robust Hausdorff percentile.

    Returns
    -------
    PointScores
        As :func:`point_metrics`.

    Raises
    ------
    ValueError
        Empty or non-1-D terms, negative or NaN distances, bad thresholds or percentile.
    """
    taus_a = _as_taus(taus, "taus")
    _check_percentile(percentile)
    d1, d2 = (np.asarray(d, dtype=np.float64) for d in (terms.d1, terms.d2))
    for name, d in (("d1", d1), ("d2", d2)):
        if d.ndim != 1 or d.size == 0:
            raise ValueError(f"terms.{name}: expected a non-empty 1-D array, got shape {d.shape}")
        if not (d >= 0).all():  # also catches NaN
            raise ValueError(f"terms.{name}: squared distances must be >= 0 (and not NaN)")
    return _scores(d1, d2, taus_a, percentile)


def _scores(
    d1: NDArray[np.float64], d2: NDArray[np.float64], taus: NDArray[np.float64], percentile: float
) -> PointScores:
    s1, s2 = np.sqrt(d1), np.sqrt(d2)
    h = _hausdorff(s1, s2, percentile)
    return PointScores(
        chamfer_l1=_cd_l1(s1, s2),
        chamfer_l2=float(d1.mean() + d2.mean()),
        d1_mean=float(d1.mean()),
        d2_mean=float(d2.mean()),
        d1_l1_mean=float(s1.mean()),
        d2_l1_mean=float(s2.mean()),
        hausdorff=h.max,
        hausdorff_percentile=h.percentile_value,
        fscores=_fscores(s1, s2, taus),
        percentile=percentile,
        n_pred=len(d1),
        n_gt=len(d2),
    )


# -- helpers on precomputed Euclidean distances ------------------------------------------------
def _cd_l1(s1: NDArray[np.float64], s2: NDArray[np.float64]) -> float:
    return float(0.5 * (s1.mean() + s2.mean()))


def _fscores(
    s1: NDArray[np.float64], s2: NDArray[np.float64], taus: NDArray[np.float64]
) -> tuple[FScore, ...]:
    # Counts of distances strictly below each tau: a comparison per tau for a few taus,
    # one sort + searchsorted (side="left" = strictly below) for many.
    if len(taus) <= 8:
        c1 = [int(np.count_nonzero(s1 < t)) for t in taus]
        c2 = [int(np.count_nonzero(s2 < t)) for t in taus]
    else:
        c1 = list(np.searchsorted(np.sort(s1), taus, side="left"))
        c2 = list(np.searchsorted(np.sort(s2), taus, side="left"))
    out = []
    for t, a, b in zip(taus, c1, c2):
        prec, rec = a / len(s1), b / len(s2)
        f = 2.0 * prec * rec / (prec + rec) if prec + rec > 0 else 0.0
        out.append(FScore(float(t), float(f), float(prec), float(rec)))
    return tuple(out)


def _hausdorff(s1: NDArray[np.float64], s2: NDArray[np.float64], percentile: float) -> Hausdorff:
    hmax = max(float(s1.max()), float(s2.max()))
    hp = max(_percentile(s1, percentile), _percentile(s2, percentile))
    return Hausdorff(hmax, hp, percentile)


def _percentile(s: NDArray[np.float64], q: float) -> float:
    """``np.percentile(s, q)`` (numpy's default "linear" method) of a 1-D array: the same float.

    numpy partitions at four indices (0, -1 and the two neighbours of the virtual index), which
    on 16,384 points takes ~0.24 ms; one partition at the lower neighbour and the minimum above
    it take ~0.02 ms. The virtual index and the interpolation are numpy's, term for term
    (``tests/metrics/test_points.py`` compares them with ``np.percentile``).
    """
    n = len(s)
    v = (n - 1) * (q / 100)
    if v >= n - 1:  # numpy takes the last element for both neighbours
        return float(s.max())
    k = int(np.floor(v))
    part = np.partition(s, k)
    a, b = part[k], part[k + 1 :].min()
    g = v - k
    diff = b - a
    return float(b - diff * (1 - g)) if g >= 0.5 else float(a + diff * g)


def _check_percentile(percentile: float) -> None:
    if not (0.0 <= percentile <= 100.0):
        raise ValueError(f"percentile must be in [0, 100], got {percentile}")


def _safe_len(x: Any) -> int:
    try:
        return len(x)
    except TypeError:
        return 0

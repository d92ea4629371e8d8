"""Point metrics against hand-computed values and a naive O(N^2) implementation."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from scdata.metrics import (
    FScore,
    chamfer_l1,
    chamfer_l2,
    directional_terms,
    fscore,
    hausdorff,
    nn_sq_distances,
    point_metrics,
)


def naive_terms(p: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Independent O(N*M) squared NN distances from the full distance matrix."""
    p = np.asarray(p, dtype=np.float64)
    g = np.asarray(g, dtype=np.float64)
    D = ((p[:, None, :] - g[None, :, :]) ** 2).sum(axis=-1)
    return D.min(axis=1), D.min(axis=0)


def naive_all(p: np.ndarray, g: np.ndarray, taus: list[float]) -> dict[str, float]:
    d1, d2 = naive_terms(p, g)
    s1, s2 = np.sqrt(d1), np.sqrt(d2)
    out = {
        "cd_l1": 0.5 * (s1.mean() + s2.mean()),
        "cd_l2": d1.mean() + d2.mean(),
        "h": max(s1.max(), s2.max()),
        "h95": max(np.percentile(s1, 95), np.percentile(s2, 95)),
    }
    for t in taus:
        pr = float(np.mean(s1 < t))
        rc = float(np.mean(s2 < t))
        out[f"p{t}"], out[f"r{t}"] = pr, rc
        out[f"f{t}"] = 2 * pr * rc / (pr + rc) if pr + rc > 0 else 0.0
    return out


@pytest.fixture
def clouds() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(1234)
    gt = rng.normal(size=(400, 3)) * 0.1
    pred = gt[:300] + rng.normal(scale=0.02, size=(300, 3))
    return pred, gt


# -- hand-computed -----------------------------------------------------------------------------
def test_single_points_3_4_5() -> None:
    pred, gt = np.array([[0.0, 0.0, 0.0]]), np.array([[3.0, 4.0, 0.0]])
    t = directional_terms(pred, gt)
    assert t.d1.tolist() == [25.0] and t.d2.tolist() == [25.0]
    assert chamfer_l1(pred, gt) == 5.0  # 0.5 * (5 + 5): Euclidean, no x1000
    assert chamfer_l2(pred, gt) == 50.0  # 25 + 25: squared, no 0.5
    h = hausdorff(pred, gt)
    assert h.max == 5.0 and h.percentile_value == 5.0


def test_two_vs_one() -> None:
    pred = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    gt = np.array([[0.0, 0.0, 0.0]])
    t = directional_terms(pred, gt)
    np.testing.assert_array_equal(t.d1, [0.0, 1.0])
    np.testing.assert_array_equal(t.d2, [0.0])
    assert chamfer_l1(pred, gt) == 0.25  # 0.5 * (0.5 + 0)
    assert chamfer_l2(pred, gt) == 0.5  # 0.5 + 0
    f = fscore(pred, gt, 0.5)
    assert isinstance(f, FScore)
    assert (f.precision, f.recall) == (0.5, 1.0)
    assert f.fscore == pytest.approx(2 / 3)
    # tau is a strict Euclidean bound: the point at distance exactly 1 is not within 1.
    assert fscore(pred, gt, 1.0).precision == 0.5
    assert fscore(pred, gt, 1.5).precision == 1.0
    h = hausdorff(pred, gt)
    assert h.max == 1.0
    assert h.percentile_value == pytest.approx(0.95)  # linear interpolation of [0, 1]


def test_fscore_uses_euclidean_not_squared_tau() -> None:
    # Distance 0.6: squared 0.36 < 0.5 would count under the known bug; Euclidean 0.6 >= 0.5.
    pred, gt = np.array([[0.6, 0.0, 0.0]]), np.array([[0.0, 0.0, 0.0]])
    f = fscore(pred, gt, 0.5)
    assert (f.precision, f.recall, f.fscore) == (0.0, 0.0, 0.0)


def test_several_taus_at_once() -> None:
    pred = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.0, 0.4, 0.0]])
    gt = np.array([[0.0, 0.0, 0.0]])
    fs = fscore(pred, gt, [0.1, 0.3, 0.5])
    assert isinstance(fs, tuple) and [f.tau for f in fs] == [0.1, 0.3, 0.5]
    assert [f.precision for f in fs] == pytest.approx([1 / 3, 2 / 3, 1.0])
    assert [f.recall for f in fs] == [1.0, 1.0, 1.0]
    many = fscore(pred, gt, np.linspace(0.05, 0.5, 20))  # the sort + searchsorted path
    few = [fscore(pred, gt, float(t)) for t in np.linspace(0.05, 0.5, 20)]
    assert list(many) == few


# -- against the naive implementation ---------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_against_naive_random(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pred = rng.uniform(-1, 1, size=(257, 3))
    gt = rng.uniform(-1, 1, size=(311, 3)) * [1.0, 0.5, 2.0]
    taus = [0.05, 0.1, 0.2]
    d1, d2 = naive_terms(pred, gt)
    t = directional_terms(pred, gt)
    np.testing.assert_allclose(t.d1, d1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(t.d2, d2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(nn_sq_distances(pred, gt), d1, rtol=0, atol=1e-12)
    ref = naive_all(pred, gt, taus)
    s = point_metrics(pred, gt, taus)
    assert s.valid and s.reason == ""
    assert s.chamfer_l1 == pytest.approx(ref["cd_l1"], abs=1e-9)
    assert s.chamfer_l2 == pytest.approx(ref["cd_l2"], abs=1e-9)
    assert s.hausdorff == pytest.approx(ref["h"], abs=1e-9)
    assert s.hausdorff_percentile == pytest.approx(ref["h95"], abs=1e-9)
    for f in s.fscores:
        assert f.precision == pytest.approx(ref[f"p{f.tau}"], abs=1e-9)
        assert f.recall == pytest.approx(ref[f"r{f.tau}"], abs=1e-9)
        assert f.fscore == pytest.approx(ref[f"f{f.tau}"], abs=1e-9)
    assert s.d1_mean == pytest.approx(d1.mean(), abs=1e-9)
    assert s.d2_l1_mean == pytest.approx(np.sqrt(d2).mean(), abs=1e-9)
    assert (s.n_pred, s.n_gt) == (257, 311)


def test_point_metrics_matches_single_functions(clouds: tuple[np.ndarray, np.ndarray]) -> None:
    pred, gt = clouds
    s = point_metrics(pred, gt, taus=(0.01, 0.02), percentile=90.0)
    assert s.chamfer_l1 == chamfer_l1(pred, gt)
    assert s.chamfer_l2 == chamfer_l2(pred, gt)
    assert s.fscores == fscore(pred, gt, [0.01, 0.02])
    h = hausdorff(pred, gt, percentile=90.0)
    assert (s.hausdorff, s.hausdorff_percentile) == (h.max, h.percentile_value)
    row = s.as_dict()
    assert row["fscore@0.01"] == s.fscores[0].fscore
    assert row["hausdorff_p90"] == s.hausdorff_percentile
    assert row["valid"] is True


def test_float32_inputs_are_upcast_exactly() -> None:
    rng = np.random.default_rng(7)
    pred = rng.normal(size=(100, 3)).astype(np.float32)
    gt = rng.normal(size=(120, 3)).astype(np.float32)
    d1, d2 = naive_terms(pred.astype(np.float64), gt.astype(np.float64))
    t = directional_terms(pred, gt)
    assert t.d1.dtype == np.float64
    np.testing.assert_allclose(t.d1, d1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(t.d2, d2, rtol=0, atol=1e-12)


def test_integer_and_duplicate_points() -> None:
    pred = np.array([[0, 0, 0], [0, 0, 0], [2, 0, 0]])
    gt = np.array([[0, 0, 0], [0, 0, 0]])
    assert chamfer_l2(pred, gt) == pytest.approx(4 / 3)


# -- properties -------------------------------------------------------------------------------
_coords = st.floats(-10, 10, allow_nan=False, allow_infinity=False, width=64)
_cloud = st.integers(1, 40).flatmap(lambda n: arrays(np.float64, (n, 3), elements=_coords))


@settings(deadline=None, max_examples=50)
@given(a=_cloud, b=_cloud)
def test_chamfer_nonnegative_and_symmetric(a: np.ndarray, b: np.ndarray) -> None:
    assert chamfer_l1(a, b) >= 0 and chamfer_l2(a, b) >= 0
    assert chamfer_l1(a, b) == chamfer_l1(b, a)
    assert chamfer_l2(a, b) == chamfer_l2(b, a)
    assert hausdorff(a, b).max == hausdorff(b, a).max


@settings(deadline=None, max_examples=50)
@given(a=_cloud)
def test_chamfer_zero_on_identical(a: np.ndarray) -> None:
    assert chamfer_l1(a, a) == 0.0 and chamfer_l2(a, a) == 0.0
    assert hausdorff(a, a).max == 0.0
    assert fscore(a, a, 1e-9).fscore == 1.0


@settings(deadline=None, max_examples=50)
@given(a=_cloud, b=_cloud, taus=st.lists(st.floats(1e-3, 30), min_size=2, max_size=6))
def test_fscore_rises_with_tau(a: np.ndarray, b: np.ndarray, taus: list[float]) -> None:
    fs = fscore(a, b, sorted(taus))
    for lo, hi in itertools.pairwise(fs):
        assert hi.precision >= lo.precision and hi.recall >= lo.recall
        assert hi.fscore >= lo.fscore - 1e-15


# -- bad inputs -------------------------------------------------------------------------------
GOOD = np.zeros((4, 3))


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        (np.array([[0.0, np.nan, 0.0]]), "pred: 1 of 1 points have NaN or inf"),
        (np.array([[0.0, 0.0, np.inf], [0, 0, 0]]), "pred: 1 of 2 points have NaN or inf"),
        (np.zeros((0, 3)), "pred: the point cloud is empty"),
        (np.zeros((5, 2)), r"pred: points must have shape \(N, 3\)"),
        (np.zeros(3), r"pred: points must have shape \(N, 3\)"),
        (np.zeros((5, 3), dtype=bool), "pred: expected real numeric coordinates"),
        (np.zeros((5, 3), dtype=complex), "pred: expected real numeric coordinates"),
        (np.array([["a", "b", "c"]]), "pred: expected real numeric coordinates"),
    ],
)
def test_bad_pred_raises_naming_argument(bad: np.ndarray, match: str) -> None:
    for f in (chamfer_l1, chamfer_l2, directional_terms, hausdorff, point_metrics):
        with pytest.raises(ValueError, match=match):
            f(bad, GOOD)  # type: ignore[operator]
    with pytest.raises(ValueError, match=match.replace("pred", "gt")):
        chamfer_l1(GOOD, bad)


def test_point_metrics_nan_mode() -> None:
    s = point_metrics(np.zeros((0, 3)), GOOD, taus=(0.01, 0.02), on_invalid="nan")
    assert not s.valid and "pred: the point cloud is empty" in s.reason
    assert np.isnan(s.chamfer_l1) and np.isnan(s.chamfer_l2) and np.isnan(s.hausdorff)
    assert [f.tau for f in s.fscores] == [0.01, 0.02]
    assert all(np.isnan(f.fscore) for f in s.fscores)
    s = point_metrics(GOOD, np.full((3, 3), np.nan), on_invalid="nan")
    assert not s.valid and s.reason.startswith("gt:") and s.as_dict()["valid"] is False
    # parameters are never silently NaN-ed
    with pytest.raises(ValueError, match="taus"):
        point_metrics(GOOD, GOOD, taus=(-1.0,), on_invalid="nan")
    with pytest.raises(ValueError, match="on_invalid"):
        point_metrics(GOOD, GOOD, on_invalid="zero")  # type: ignore[arg-type]


@pytest.mark.parametrize("tau", [0.0, -0.1, float("nan"), float("inf"), []])
def test_bad_tau(tau: object) -> None:
    with pytest.raises(ValueError, match="tau"):
        fscore(GOOD, GOOD, tau)  # type: ignore[call-overload]


def test_bad_percentile() -> None:
    with pytest.raises(ValueError, match="percentile"):
        hausdorff(GOOD, GOOD, percentile=101)


def test_hausdorff_percentile_equals_numpy_percentile() -> None:
    from scdata.metrics.points import _percentile

    rng = np.random.default_rng(11)
    qs = [0.0, 0.1, 5.0, 25.0, 50.0, 90.0, 95.0, 99.9, 100.0, 33.3, 66.7, 95]
    arrays = [rng.random(n) for n in (1, 2, 3, 7, 20, 101, 16384)]
    arrays += [rng.integers(0, 4, size=50).astype(float), np.zeros(9), np.sqrt(rng.random(1000))]
    for a in arrays:
        for q in qs + list(rng.uniform(0, 100, size=20)):
            assert _percentile(a, q) == float(np.percentile(a, q)), (len(a), q)

"""Precision-vs-confidence curves, calibration (ECE) and the confidence plots."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from scdata.metrics import Calibration, calibration, precision_confidence_curve
from scdata.report.plots import save_confidence_plots

GT = np.zeros((1, 3))
PTS = np.array([[0.0, 0, 0], [0.05, 0, 0], [0.2, 0, 0], [0.3, 0, 0]])  # hits at tau 0.1: T T F F
CONF = np.array([0.9, 0.8, 0.1, 0.5])


def test_curve_hand_computed() -> None:
    c = precision_confidence_curve(PTS, CONF, GT, tau=0.1)
    np.testing.assert_array_equal(c.thresholds, [0.1, 0.5, 0.8, 0.9])
    np.testing.assert_array_equal(c.n_kept, [4, 3, 2, 1])
    np.testing.assert_allclose(c.precision, [0.5, 2 / 3, 1.0, 1.0])
    np.testing.assert_allclose(c.fraction_kept, [1.0, 0.75, 0.5, 0.25])
    assert c.precision_all == 0.5 and c.tau == 0.1
    # trapezoid over fraction kept 0.25 .. 1, divided by the span 0.75
    expected = (0.25 * (1 + 1) / 2 + 0.25 * (1 + 2 / 3) / 2 + 0.25 * (2 / 3 + 0.5) / 2) / 0.75
    assert c.area == pytest.approx(expected)


def test_curve_explicit_thresholds() -> None:
    c = precision_confidence_curve(PTS, CONF, GT, tau=0.1, thresholds=[0.95, 0.0, 0.85])
    np.testing.assert_array_equal(c.thresholds, [0.0, 0.85, 0.95])
    np.testing.assert_array_equal(c.n_kept, [4, 1, 0])
    assert c.precision[0] == 0.5 and c.precision[1] == 1.0 and np.isnan(c.precision[2])
    assert c.area == pytest.approx(0.75)  # (0.25 .. 1, precision 1 -> 0.5) / 0.75


def test_flat_curve_area_equals_precision() -> None:
    pts = np.array([[0.0, 0, 0], [1.0, 0, 0]] * 3)
    conf = np.array([0.1, 0.1, 0.2, 0.2, 0.3, 0.3])
    c = precision_confidence_curve(pts, conf, GT, tau=0.5)
    assert c.area == pytest.approx(0.5) == c.precision_all


def test_curve_against_naive_random() -> None:
    rng = np.random.default_rng(0)
    gt = rng.uniform(-1, 1, size=(300, 3))
    pts = rng.uniform(-1.2, 1.2, size=(200, 3))
    conf = rng.uniform(size=200).round(2)  # ties
    tau = 0.15
    d = np.sqrt(((pts[:, None] - gt[None]) ** 2).sum(-1).min(1))
    c = precision_confidence_curve(pts, conf, gt, tau)
    for t, pr, k in zip(c.thresholds, c.precision, c.n_kept):
        kept = conf >= t
        assert k == kept.sum()
        assert pr == pytest.approx(np.mean(d[kept] < tau), abs=1e-12)


def test_curve_bad_inputs() -> None:
    with pytest.raises(ValueError, match="confidence: expected shape"):
        precision_confidence_curve(PTS, CONF[:3], GT, 0.1)
    with pytest.raises(ValueError, match="confidence: contains NaN"):
        precision_confidence_curve(PTS, np.r_[CONF[:3], np.nan], GT, 0.1)
    with pytest.raises(ValueError, match="tau"):
        precision_confidence_curve(PTS, CONF, GT, 0.0)
    with pytest.raises(ValueError, match="points: the point cloud is empty"):
        precision_confidence_curve(np.zeros((0, 3)), np.zeros(0), GT, 0.1)


def naive_ece(p: np.ndarray, o: np.ndarray, n_bins: int) -> float:
    total = 0.0
    for i in range(n_bins):
        lo, hi = i / n_bins, (i + 1) / n_bins
        m = (p >= lo) & ((p < hi) if i < n_bins - 1 else (p <= hi))
        if m.any():
            total += m.sum() / len(p) * abs(p[m].mean() - o[m].mean())
    return total


def test_calibration_hand_computed() -> None:
    p = np.array([0.05, 0.15, 0.15, 0.95, 1.0])
    o = np.array([False, True, False, True, True])
    c = calibration(p, o, n_bins=10)
    assert c.n == 5 and c.count.tolist() == [1, 2, 0, 0, 0, 0, 0, 0, 0, 2]
    np.testing.assert_allclose(c.mean_predicted[[0, 1, 9]], [0.05, 0.15, 0.975])
    np.testing.assert_allclose(c.observed_frequency[[0, 1, 9]], [0.0, 0.5, 1.0])
    assert np.isnan(c.mean_predicted[2]) and np.isnan(c.observed_frequency[2])
    assert c.ece == pytest.approx((0.05 + 2 * 0.35 + 2 * 0.025) / 5)


def test_calibration_perfect_and_naive() -> None:
    rng = np.random.default_rng(1)
    p = rng.uniform(size=(40, 40, 40))
    o = rng.uniform(size=p.shape) < p  # calibrated by construction
    c = calibration(p, o, n_bins=15)
    assert c.ece < 0.01
    away = np.abs(p * 15 - np.round(p * 15)) > 1e-9  # bin edges are a convention choice
    pa, oa = p[away], o[away].astype(float)
    assert calibration(pa, oa > 0.5, 15).ece == pytest.approx(naive_ece(pa, oa, 15), abs=1e-12)
    assert calibration(np.ones(8), np.zeros(8, bool)).ece == 1.0


def test_calibration_combine_is_pooled() -> None:
    rng = np.random.default_rng(2)
    ps = [rng.uniform(size=(5, 5, 5)) for _ in range(3)]
    os_ = [rng.uniform(size=(5, 5, 5)) < 0.4 for _ in range(3)]
    pooled = calibration(np.concatenate(ps), np.concatenate(os_))
    combined = Calibration.combine(calibration(p, o) for p, o in zip(ps, os_))
    np.testing.assert_array_equal(combined.count, pooled.count)
    np.testing.assert_allclose(combined.sum_predicted, pooled.sum_predicted)
    assert combined.ece == pytest.approx(pooled.ece)
    with pytest.raises(ValueError, match="different bins"):
        Calibration.combine([calibration(ps[0], os_[0], 5), calibration(ps[1], os_[1], 10)])


def test_calibration_bad_inputs() -> None:
    o = np.zeros((2, 2, 2), bool)
    with pytest.raises(ValueError, match="probabilities must lie in"):
        calibration(np.full((2, 2, 2), 2.0), o)
    with pytest.raises(ValueError, match="expected a floating array"):
        calibration(o, o)
    with pytest.raises(ValueError, match="shapes differ"):
        calibration(np.zeros((2, 2, 3)), o)
    with pytest.raises(ValueError, match="n_bins"):
        calibration(np.zeros((2, 2, 2)), o, n_bins=0)


def test_save_plots(tmp_path: Path) -> None:
    had_pyplot = "matplotlib.pyplot" in sys.modules
    cal = calibration(np.linspace(0, 1, 50), np.linspace(0, 1, 50) > 0.4)
    curve = precision_confidence_curve(PTS, CONF, GT, tau=0.1)
    out = save_confidence_plots(
        tmp_path / "sub" / "conf.png", calibration=cal, curve=curve, title="t"
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    one = save_confidence_plots(tmp_path / "cal.png", calibration=cal)
    assert one.stat().st_size > 1000
    assert ("matplotlib.pyplot" in sys.modules) == had_pyplot  # no pyplot state touched
    with pytest.raises(ValueError, match="pass calibration"):
        save_confidence_plots(tmp_path / "x.png")

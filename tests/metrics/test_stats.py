"""Summaries, bootstrap intervals and paired comparisons."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import wilcoxon

import scdata.metrics.stats as stats_mod
from scdata.metrics import bootstrap_ci, paired_compare, summarize


def naive_bootstrap(
    v: np.ndarray, n_boot: int, confidence: float, seed: int
) -> tuple[float, float]:
    """One resample at a time (the same random stream as the vectorised version)."""
    rng = np.random.default_rng(seed)
    means = [v[rng.integers(0, len(v), size=len(v))].mean() for _ in range(n_boot)]
    a = (1 - confidence) / 2
    lo, hi = np.quantile(means, [a, 1 - a])
    return float(lo), float(hi)


def test_summary_hand_values() -> None:
    s = summarize([1.0, 2.0, 3.0, 10.0, np.nan], n_boot=200, seed=1)
    assert (s.mean, s.median, s.n, s.n_nan) == (4.0, 2.5, 4, 1)
    assert s.std == pytest.approx(np.std([1, 2, 3, 10], ddof=1))
    assert 1.0 <= s.ci_low <= s.mean <= s.ci_high <= 10.0
    d = s.as_dict()
    assert d["n_nan"] == 1 and d["n_boot"] == 200 and d["seed"] == 1


def test_summary_degenerate() -> None:
    s = summarize([np.nan, np.nan])
    assert s.n == 0 and s.n_nan == 2
    assert all(np.isnan(x) for x in (s.mean, s.median, s.std, s.ci_low, s.ci_high))
    s = summarize([0.5])
    assert (s.mean, s.ci_low, s.ci_high) == (0.5, 0.5, 0.5) and np.isnan(s.std)


def test_inf_and_bad_args_raise() -> None:
    with pytest.raises(ValueError, match="inf"):
        summarize([1.0, np.inf])
    with pytest.raises(ValueError, match="n_boot"):
        bootstrap_ci([1.0], n_boot=0)
    with pytest.raises(ValueError, match="confidence"):
        bootstrap_ci([1.0], confidence=1.0)
    with pytest.raises(ValueError, match="numeric"):
        summarize(["a", "b"])


def test_bootstrap_matches_naive_loop_and_is_seeded() -> None:
    v = np.random.default_rng(0).normal(size=257)
    ci = bootstrap_ci(v, n_boot=300, seed=42)
    assert ci == pytest.approx(naive_bootstrap(v, 300, 0.95, 42), abs=1e-12)
    assert bootstrap_ci(v, n_boot=300, seed=42) == ci
    assert bootstrap_ci(v, n_boot=300, seed=43) != ci
    # NaNs are excluded before resampling
    assert bootstrap_ci(np.r_[v, np.nan], n_boot=300, seed=42) == ci


def test_bootstrap_chunking_does_not_change_result(monkeypatch: pytest.MonkeyPatch) -> None:
    v = np.random.default_rng(1).uniform(size=500)
    full = bootstrap_ci(v, n_boot=100, seed=3)
    monkeypatch.setattr(stats_mod, "_BOOT_CHUNK_ELEMENTS", 1234)  # forces 1-2 resamples a chunk
    assert bootstrap_ci(v, n_boot=100, seed=3) == pytest.approx(full, abs=1e-12)


def test_bootstrap_coverage_of_normal_mean() -> None:
    # 95% interval of the mean of N(0, 1) samples of size 400: half-width ~ 1.96 / 20.
    v = np.random.default_rng(2).normal(size=400)
    lo, hi = bootstrap_ci(v, n_boot=2000, seed=0)
    assert lo < v.mean() < hi
    assert (hi - lo) / 2 == pytest.approx(1.96 * v.std(ddof=1) / 20, rel=0.15)


def test_paired_on_mappings() -> None:
    a = {"x/0_0_0": 0.5, "x/0_0_1": 0.7, "y/1_1_1": 0.9, "only_a": 0.1, "nan": np.nan}
    b = {"x/0_0_0": 0.4, "x/0_0_1": 0.7, "y/1_1_1": 0.6, "only_b": 0.2, "nan": 0.3}
    c = paired_compare(a, b, n_boot=200)
    assert (c.n, c.n_nonzero, c.n_nan_pairs, c.n_only_a, c.n_only_b) == (3, 2, 1, 1, 1)
    assert c.mean_diff == pytest.approx((0.1 + 0.0 + 0.3) / 3)
    assert c.median_diff == pytest.approx(0.1)
    assert c.mean_a == pytest.approx(0.7) and c.mean_b == pytest.approx(1.7 / 3)
    assert c.as_dict()["n"] == 3


def test_paired_arrays_against_scipy() -> None:
    rng = np.random.default_rng(4)
    a = rng.uniform(size=120)
    b = a - 0.02 + rng.normal(scale=0.05, size=120)
    c = paired_compare(a, b, n_boot=500, seed=9)
    ref = wilcoxon(a - b)
    assert c.wilcoxon_p == pytest.approx(float(ref.pvalue), rel=1e-12)
    assert c.wilcoxon_statistic == pytest.approx(float(ref.statistic))
    assert (c.ci_low, c.ci_high) == pytest.approx(naive_bootstrap(a - b, 500, 0.95, 9), abs=1e-12)
    assert c.ci_low < c.mean_diff < c.ci_high
    # swapping A and B negates the difference, keeps the p-value
    r = paired_compare(b, a, n_boot=500, seed=9)
    assert r.mean_diff == pytest.approx(-c.mean_diff) and r.wilcoxon_p == pytest.approx(
        c.wilcoxon_p
    )


def test_paired_no_difference_and_errors() -> None:
    c = paired_compare([0.1, 0.2], [0.1, 0.2])
    assert c.n == 2 and c.n_nonzero == 0 and np.isnan(c.wilcoxon_p)
    assert c.mean_diff == 0.0 and (c.ci_low, c.ci_high) == (0.0, 0.0)
    with pytest.raises(ValueError, match="equal length"):
        paired_compare([1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match="two mappings"):
        paired_compare({"a": 1.0}, [1.0])
    empty = paired_compare({"a": 1.0}, {"b": 1.0})
    assert empty.n == 0 and np.isnan(empty.mean_diff) and np.isnan(empty.ci_low)

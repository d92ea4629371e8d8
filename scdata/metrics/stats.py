"""Statistics for per-sample scores: summaries with bootstrap intervals, paired comparisons.

NaN handling (explicit, everywhere in this module):

* A NaN score is a sample that could not be scored (e.g. an empty union in Jaccard). It is
  **excluded** from every statistic and **counted** (``n_nan``); it is never replaced by 0.
* ``+inf`` / ``-inf`` are not valid scores: they raise ``ValueError``.
* In a paired comparison, a pair is used only when both scores are finite; pairs with a NaN on
  either side are counted in ``n_nan_pairs``, samples present on one side only in
  ``n_only_a`` / ``n_only_b``.

The bootstrap is the percentile bootstrap of the mean, seeded (``numpy.random.default_rng``),
vectorised over resamples in memory-bounded chunks, so a given ``(values, n_boot, seed)`` always
gives the same interval.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from scdata.docstrings import fill_doc

DEFAULT_N_BOOT = 1000
DEFAULT_CONFIDENCE = 0.95
DEFAULT_SEED = 0
#: Resample indices held in memory at once (n_boot chunk x n): ~32 MB of int64.
_BOOT_CHUNK_ELEMENTS = 4_000_000


def _as_values(values: ArrayLike, name: str) -> NDArray[np.float64]:
    try:
        v = np.asarray(values, dtype=np.float64).ravel()
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: expected numeric scores ({e})") from None
    if np.isinf(v).any():
        raise ValueError(f"{name}: scores contain +/-inf ({int(np.isinf(v).sum())} values)")
    return v


def _check_boot(n_boot: int, confidence: float) -> None:
    if int(n_boot) < 1:
        raise ValueError(f"n_boot must be >= 1, got {n_boot}")
    if not (0.0 < confidence < 1.0):
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")


@fill_doc
def bootstrap_ci(
    values: ArrayLike,
    *,
    n_boot: int = DEFAULT_N_BOOT,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = DEFAULT_SEED,
) -> tuple[float, float]:
    """Percentile-bootstrap confidence interval of the mean of the finite ``values``.

    NaNs are excluded first. No finite value gives ``(nan, nan)``; one value gives ``(v, v)``.

    Parameters
    ----------
    values : array_like, shape (n,)
        Per-sample scores (NaN allowed and dropped; inf refused), any unit.
    %(bootstrap)s

    Returns
    -------
    tuple of (float, float)
        ``(low, high)``, in the scores' unit.

    Raises
    ------
    ValueError
        Infinite scores or bad bootstrap parameters.

    Examples
    --------
    >>> bootstrap_ci([0.5, np.nan])
    (0.5, 0.5)
    """
    _check_boot(n_boot, confidence)
    v = _as_values(values, "values")
    v = v[~np.isnan(v)]
    return _bootstrap(v, int(n_boot), confidence, seed)


def _bootstrap(
    v: NDArray[np.float64], n_boot: int, confidence: float, seed: int
) -> tuple[float, float]:
    n = len(v)
    if n == 0:
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    means = np.empty(n_boot, dtype=np.float64)
    chunk = max(1, _BOOT_CHUNK_ELEMENTS // n)
    for start in range(0, n_boot, chunk):
        stop = min(n_boot, start + chunk)
        idx = rng.integers(0, n, size=(stop - start, n))
        means[start:stop] = v[idx].mean(axis=1)
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(means, [alpha, 1.0 - alpha])
    return (float(lo), float(hi))


def _interval_fields(
    v: NDArray[np.float64], n_boot: int, confidence: float, seed: int
) -> dict[str, Any]:
    """The bootstrap interval of ``mean(v)`` and how it was drawn, as the result fields.

    ``ci_low``, ``ci_high``, ``confidence``, ``n_boot`` and ``seed``: the fields that
    :class:`Summary` and :class:`PairedComparison` share.
    """
    lo, hi = _bootstrap(v, int(n_boot), confidence, seed)
    return {
        "ci_low": lo,
        "ci_high": hi,
        "confidence": confidence,
        "n_boot": int(n_boot),
        "seed": seed,
    }


@dataclass(frozen=True)
class Summary:
    """Summary of one score over samples; NaN scores excluded and counted in ``n_nan``.

    ``n`` = number of finite scores used; ``std`` is the sample standard deviation (ddof=1,
    NaN when ``n < 2``); ``ci_low`` / ``ci_high`` the bootstrap interval of the mean.
    """

    mean: float
    median: float
    std: float
    n: int
    n_nan: int
    ci_low: float
    ci_high: float
    confidence: float = DEFAULT_CONFIDENCE
    n_boot: int = DEFAULT_N_BOOT
    seed: int = DEFAULT_SEED

    def as_dict(self) -> dict[str, float | int]:
        """The fields as a flat dict (a summary's JSON record)."""
        return {
            "mean": self.mean,
            "median": self.median,
            "std": self.std,
            "n": self.n,
            "n_nan": self.n_nan,
            "ci_low": self.ci_low,
            "ci_high": self.ci_high,
            "confidence": self.confidence,
            "n_boot": self.n_boot,
            "seed": self.seed,
        }


@fill_doc
def summarize(
    values: ArrayLike,
    *,
    n_boot: int = DEFAULT_N_BOOT,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = DEFAULT_SEED,
) -> Summary:
    """Mean, median, std (ddof=1), counts and bootstrap CI of the mean of per-sample scores.

    Parameters
    ----------
    values : array_like, shape (n,)
        Per-sample scores (NaN: excluded and counted), any unit.
    %(bootstrap)s

    Returns
    -------
    Summary
        ``mean``, ``median``, ``std``, ``ci_low``, ``ci_high`` (the scores' unit), ``n``,
        ``n_nan``.

    Examples
    --------
    >>> s = summarize([1.0, 2.0, 3.0, np.nan])
    >>> s.mean, s.median, s.std, s.n, s.n_nan
    (2.0, 2.0, 1.0, 3, 1)
    """
    _check_boot(n_boot, confidence)
    v = _as_values(values, "values")
    nan = np.isnan(v)
    f = v[~nan]
    n = len(f)
    return Summary(
        mean=float(f.mean()) if n else float("nan"),
        median=float(np.median(f)) if n else float("nan"),
        std=float(f.std(ddof=1)) if n >= 2 else float("nan"),
        n=n,
        n_nan=int(nan.sum()),
        **_interval_fields(f, n_boot, confidence, seed),
    )


@dataclass(frozen=True)
class PairedComparison:
    """A vs B on the samples both scored: differences ``a - b``.

    ``n`` pairs were used (both finite). ``mean_diff`` / ``median_diff`` and the bootstrap CI
    of the mean difference; ``wilcoxon_p`` is the two-sided Wilcoxon signed-rank p-value
    (``scipy.stats.wilcoxon``, ``zero_method="wilcox"``: zero differences are dropped); it is
    NaN when no pair differs (``n_nonzero == 0``), where the test is undefined.
    """

    n: int
    n_nonzero: int
    n_nan_pairs: int
    n_only_a: int
    n_only_b: int
    mean_a: float
    mean_b: float
    mean_diff: float
    median_diff: float
    ci_low: float
    ci_high: float
    wilcoxon_statistic: float
    wilcoxon_p: float
    confidence: float = DEFAULT_CONFIDENCE
    n_boot: int = DEFAULT_N_BOOT
    seed: int = DEFAULT_SEED

    def as_dict(self) -> dict[str, float | int]:
        """The fields as a flat dict."""
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@fill_doc
def paired_compare(
    a: Mapping[str, float] | ArrayLike,
    b: Mapping[str, float] | ArrayLike,
    *,
    n_boot: int = DEFAULT_N_BOOT,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = DEFAULT_SEED,
) -> PairedComparison:
    """Paired comparison of two score sets (differences ``a - b``).

    ``a`` and ``b`` are either two mappings ``sample id -> score`` (paired on their common ids;
    ids on one side only are counted, not used) or two equal-length arrays already aligned
    sample by sample. Pairs with a NaN on either side are dropped and counted.

    Parameters
    ----------
    a, b : mapping of str to float, or array_like of shape (n,)
        The two score sets (one unit), both mappings or both arrays.
    %(bootstrap)s

    Returns
    -------
    PairedComparison
        ``n`` pairs used, ``mean_diff``, ``median_diff``, the bootstrap CI of the mean
        difference, ``wilcoxon_p`` and the counts of pairs dropped or unmatched.

    Raises
    ------
    ValueError
        A mapping against an array, arrays of different lengths, infinite scores.
    """
    _check_boot(n_boot, confidence)
    n_only_a = n_only_b = 0
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        common = sorted(set(a) & set(b))
        n_only_a, n_only_b = len(a) - len(common), len(b) - len(common)
        va = _as_values([a[k] for k in common], "a")
        vb = _as_values([b[k] for k in common], "b")
    elif isinstance(a, Mapping) or isinstance(b, Mapping):
        raise ValueError("paired_compare: pass two mappings (sample id -> score) or two arrays")
    else:
        va, vb = _as_values(a, "a"), _as_values(b, "b")
        if va.shape != vb.shape:
            raise ValueError(
                f"paired_compare: aligned arrays must have equal length, got {len(va)} and {len(vb)}"
            )
    ok = ~(np.isnan(va) | np.isnan(vb))
    va, vb = va[ok], vb[ok]
    d = va - vb
    n = len(d)
    n_nonzero = int(np.count_nonzero(d))
    stat, p = _wilcoxon(d) if n_nonzero > 0 else (float("nan"), float("nan"))
    nan = float("nan")
    return PairedComparison(
        n=n,
        n_nonzero=n_nonzero,
        n_nan_pairs=int((~ok).sum()),
        n_only_a=n_only_a,
        n_only_b=n_only_b,
        mean_a=float(va.mean()) if n else nan,
        mean_b=float(vb.mean()) if n else nan,
        mean_diff=float(d.mean()) if n else nan,
        median_diff=float(np.median(d)) if n else nan,
        wilcoxon_statistic=stat,
        wilcoxon_p=p,
        **_interval_fields(d, n_boot, confidence, seed),
    )


def _wilcoxon(d: NDArray[np.float64]) -> tuple[float, float]:
    from scipy.stats import wilcoxon

    with warnings.catch_warnings():
        # scipy warns about ties / small samples when it switches to the normal approximation.
        warnings.simplefilter("ignore", category=UserWarning)
        res: Any = wilcoxon(d, zero_method="wilcox", alternative="two-sided")
    return float(res.statistic), float(res.pvalue)

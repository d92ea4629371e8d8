"""The compiled both-direction NN query (scdata.metrics.nn) against pykdtree and brute force."""

from __future__ import annotations

import os

import numpy as np
import pytest

from scdata.metrics import nn, point_metrics


def brute(q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Independent O(N*M) squared NN distances, in chunks of the query."""
    out = np.empty(len(q))
    for i in range(0, len(q), 512):
        d = q[i : i + 512, None, :] - r[None, :, :]
        out[i : i + 512] = (d * d).sum(axis=-1).min(axis=1)
    return out


def unsorted(d: np.ndarray, order: np.ndarray) -> np.ndarray:
    out = np.empty_like(d)
    out[order] = d
    return out


def surface(rng: np.random.Generator, n: int, axes: np.ndarray) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True) * axes


def cases() -> list[tuple[str, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(16)
    axes = np.array([0.3, 0.4, 0.2])
    gt = surface(rng, 5000, axes)
    out: list[tuple[str, np.ndarray, np.ndarray]] = [
        ("surfaces", surface(rng, 4000, axes * 1.03) + rng.normal(scale=0.005, size=(4000, 3)), gt),
        (
            "uniform",
            rng.uniform(-1, 1, size=(700, 3)),
            rng.uniform(-1, 1, size=(900, 3)) * [1, 0.5, 2],
        ),
        ("one vs many", rng.normal(size=(1, 3)), gt),
        ("many vs one", gt, rng.normal(size=(1, 3))),
        ("tiny", rng.normal(size=(3, 3)), rng.normal(size=(2, 3))),
    ]
    # far outliers: the rest of the cloud shares a few Morton codes (coordinate-mode splits)
    far = gt.copy()
    far[:3] = [[1e6, 0, 0], [-1e6, 3, 0], [0, 0, 1e5]]
    out.append(("far outliers", surface(rng, 3000, axes), far))
    # duplicates and a tight cluster finer than the 1024^3 grid (identical codes)
    dup = np.repeat(rng.normal(size=(40, 3)), 30, axis=0)
    clus = np.concatenate([rng.normal(scale=1e-9, size=(500, 3)), [[1.0, 1.0, 1.0]]])
    out.append(("duplicates", dup, rng.normal(size=(600, 3))))
    out.append(("sub-grid cluster", clus, clus[::-1] + 1e-10))
    out.append(("all equal", np.zeros((100, 3)), np.ones((50, 3))))
    # a collapsed prediction (one leaf of equal points, answered and scanned for one point)
    out.append(("collapsed pred", np.zeros((700, 3)), gt))
    half = np.concatenate([np.full((400, 3), 0.05), surface(rng, 400, axes)])
    out.append(("half collapsed", half, gt[:900]))
    # a grid: many exact ties between candidates
    g = np.stack(np.meshgrid(*[np.arange(12.0)] * 3, indexing="ij"), -1).reshape(-1, 3)
    out.append(("lattice ties", g + 0.5, g))
    return out


@pytest.mark.parametrize("name,p,g", cases(), ids=[c[0] for c in cases()])
def test_both_directions_equal_pykdtree_and_brute_force(
    name: str, p: np.ndarray, g: np.ndarray
) -> None:
    p, g = np.ascontiguousarray(p, dtype=np.float64), np.ascontiguousarray(g, dtype=np.float64)
    d1, d2, op, og = nn.both_directions(p, g)
    assert sorted(op.tolist()) == list(range(len(p))) and sorted(og.tolist()) == list(range(len(g)))
    e1, e2, oq, oh = nn.pykdtree_both_directions(p, g)
    # the same float64 sums of squares: equal, not just close (1e-12 is the contract)
    np.testing.assert_allclose(unsorted(d1, op), unsorted(e1, oq), rtol=0, atol=1e-12)
    np.testing.assert_allclose(unsorted(d2, og), unsorted(e2, oh), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(unsorted(d1, op), unsorted(e1, oq))
    np.testing.assert_array_equal(unsorted(d2, og), unsorted(e2, oh))
    np.testing.assert_array_equal(nn.nn_sq(p, g), unsorted(e1, oq))
    if len(p) * len(g) <= 3e7:
        np.testing.assert_allclose(unsorted(d1, op), brute(p, g), rtol=0, atol=1e-12)
        np.testing.assert_allclose(unsorted(d2, og), brute(g, p), rtol=0, atol=1e-12)


def test_point_metrics_equal_the_pykdtree_path(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(7)
    axes = rng.uniform(0.2, 0.5, size=3)
    gt = surface(rng, 16384, axes)
    pred = surface(rng, 16384, axes) * 1.02 + rng.normal(scale=0.005, size=(16384, 3))
    new = point_metrics(pred, gt, taus=(0.005, 0.01, 0.02))
    monkeypatch.setattr(nn, "both_directions", nn.pykdtree_both_directions)
    old = point_metrics(pred, gt, taus=(0.005, 0.01, 0.02))
    a, b = new.as_dict(), old.as_dict()
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], float):
            assert abs(float(a[k]) - float(b[k])) <= 1e-12, k  # only the summation order differs
        else:
            assert a[k] == b[k], k


def test_the_compiled_path_runs_where_numba_does() -> None:
    # otherwise the comparisons above compare pykdtree with itself
    numba = pytest.importorskip("numba")
    assert numba is not None
    assert nn.backend() == ("pykdtree" if os.environ.get("SCDATA_NO_NUMBA") else "numba")


def test_point_metrics_from_terms_and_the_confidence_curve_reuse_d1() -> None:
    from scdata.metrics import (
        directional_terms,
        point_metrics_from_terms,
        precision_confidence_curve,
    )

    rng = np.random.default_rng(3)
    gt = surface(rng, 3000, np.array([0.3, 0.2, 0.25]))
    pred = gt[:2500] * 1.01 + rng.normal(scale=0.004, size=(2500, 3))
    conf = rng.uniform(size=len(pred))
    t = directional_terms(pred, gt)
    a = point_metrics_from_terms(t, (0.005, 0.01), percentile=90.0).as_dict()
    b = point_metrics(pred, gt, (0.005, 0.01), percentile=90.0).as_dict()
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], float):
            assert abs(float(a[k]) - float(b[k])) <= 1e-12, k
        else:
            assert a[k] == b[k], k
    c1 = precision_confidence_curve(pred, conf, gt, 0.01, d1=t.d1)
    c2 = precision_confidence_curve(pred, conf, gt, 0.01)
    np.testing.assert_array_equal(c1.precision, c2.precision)
    assert c1.area == c2.area and c1.precision_all == c2.precision_all
    with pytest.raises(ValueError, match="d1: expected shape"):
        precision_confidence_curve(pred, conf, gt, 0.01, d1=t.d1[:-1])
    with pytest.raises(ValueError, match=r"terms\.d2"):
        point_metrics_from_terms(type(t)(t.d1, np.array([np.nan])))


def test_without_numba_the_pykdtree_path_gives_the_same_numbers(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    rng = np.random.default_rng(5)
    p, g = rng.normal(size=(500, 3)), rng.normal(size=(600, 3))
    d1, d2, op, og = nn.both_directions(p, g)
    one = nn.nn_sq(p, g)
    monkeypatch.setattr(nn, "_JIT", {})  # what _compile() leaves when numba cannot be imported
    assert nn.backend() == "pykdtree"
    e1, e2, oq, oh = nn.both_directions(p, g)
    np.testing.assert_array_equal(unsorted(d1, op), unsorted(e1, oq))
    np.testing.assert_array_equal(unsorted(d2, og), unsorted(e2, oh))
    np.testing.assert_array_equal(nn.nn_sq(p, g), one)

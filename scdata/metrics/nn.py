"""Exact nearest-neighbour squared distances between two point clouds, both directions at once.

The scoring hot spot: chamfer, F-score and Hausdorff all come from ``d1`` (each predicted point
to its nearest ground-truth point) and ``d2`` (the reverse), two all-nearest-neighbour queries
of ~16k points. pykdtree answers one query point at a time (a root-to-leaf descent, then
backtracking, ~350 ns a point); this module instead answers a *leaf of query points at once*:

1. **Tree** (one per cloud): the points are sorted along a Morton (Z-order) curve of a
   1024^3 grid over their bounding cube (radix sort, no comparisons), and the tree's nodes are
   the curve's octree cells, halved along x, y, z in turn (a binary search a node, no data
   movement), down to at most ``leafsize`` points. Every node keeps the *exact* bounding box of
   its points; the grid only shapes the tree and never decides a distance. Points closer than
   the grid's resolution (identical codes) are ordered along their widest coordinate instead.
2. **Query**: for each leaf of the query cloud's tree (up to 24 points, a compact patch),
   one depth-first walk of the reference tree, nearer child first, prunes every node
   whose box is farther from the leaf's box than the largest distance found so far for the
   group; each reference leaf reached is compared with all the group's points in a loop over a
   fixed-width block (SIMD across the group).

Both trees serve twice (reference in one direction, query groups in the other), so a pair of
clouds costs two builds and two walks, in one compiled call. The result is exact, not
approximate: every squared distance is ``dx*dx + dy*dy + dz*dz`` in float64 (no fused
multiply-add: numba's default, as pykdtree), and a node is skipped only when its box proves
no point in it can be closer (the box distance is the same sum over per-axis gaps that are
never larger than a point's, and rounding is monotone, so it never exceeds a computed point
distance), so each value equals pykdtree's (``tests/metrics/test_nn.py`` compares them). A
leaf of equal points (a collapsed prediction) is scanned, and answered, for its first point.

Hand-written because no library does this batched, both-direction query (pykdtree, scipy's
cKDTree, Open3D's nanoflann-based KD-tree all query point by point);
``benchmarks/bench_metrics.py`` measures it against pykdtree and Open3D in one run (scipy's
cKDTree measured 2-3x slower than pykdtree: docs/PERFORMANCE.md). numba is a dependency; without it (or with ``SCDATA_NO_NUMBA=1``)
:func:`both_directions` falls back to pykdtree, which gives the same numbers; :func:`backend`
says which runs. The compiled code is single-threaded (parallelism is across samples, one
process a core) and cached next to this module where that folder is writable.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from scdata.docstrings import fill_doc

#: Leaf size of both trees: 24 measured fastest on 16,384-point surface clouds with groups of 24
#: (leaves of 16: ~1.15x slower, 32: ~1.05x; groups of 16 or 32: 1.2-1.4x slower).
LEAFSIZE = 24
#: pykdtree leaf size of the fallback: 32 measured faster than the default 16.
_PYKD_LEAFSIZE = 32

_JIT: dict[str, Any] | None = None


def _compile() -> dict[str, Any]:
    global _JIT
    if _JIT is None:
        from scdata.kernels import numba_loops

        nn = numba_loops("scdata.metrics._nn_jit")
        _JIT = {} if nn is None else {"both": nn.both, "one": nn.one}
    return _JIT


def backend() -> str:
    """``"numba"`` when the compiled queries run, else ``"pykdtree"``.

    Returns
    -------
    str
        ``"numba"`` or ``"pykdtree"``.
    """
    return "numba" if _compile() else "pykdtree"


@fill_doc
def both_directions(
    p: NDArray[np.float64], g: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.intp], NDArray[np.intp]]:
    """``(d1, d2, order_p, order_g)``: squared NN distances p -> g and g -> p, in a spatial order.

    ``p`` and ``g`` are C-contiguous float64 ``(N, 3)`` / ``(M, 3)`` arrays, non-empty and finite
    (:func:`scdata.metrics.points.as_points` checks them). ``d1[i]`` belongs to
    ``p[order_p[i]]`` and ``d2[j]`` to ``g[order_g[j]]``: aggregates (means, maxima, counts,
    percentiles) need no unsorting. Exact; the compiled path or pykdtree (see the module text).

    %(parameters_nn)s

    %(returns_nn)s

    Examples
    --------
    >>> p = np.array([[0.0, 0, 0], [2.0, 0, 0]]); g = np.array([[0.0, 0, 1]])
    >>> d1, d2, op, og = both_directions(p, g)
    >>> sorted(d1.tolist()), d2.tolist()
    ([1.0, 5.0], [1.0])
    """
    jit = _compile()
    if jit:
        d1, d2, op, og = jit["both"](p, g, LEAFSIZE)
        return d1, d2, op, og
    return pykdtree_both_directions(p, g)


@fill_doc
def pykdtree_both_directions(
    p: NDArray[np.float64], g: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.intp], NDArray[np.intp]]:
    """:func:`both_directions` with two pykdtree queries (the fallback, and the reference).

    %(parameters_nn)s

    %(returns_nn)s
    """
    op, og = spatial_order(p), spatial_order(g)
    ps, gs = p[op], g[og]
    return pykdtree_nn_sq(ps, gs), pykdtree_nn_sq(gs, ps), op, og


@fill_doc
def nn_sq(query: NDArray[np.float64], reference: NDArray[np.float64]) -> NDArray[np.float64]:
    """Squared distance from each ``query`` point to its nearest ``reference`` point, in input order.

    Inputs as for :func:`both_directions`. The compiled path builds both trees (the query
    cloud's groups its points) and walks once; pykdtree without numba.

    %(nn_query)s
    """
    jit = _compile()
    if jit:
        return np.asarray(jit["one"](query, reference, LEAFSIZE))
    return pykdtree_nn_sq(query, reference)


@fill_doc
def pykdtree_nn_sq(
    query: NDArray[np.float64], reference: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Squared NN distances with pykdtree (float64; its OpenMP threads follow ``OMP_NUM_THREADS``).

    %(nn_query)s
    """
    from pykdtree.kdtree import KDTree  # light, but keep module import free of C extensions

    d, _ = KDTree(reference, leafsize=_PYKD_LEAFSIZE).query(query, k=1, sqr_dists=True)
    return np.asarray(d, dtype=np.float64)


#: Cells per side of the coarse grid that orders points before pykdtree queries.
_ORDER_CELLS = 16


def spatial_order(p: NDArray[np.float64]) -> NDArray[np.intp]:
    """A permutation that groups points by coarse cell (16^3, row-major), for pykdtree.

    Only a performance device: querying a KD-tree in this order keeps consecutive queries in the
    same tree branches (cache-friendly), which measured ~12% faster on 16,384-point clouds than
    random (e.g. farthest-point-sampled) order, cost of the sort included. Results are unchanged.
    The box comes from a subsample (cheap); points outside it are clipped into border cells.

    Parameters
    ----------
    p : numpy.ndarray, shape (N, 3), float64
        Finite points, any frame and unit.

    Returns
    -------
    numpy.ndarray of intp, shape (N,)
        A permutation of ``0 .. N-1``.
    """
    sub = p[:: max(1, len(p) // 256)]
    lo = sub.min(axis=0)
    ext = float((sub.max(axis=0) - lo).max())
    scale = _ORDER_CELLS / ext if ext > 0 else 0.0
    if not np.isfinite(scale) or scale == 0.0:  # degenerate (or subnormal-sized) box
        return np.arange(len(p))
    with np.errstate(over="ignore"):  # far outliers overflow to inf, then clip to the border
        q = np.clip((p - lo) * scale, 0, _ORDER_CELLS - 1).astype(np.int16)
    key = (q[:, 0] * _ORDER_CELLS + q[:, 1]) * _ORDER_CELLS + q[:, 2]  # < 4096: fits int16
    return np.argsort(key, kind="stable")  # radix sort for int16 keys

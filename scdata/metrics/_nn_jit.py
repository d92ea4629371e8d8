"""The compiled loops of :mod:`scdata.metrics.nn` (numba). Import through ``nn._compile`` only.

Module-level functions so that numba's on-disk cache (``cache=True``) finds them again in the
next process (closures are recompiled every time). The algorithm is described in
:mod:`scdata.metrics.nn`.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

#: Query points compared with a reference leaf in one block (the SIMD width of the inner loop;
#: a compile-time constant, here so that editing it invalidates numba's cache).
group = 24
#: Bits per axis of the Morton code that shapes the trees (3 x 10 = 30-bit codes).
bits = 10
_OPTS: dict[str, Any] = {"cache": True, "nogil": True, "fastmath": False}
jit = numba.njit(**_OPTS)
inline = numba.njit(inline="always", **_OPTS)
top = (1 << bits) - 1
#: Depth-first stacks hold at most depth + 1 nodes; a tree is at most 3 * bits levels of
#: Morton splits + log2(n) halvings deep (< 94 for any n below 2^63).
STACK = 128


@inline
def spread(v: Any) -> Any:
    # the 10 low bits of v moved to every third bit (bit i -> bit 3i)
    v = (v | (v << 16)) & 0x030000FF
    v = (v | (v << 8)) & 0x0300F00F
    v = (v | (v << 4)) & 0x030C30C3
    return (v | (v << 2)) & 0x09249249


@jit
def morton_order(P: Any) -> Any:
    # Morton codes on a 1024^3 grid over the bounding cube, sorted (LSD radix, 3 x 10 bits)
    n = P.shape[0]
    lo = P[0].copy()
    hi = P[0].copy()
    for i in range(1, n):
        for c in range(3):
            v = P[i, c]
            lo[c] = min(lo[c], v)
            hi[c] = max(hi[c], v)
    ext = max(hi[0] - lo[0], max(hi[1] - lo[1], hi[2] - lo[2]))
    scale = (1 << bits) / ext if ext > 0 else 0.0
    if not np.isfinite(scale):  # a subnormal (or overflowing) extent: one cell
        scale = 0.0
    codes = np.empty(n, np.uint32)
    for i in range(n):
        q0 = np.uint32(min(int((P[i, 0] - lo[0]) * scale), top))
        q1 = np.uint32(min(int((P[i, 1] - lo[1]) * scale), top))
        q2 = np.uint32(min(int((P[i, 2] - lo[2]) * scale), top))
        codes[i] = (spread(q0) << 2) | (spread(q1) << 1) | spread(q2)
    idx = np.arange(n)
    tmpc = np.empty(n, np.uint32)
    tmpi = np.empty(n, np.int64)
    cnt = np.empty(1024, np.int64)
    for p in range(3):
        sh = 10 * p
        cnt[:] = 0
        for i in range(n):
            cnt[(codes[i] >> sh) & 1023] += 1
        tot = 0
        for b in range(1024):
            c = cnt[b]
            cnt[b] = tot
            tot += c
        for i in range(n):
            b = (codes[i] >> sh) & 1023
            k = cnt[b]
            cnt[b] = k + 1
            tmpc[k] = codes[i]
            tmpi[k] = idx[i]
        codes, tmpc = tmpc, codes
        idx, tmpi = tmpi, idx
    return codes, idx


@jit
def leaf_box(X: Any, Y: Any, Z: Any, s: int, e: int, out: Any) -> None:
    lo0 = hi0 = X[s]
    lo1 = hi1 = Y[s]
    lo2 = hi2 = Z[s]
    for i in range(s + 1, e):
        lo0 = min(lo0, X[i])
        hi0 = max(hi0, X[i])
        lo1 = min(lo1, Y[i])
        hi1 = max(hi1, Y[i])
        lo2 = min(lo2, Z[i])
        hi2 = max(hi2, Z[i])
    out[0], out[1], out[2] = lo0, lo1, lo2
    out[3], out[4], out[5] = hi0, hi1, hi2


@jit
def build(P: Any, leafsize: int) -> Any:
    # returns (order, X, Y, Z, left, right, start, end, scan_end, box): points in tree order
    # (SoA), order[i] = the input row of point i; node arrays (left = -1 for a leaf; a leaf of
    # equal points is scanned up to scan_end = start + 1 only); exact boxes
    n = P.shape[0]
    codes, idx = morton_order(P)
    X = np.empty(n)
    Y = np.empty(n)
    Z = np.empty(n)
    for i in range(n):
        r = idx[i]
        X[i] = P[r, 0]
        Y[i] = P[r, 1]
        Z[i] = P[r, 2]
    cap = 2 * n + 1
    left = np.full(cap, -1, np.int32)
    right = np.full(cap, -1, np.int32)
    start = np.empty(cap, np.int32)
    end = np.empty(cap, np.int32)
    scan_end = np.empty(cap, np.int32)
    st_node = np.empty(STACK, np.int32)
    st_bit = np.empty(STACK, np.int32)
    box = np.empty(6)
    start[0], end[0], scan_end[0] = 0, n, n
    nn = 1
    st_node[0], st_bit[0] = 0, 3 * bits - 1
    sp = 1
    while sp > 0:
        sp -= 1
        node, bit = st_node[sp], st_bit[sp]
        s, e = start[node], end[node]
        if e - s <= leafsize:
            continue
        # codes in a node share the bits above `bit`: the first and last agree on a bit
        # exactly when all do
        while bit >= 0 and ((codes[s] >> bit) & 1) == ((codes[e - 1] >> bit) & 1):
            bit -= 1
        if bit >= 0:
            a, b = s, e - 1  # binary search: the first point with the bit set
            while b - a > 1:
                m = (a + b) >> 1
                if (codes[m] >> bit) & 1:
                    b = m
                else:
                    a = m
            m = b
        else:
            # identical codes (or a node already split this way): order along the widest
            # coordinate and halve. Any split is exact; this one keeps the boxes small.
            leaf_box(X, Y, Z, s, e, box)
            w0, w1, w2 = box[3] - box[0], box[4] - box[1], box[5] - box[2]
            if w0 == 0.0 and w1 == 0.0 and w2 == 0.0:
                # all points equal: one leaf, whatever its size, whose first point gives
                # every distance to it (a collapsed prediction costs one point, not N)
                scan_end[node] = s + 1
                continue
            if w0 >= w1 and w0 >= w2:
                o = np.argsort(X[s:e], kind="mergesort")
            elif w1 >= w2:
                o = np.argsort(Y[s:e], kind="mergesort")
            else:
                o = np.argsort(Z[s:e], kind="mergesort")
            X[s:e] = X[s:e][o]
            Y[s:e] = Y[s:e][o]
            Z[s:e] = Z[s:e][o]
            idx[s:e] = idx[s:e][o]
            m = s + (e - s) // 2
            bit = 0  # the children continue here (bit - 1 < 0)
        a, b = nn, nn + 1
        nn += 2
        left[node], right[node] = a, b
        start[a], end[a], start[b], end[b] = s, m, m, e
        scan_end[a], scan_end[b] = m, e
        st_node[sp], st_bit[sp] = b, bit - 1
        st_node[sp + 1], st_bit[sp + 1] = a, bit - 1
        sp += 2
    bb = np.empty((nn, 6))
    for node in range(nn - 1, -1, -1):  # children are numbered after their parent
        if left[node] < 0:
            leaf_box(X, Y, Z, start[node], end[node], bb[node])
        else:
            a, b = left[node], right[node]
            for c in range(3):
                bb[node, c] = min(bb[a, c], bb[b, c])
                bb[node, c + 3] = max(bb[a, c + 3], bb[b, c + 3])
    return idx, X, Y, Z, left[:nn], right[:nn], start[:nn], end[:nn], scan_end[:nn], bb


@inline
def box_d2(bb: Any, a: int, g: Any) -> float:
    # squared distance between node a's box and box g (0 when they overlap)
    t = 0.0
    for c in range(3):
        u = bb[a, c] - g[c + 3]
        v = g[c] - bb[a, c + 3]
        if v > u:
            u = v
        if u > 0.0:
            t += u * u
    return t


@inline
def scan(qx: Any, qy: Any, qz: Any, best: Any, X: Any, Y: Any, Z: Any, s: int, e: int) -> None:
    # every reference point of [s, e) against the whole group (fixed width: vectorised)
    for j in range(s, e):
        cx, cy, cz = X[j], Y[j], Z[j]
        for k in range(group):
            dx = qx[k] - cx
            dy = qy[k] - cy
            dz = qz[k] - cz
            d = dx * dx + dy * dy + dz * dz
            best[k] = d if d < best[k] else best[k]


@jit
def query(Q: Any, R: Any, out: Any) -> None:
    # out[i] = squared distance from query point i (tree order of Q) to its nearest in R
    QX, QY, QZ, qleft, qstart, qend, qscan, qbb = Q  # qscan: the query tree's scan_end
    X, Y, Z, left, right, start, end, bb = R  # end: scan_end of the reference tree
    st = np.empty(STACK, np.int32)
    stlb = np.empty(STACK)
    qx = np.empty(group)
    qy = np.empty(group)
    qz = np.empty(group)
    best = np.empty(group)
    for leaf in range(qleft.shape[0]):
        if qleft[leaf] >= 0:
            continue
        g = qbb[leaf]
        last = qscan[leaf]  # a leaf of equal points is answered for its first point only
        for s in range(qstart[leaf], last, group):
            n = min(group, last - s)
            for k in range(group):  # a short group is padded with copies of its first point
                r = s + k if k < n else s
                qx[k], qy[k], qz[k] = QX[r], QY[r], QZ[r]
                best[k] = np.inf
            u = np.inf  # the group's largest distance so far: nodes beyond it are skipped
            st[0], stlb[0] = 0, 0.0
            sp = 1
            while sp > 0:
                sp -= 1
                if stlb[sp] > u:
                    continue
                node = st[sp]
                a = left[node]
                if a < 0:
                    scan(qx, qy, qz, best, X, Y, Z, start[node], end[node])
                    u = best[0]
                    for k in range(1, group):
                        u = max(u, best[k])
                    continue
                b = right[node]
                la, lb = box_d2(bb, a, g), box_d2(bb, b, g)
                if la > lb:  # visit the nearer child first
                    a, b, la, lb = b, a, lb, la
                if lb <= u:
                    st[sp], stlb[sp] = b, lb
                    sp += 1
                st[sp], stlb[sp] = a, la
                sp += 1
            for k in range(n):
                out[s + k] = best[k]
        for i in range(last, qend[leaf]):
            out[i] = out[qstart[leaf]]


@jit
def both(P: Any, G: Any, leafsize: int) -> Any:
    po, PX, PY, PZ, pl, pr, ps, pe, pse, pbb = build(P, leafsize)
    go, GX, GY, GZ, gl, gr, gs, ge, gse, gbb = build(G, leafsize)
    d1 = np.empty(P.shape[0])
    d2 = np.empty(G.shape[0])
    query((PX, PY, PZ, pl, ps, pe, pse, pbb), (GX, GY, GZ, gl, gr, gs, gse, gbb), d1)
    query((GX, GY, GZ, gl, gs, ge, gse, gbb), (PX, PY, PZ, pl, pr, ps, pse, pbb), d2)
    return d1, d2, po, go


@jit
def one(P: Any, G: Any, leafsize: int) -> Any:
    po, PX, PY, PZ, pl, _, ps, pe, pse, pbb = build(P, leafsize)
    _, GX, GY, GZ, gl, gr, gs, _, gse, gbb = build(G, leafsize)
    d1 = np.empty(P.shape[0])
    query((PX, PY, PZ, pl, ps, pe, pse, pbb), (GX, GY, GZ, gl, gr, gs, gse, gbb), d1)
    out = np.empty_like(d1)
    out[po] = d1
    return out

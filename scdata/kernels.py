"""Compiled loops for the per-view ground truth (numba), with the numpy code they replace.

The three per-view operations of the render pipeline that touch many elements: voxelizing a
point cloud into a view's grid (:meth:`scdata.grids.GridSpec.voxelize`), Varley's corner rule
(:func:`scdata.voxelize.corner_occupancy`: up to ~10^6 corners of a 256^3 solid a view) and
the nearest-voxel resampling of the solid into a view's grid
(:func:`scdata.grids.resample_occupancy`, which was ``scipy.ndimage.affine_transform``).

Hand-written loops because numpy needs one full pass (and a temporary) per arithmetic step and
scipy's ``affine_transform`` spends ~1.5 ms on a 40^3 output; a single compiled loop over the
elements does the same arithmetic, in the same order and precision (float64, no fused
multiply-add: numba's default), so the grids are bit-for-bit those of the numpy / scipy code
(``tests/test_kernels.py`` checks it on random cases). The loops release the GIL (``nogil``),
so they run beside the renderer in the pipeline's helper thread.

numba is a dependency; when it cannot be imported (an unsupported platform), or
``SCDATA_NO_NUMBA=1`` is set, every function here returns ``None`` and the caller runs the
numpy code; :func:`backend` says which runs. Compiled code is cached next to this module
(``cache=True``) where that folder is writable.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: ``0``: keep ``0 <= i < n``; ``1``: keep ``0 < i < n`` (Varley's mask); ``2``: clip.
OOB_CODES = {"drop": 0, "drop_first": 1, "clip": 2}

_JIT: dict[str, Any] | None = None


def _compile() -> dict[str, Any]:
    global _JIT
    if _JIT is not None:
        return _JIT
    if os.environ.get("SCDATA_NO_NUMBA"):
        _JIT = {}
        return _JIT
    try:
        import numba
    except Exception:  # not installed, or broken on this platform: the numpy code runs
        _JIT = {}
        return _JIT

    def jit(fn: Any = None, **kw: Any) -> Any:
        opts = {"cache": True, "nogil": True, "fastmath": False, **kw}
        return numba.njit(**opts) if fn is None else numba.njit(**opts)(fn)

    @jit  # type: ignore[misc]
    def voxelize(p: Any, o: Any, h: float, n0: int, n1: int, n2: int, oob: int, out: Any) -> None:
        # GridSpec.indices + voxelize: floor((p - origin) / voxel) in float64, then the rule.
        lo = 1 if oob == 1 else 0
        for r in range(p.shape[0]):
            x = np.float64(p[r, 0])
            y = np.float64(p[r, 1])
            z = np.float64(p[r, 2])
            if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(z)):
                continue
            i = int(np.floor((x - o[0]) / h))
            j = int(np.floor((y - o[1]) / h))
            k = int(np.floor((z - o[2]) / h))
            if oob == 2:
                i = min(max(i, 0), n0 - 1)
                j = min(max(j, 0), n1 - 1)
                k = min(max(k, 0), n2 - 1)
            elif not (lo <= i < n0 and lo <= j < n1 and lo <= k < n2):
                continue
            out[(i * n1 + j) * n2 + k] = True

    @jit(inline="always")  # type: ignore[misc]
    def corner_axis(q0: float, q1: float, q2: float, m0: float, m1: float, m2: float, bd: float, n: int, clip: bool) -> int:  # fmt: skip
        # One axis of voxelize._floor_corners before its mask: u = q0 M0 + q1 M1 + q2 M2 + b
        # summed left to right (b holds the +1 that makes truncation floor + 1 for u > -1),
        # clamped and truncated; the index + 1, in [-1, n + 1] ([1, n] for "clip").
        u = q0 * m0
        u = u + q1 * m1
        u = u + q2 * m2
        u = u + bd
        if clip:
            return int(min(max(np.floor(u), 1.0), np.float64(n)))
        return int(min(max(u, -1.0), n + 1.0))

    @jit  # type: ignore[misc]
    def floor_corners(q: Any, M: Any, b: Any, n0: int, n1: int, n2: int, oob: int, out: Any) -> None:  # fmt: skip
        first = 1 if oob == 1 else 0
        clip = oob == 2
        m00, m01, m02, b0 = M[0, 0], M[0, 1], M[0, 2], b[0]
        m10, m11, m12, b1 = M[1, 0], M[1, 1], M[1, 2], b[1]
        m20, m21, m22, b2 = M[2, 0], M[2, 1], M[2, 2], b[2]
        for c in range(q.shape[1]):
            q0 = q[0, c]
            q1 = q[1, c]
            q2 = q[2, c]
            i = corner_axis(q0, q1, q2, m00, m01, m02, b0, n0, clip)
            if not clip and not first < i <= n0:
                continue
            j = corner_axis(q0, q1, q2, m10, m11, m12, b1, n1, clip)
            if not clip and not first < j <= n1:
                continue
            k = corner_axis(q0, q1, q2, m20, m21, m22, b2, n2, clip)
            if not clip and not first < k <= n2:
                continue
            out[((i - 1) * n1 + (j - 1)) * n2 + (k - 1)] = True

    @jit  # type: ignore[misc]
    def resample(src: Any, M: Any, off: Any, n0: int, n1: int, n2: int, out: Any) -> None:
        # scipy.ndimage.affine_transform(order=0, mode="constant", cval=0): source coordinate
        # c = M @ (i, j, k) + off, summed left to right; outside when c < 0 or c > size - 1
        # (no extension beyond the edge), else the nearest voxel floor(c + 0.5).
        s0, s1, s2 = src.shape
        for i in range(n0):
            for j in range(n1):
                a0 = M[0, 0] * i + M[0, 1] * j
                a1 = M[1, 0] * i + M[1, 1] * j
                a2 = M[2, 0] * i + M[2, 1] * j
                for k in range(n2):
                    c0 = a0 + M[0, 2] * k + off[0]
                    if c0 < 0 or c0 > s0 - 1:
                        continue
                    c1 = a1 + M[1, 2] * k + off[1]
                    if c1 < 0 or c1 > s1 - 1:
                        continue
                    c2 = a2 + M[2, 2] * k + off[2]
                    if c2 < 0 or c2 > s2 - 1:
                        continue
                    i0 = np.int64(np.floor(c0 + 0.5))
                    i1 = np.int64(np.floor(c1 + 0.5))
                    i2 = np.int64(np.floor(c2 + 0.5))
                    if src[i0, i1, i2]:
                        out[(i * n1 + j) * n2 + k] = True

    _JIT = {"voxelize": voxelize, "floor_corners": floor_corners, "resample": resample}
    return _JIT


def backend() -> str:
    """``"numba"`` when the compiled loops run, else ``"numpy"``."""
    return "numba" if _compile() else "numpy"


def voxelize_points(
    points: NDArray[np.floating[Any]],
    origin: tuple[float, float, float],
    voxel_size: float,
    shape: tuple[int, int, int],
    out_of_bounds: str,
) -> NDArray[np.bool_] | None:
    """Surface occupancy of ``points`` (N, 3) in the grid ``origin`` / ``voxel_size`` /
    ``shape`` under ``out_of_bounds``; ``None`` when the compiled loop is not available or the
    input is not a float (N, 3) array (the caller then runs the numpy code)."""
    jit = _compile()
    p = np.asarray(points)
    if not jit or p.ndim != 2 or p.shape[1] != 3 or p.dtype not in (np.float32, np.float64):
        return None
    out = np.zeros(int(np.prod(shape)), dtype=np.bool_)
    jit["voxelize"](
        np.ascontiguousarray(p),
        np.asarray(origin, dtype=np.float64),
        float(voxel_size),
        int(shape[0]),
        int(shape[1]),
        int(shape[2]),
        OOB_CODES[out_of_bounds],
        out,
    )
    return out.reshape(shape)


def floor_corners(
    q: NDArray[np.float64],
    M: NDArray[np.float64],
    b: NDArray[np.float64],
    shape: tuple[int, int, int],
    out_of_bounds: str,
) -> NDArray[np.bool_] | None:
    """Mark the voxels of a ``shape`` grid that the lattice points ``q`` (3, K) floor into,
    ``u = M q + b`` (``b`` holding the +1 of :func:`scdata.voxelize._floor_corners`);
    ``None`` when the compiled loop is not available."""
    jit = _compile()
    if not jit:
        return None
    out = np.zeros(int(np.prod(shape)), dtype=np.bool_)
    jit["floor_corners"](
        np.ascontiguousarray(q, dtype=np.float64),
        np.ascontiguousarray(M, dtype=np.float64),
        np.ascontiguousarray(b, dtype=np.float64),
        int(shape[0]),
        int(shape[1]),
        int(shape[2]),
        OOB_CODES[out_of_bounds],
        out,
    )
    return out.reshape(shape)


def resample_nearest(
    source: NDArray[np.bool_],
    matrix: NDArray[np.float64],
    offset: NDArray[np.float64],
    shape: tuple[int, int, int],
) -> NDArray[np.bool_] | None:
    """``scipy.ndimage.affine_transform(source, matrix, offset, output_shape=shape, order=0,
    mode="constant", cval=0)`` of a boolean grid; ``None`` when the compiled loop is not
    available."""
    jit = _compile()
    if not jit:
        return None
    out = np.zeros(int(np.prod(shape)), dtype=np.bool_)
    jit["resample"](
        np.ascontiguousarray(source, dtype=np.bool_),
        np.ascontiguousarray(matrix, dtype=np.float64),
        np.ascontiguousarray(offset, dtype=np.float64),
        int(shape[0]),
        int(shape[1]),
        int(shape[2]),
        out,
    )
    return out.reshape(shape)

"""The compiled per-view loops (scdata.kernels) give exactly the numpy / scipy results."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from scipy.ndimage import affine_transform
from scipy.spatial.transform import Rotation

from scdata import kernels
from scdata.grids import GridSpec, Occupancy, resample_occupancy
from scdata.voxelize import CornerSet, _corner_map, corner_occupancy

pytestmark = pytest.mark.skipif(kernels.backend() != "numba", reason="numba not installed")


@pytest.fixture
def numpy_only(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """Run the numpy code paths (as without numba)."""
    monkeypatch.setattr(kernels, "_JIT", {})
    yield


def _numpy(fn: Any, *args: Any) -> Any:
    saved = kernels._JIT
    kernels._JIT = {}
    try:
        return fn(*args)
    finally:
        kernels._JIT = saved


def _pose(rng: np.random.Generator, shift: float = 0.05) -> Any:
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
    T[:3, 3] = rng.normal(scale=shift, size=3) + np.array([0.0, 0.0, 0.8])
    return T


def _solid(rng: np.random.Generator, n: int = 48) -> Occupancy:
    c = (np.arange(n) + 0.5) / n - 0.5
    x, y, z = np.meshgrid(c, c, c, indexing="ij")
    a = rng.uniform(0.25, 0.5, 3)
    g = (x / a[0]) ** 2 + (y / a[1]) ** 2 + (z / a[2]) ** 2 <= 1.0
    g |= rng.random(g.shape) < 0.02  # stray voxels, some on the grid's faces
    g[0, :, :] |= rng.random((n, n)) < 0.3  # the solid touches the grid's border
    spec = GridSpec((-0.05, -0.05, -0.05), 0.1 / n, (n, n, n), "binvox", "drop", "object")
    return Occupancy(g, spec, "filled", "test")


@pytest.mark.parametrize("oob", ["drop", "drop_first", "clip"])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_voxelize_matches_numpy(oob: str, dtype: Any) -> None:
    rng = np.random.default_rng(1)
    p = rng.normal(scale=0.06, size=(5000, 3)).astype(dtype)
    p[:7] = np.nan
    p[7, 1] = np.inf
    p[8] = (0.0, 0.0, 0.0)  # exactly on voxel faces
    spec = GridSpec((-0.05, -0.05, -0.05), 0.0025, (40, 40, 40), "x", oob)  # type: ignore[arg-type]
    got = spec.voxelize(p)
    np.testing.assert_array_equal(got, _numpy(spec.voxelize, p))
    assert got.any()


def test_corner_rule_matches_numpy() -> None:
    rng = np.random.default_rng(2)
    for trial in range(6):
        occ = _solid(rng)
        cs = CornerSet(occ)
        T = _pose(rng)
        pts = (occ.spec.voxel_centers()[occ.grid.ravel()] @ T[:3, :3].T) + T[:3, 3]
        for oob in ("drop_first", "drop", "clip"):
            spec = GridSpec.varley(pts) if trial % 2 else GridSpec.hyperpcr(pts)
            spec = GridSpec(spec.origin, spec.voxel_size, spec.shape, "t", oob)  # type: ignore[arg-type]
            for src in (cs, occ):  # the thinned corners and every corner
                got = corner_occupancy(src, T, spec)
                np.testing.assert_array_equal(got, _numpy(corner_occupancy, src, T, spec))
            assert got.any()


def test_resample_matches_scipy() -> None:
    rng = np.random.default_rng(3)
    for _ in range(8):
        occ = _solid(rng)
        T = _pose(rng, shift=0.02)
        pts = (occ.spec.voxel_centers()[occ.grid.ravel()] @ T[:3, :3].T) + T[:3, 3]
        c = pts.mean(axis=0)
        spec = GridSpec.hyperpcr(c + (pts - c) * rng.uniform(0.9, 1.3))  # larger grids too
        got = resample_occupancy(occ, T, spec)
        np.testing.assert_array_equal(got, _numpy(resample_occupancy, occ, T, spec))
        assert got.any()
    # scipy directly, on a grid whose edge voxels are filled (the boundary rule)
    src = np.ones((4, 4, 4), bool)
    for c in (-0.5, -1e-12, 0.0, 3.0, 3.0 + 1e-12, 3.4):
        off = np.array([c, 1.0, 1.0])
        ref = affine_transform(src.view(np.uint8), np.eye(3), off, output_shape=(1, 1, 1), order=0)
        packed, lo = np.packbits(src, axis=2), np.zeros(3, np.int64)
        got = kernels.resample_nearest(packed, lo, src.shape, np.eye(3), off, (1, 1, 1))
        assert got is not None and bool(got[0, 0, 0]) == bool(ref[0, 0, 0]), c


def test_numpy_fallback_runs(numpy_only: None) -> None:
    assert kernels.backend() == "numpy"
    assert kernels.voxelize_points(np.zeros((2, 3)), (0, 0, 0), 1.0, (2, 2, 2), "drop") is None
    spec = GridSpec((-1.0, -1.0, -1.0), 1.0, (2, 2, 2))
    assert spec.voxelize(np.zeros((1, 3))).sum() == 1


def _view_spec(occ: Occupancy, T: Any, edge: float, oob: str, rng: np.random.Generator) -> GridSpec:
    """A 40^3 view grid of voxel edge ``edge`` solid voxels, near the solid's image under T."""
    s = occ.spec.voxel_size * edge
    centre = T[:3, :3] @ (np.asarray(occ.spec.origin) + 0.5 * occ.spec.voxel_size * 48) + T[:3, 3]
    o = centre - s * np.array([20.0, 20.0, 18.0]) + rng.uniform(-3 * s, 3 * s, 3)
    return GridSpec(tuple(o), s, (40, 40, 40), "t", oob)  # type: ignore[arg-type]


def test_boundary_rule_marks_what_every_corner_marks() -> None:
    """CornerSet's boundary rule (boundary corners + one corner per unmarked run) against every
    corner: random solids with stray voxels, a slot and filled border faces; rotations and
    reflections; both dropping masks; view voxels from the rule's 5.5 solid voxels up."""
    rng = np.random.default_rng(7)
    used = 0
    for trial in range(60):
        occ = _solid(rng)
        occ.grid[:, 20:23, :] = False  # a slot through the solid
        cs = CornerSet(occ)
        T = _pose(rng)
        if trial % 3 == 0:
            T[:3, :3] = T[:3, :3] @ np.diag([1.0, 1.0, -1.0])  # a reflection
        oob = ("drop_first", "drop")[trial % 2]
        spec = _view_spec(occ, T, rng.uniform(5.5, 12.0), oob, rng)
        M, _b = _corner_map(occ.spec, T, spec)
        assert cs.band_rule_applies(M, oob)
        got = corner_occupancy(cs, T, spec)
        every = corner_occupancy(occ, T, spec)
        np.testing.assert_array_equal(got, every)
        if trial < 4:  # and the numpy code of every corner
            np.testing.assert_array_equal(got, _numpy(corner_occupancy, occ, T, spec))
        used += bool(every.any())
    assert used > 40
    assert cs.boundary.shape[1] < cs.n_filled / 2  # the rule floors far fewer corners


def test_boundary_rule_conditions() -> None:
    rng = np.random.default_rng(8)
    occ = _solid(rng)
    cs = CornerSet(occ)
    R = Rotation.random(random_state=3).as_matrix()
    assert cs.band_rule_applies(R / 6.0, "drop_first") and cs.band_rule_applies(R / 6.0, "drop")
    assert not cs.band_rule_applies(R / 6.0, "clip")  # clipping piles outside corners on the faces
    assert not cs.band_rule_applies(R / 5.0, "drop")  # view voxel under 5.5 solid voxels
    assert not cs.band_rule_applies(R @ np.diag([1.0, 1.0, 1.2]) / 6.0, "drop")  # not a rotation
    # the conditions matter: with view voxels as small as the solid's the rule is wrong or
    # declines (a run's centre corner leaves its voxel) on these cases
    wrong = 0
    for _ in range(10):
        T = _pose(rng)
        spec = _view_spec(occ, T, 1.0, "drop_first", rng)
        M, b = _corner_map(occ.spec, T, spec)
        got = kernels.floor_corners_band(
            cs.boundary, M, b, cs.packed, cs.box[0], spec.shape, "drop_first"
        )
        wrong += got is None or not np.array_equal(got, corner_occupancy(occ, T, spec))
    assert wrong >= 5


def test_small_view_voxels_use_every_corner_then_thinning(monkeypatch: pytest.MonkeyPatch) -> None:
    """Below the boundary rule's edge: every corner for an object's first views, then the
    thinned corners once the distance transform pays; the same grids either way."""
    import scdata.voxelize as vx

    monkeypatch.setattr(vx, "_UNTHINNED_VIEWS", 2)
    rng = np.random.default_rng(9)
    occ = _solid(rng)
    cs = CornerSet(occ)
    thinned = []
    for _ in range(4):
        T = _pose(rng)
        spec = _view_spec(occ, T, 4.2, "drop_first", rng)  # level 1 of the thinning
        assert cs.level_for(spec.voxel_size) == 1
        np.testing.assert_array_equal(corner_occupancy(cs, T, spec), corner_occupancy(occ, T, spec))
        thinned.append("levels" in cs._lazy)  # the distance transform has run
    assert thinned == [False, False, True, True]


def test_binvox_votes_match_numpy() -> None:
    """binvox's per-column carving and parity votes: the compiled pass gives numpy's counts, on
    a closed mesh, an open one (random faces removed) and nested shells, at odd grid sizes."""
    import trimesh

    from scdata.voxelize import binvox_solid, binvox_votes

    rng = np.random.default_rng(4)
    capsule = trimesh.creation.capsule(height=0.1, radius=0.03)
    capsule.apply_transform(trimesh.transformations.random_rotation_matrix(rng.random(3)))
    torn = trimesh.Trimesh(
        capsule.vertices, capsule.faces[rng.random(len(capsule.faces)) > 0.03], process=False
    )
    inner = trimesh.creation.icosphere(2, 0.02)
    inner.invert()
    shells = trimesh.util.concatenate([trimesh.creation.icosphere(3, 0.05), inner])
    for mesh, dims in ((capsule, 37), (torn, 50), (shells, 29)):
        spec, votes, kept = binvox_votes(mesh, dims)
        spec_np, votes_np, kept_np = _numpy(binvox_votes, mesh, dims)
        assert spec == spec_np and votes.max() <= 6 and kept.max() <= 3
        np.testing.assert_array_equal(votes, votes_np)
        np.testing.assert_array_equal(kept, kept_np)
        assert 0 < (votes == 6).sum() and 0 < (kept == 3).sum()
        np.testing.assert_array_equal(
            binvox_solid(mesh, dims).grid, _numpy(binvox_solid, mesh, dims).grid
        )


def test_the_warm_up_script_compiles_every_loop() -> None:
    """scripts/warm_numba.py (run by scripts/bootstrap.sh test beside ruff and mypy) reaches
    every compiled loop: a new loop it does not call fails here."""
    import importlib.util
    import inspect
    from pathlib import Path

    pytest.importorskip("numba")
    from numba.core.registry import CPUDispatcher

    path = Path(__file__).resolve().parents[1] / "scripts" / "warm_numba.py"
    spec = importlib.util.spec_from_file_location("warm_numba", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main() == 0
    loops = []
    for name in ("scdata.numba_kernels", "scdata.metrics._nn_jit", "scdata.reconstruction._jit"):
        m = importlib.import_module(name)
        jitted = dict(inspect.getmembers(m, lambda x: isinstance(x, CPUDispatcher)))
        own = {n: f for n, f in jitted.items() if f.__module__ == name}
        sources = {n: inspect.getsource(f.py_func) for n, f in own.items()}
        for n, f in own.items():
            # the loops called from Python; those only called by other loops are compiled
            # into their callers (and an already cached caller does not touch them)
            called_by_a_loop = any(f"{n}(" in src for k, src in sources.items() if k != n)
            if not called_by_a_loop:
                loops.append((name, n, len(f.signatures)))
    assert len(loops) >= 8, loops
    assert [x for x in loops if x[2] == 0] == [], loops

"""Built-in baselines on analytic shapes (sphere, box) seen from a camera at the origin, and the
voxel wrapper: real geometric assertions against independent point metrics."""

from __future__ import annotations

import numpy as np
import pytest

from scdata.adapters.base import InputSpec, MeshOutput, ModelInput
from scdata.adapters.baselines import ExtrudeAdapter, MirrorAdapter, PartialAdapter
from scdata.adapters.voxel import VoxelFillAdapter, fill_backward, grid_mesh, partial_grid
from scdata.metrics import point_metrics

CENTER = np.array([0.02, -0.01, 1.0])


def sphere(n: int = 20000, r: float = 0.1, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(visible points, all surface points) of a sphere at CENTER, camera at the origin."""
    d = np.random.default_rng(seed).normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = CENTER + r * d
    vis = (d * pts).sum(axis=1) < 0
    return pts[vis], pts


def box(n: int = 20000, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    h = np.array([0.08, 0.05, 0.06])
    face = rng.integers(0, 6, n)
    u = rng.uniform(-1, 1, (n, 3))
    ax, sign = face % 3, np.where(face < 3, 1.0, -1.0)
    u[np.arange(n), ax] = sign
    nrm = np.zeros((n, 3))
    nrm[np.arange(n), ax] = sign
    R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    pts, nrm = (u * h) @ R.T + CENTER, nrm @ R.T
    return pts[(nrm * pts).sum(axis=1) < 0], pts


def _inp(p: np.ndarray) -> ModelInput:
    return ModelInput("x/0_0_0", p.astype(np.float32), "camera", None, np.eye(4))


# (shape, recall gain at 2 cm required of mirror): a box in a random pose is a hard case for
# one reflection (only some of its hidden faces come back), a sphere an easy one.
@pytest.mark.parametrize(("shape", "mirror_gain"), [(sphere, 0.1), (box, 0.02)])
def test_mirror_and_extrude_improve_recall(shape: object, mirror_gain: float) -> None:
    part, gt = shape()  # type: ignore[operator]
    base = point_metrics(part, gt, (0.01, 0.02))
    assert base.d1_l1_mean < 1e-9  # the partial lies on the surface: d1 = 0 ...
    assert base.d2_l1_mean > 0.005  # ... but misses the back: d2 > 0
    for ad in (MirrorAdapter(), ExtrudeAdapter()):
        pts, conf = ad.complete_points(part)
        assert len(conf) == len(pts) and conf.min() >= 0 and conf.max() == 1.0
        m = point_metrics(pts, gt, (0.01, 0.02))
        gain = mirror_gain if isinstance(ad, MirrorAdapter) else 0.2
        assert m.fscores[1].recall > base.fscores[1].recall + gain, type(ad).__name__
        assert m.d2_l1_mean < 0.8 * base.d2_l1_mean, type(ad).__name__


@pytest.mark.parametrize(("plane_kind", "tol"), [("search", 0.02), ("view", 0.02)])
def test_mirror_finds_the_sphere_plane(plane_kind: str, tol: float) -> None:
    part, _ = sphere()
    plane = MirrorAdapter(plane=plane_kind).fit_plane(part)
    assert plane is not None
    v = CENTER / np.linalg.norm(CENTER)
    assert plane.normal @ v > 0.95  # the plane faces the camera ...
    assert abs(plane.offset - CENTER @ plane.normal) < tol  # ... and passes near the centre


def test_partial_is_identity() -> None:
    part, _ = sphere()
    (out,) = PartialAdapter().complete([_inp(part)])
    np.testing.assert_array_equal(out.points, part.astype(np.float32))  # type: ignore[union-attr]


def test_fill_backward_by_hand() -> None:
    g = np.zeros((1, 4, 4, 6), bool)
    g[0, 1, 1, 2] = True
    g[0, 2, 2, 4] = True
    f = fill_backward(g, depth=2)[0]
    assert f[1, 1].tolist() == [False, False, True, True, False, False]
    assert f[2, 2].tolist() == [False, False, False, False, True, True]
    f = fill_backward(g)[0]  # down to the deepest occupied z (4)
    assert f[1, 1].tolist() == [False, False, True, True, True, False]
    assert f.sum() == 3 + 1


def test_voxel_wrapper_mesh_matches_grid() -> None:
    part, gt = sphere()
    grid, spec = partial_grid(part)
    assert grid.shape == (40, 40, 40) and spec.convention == "varley"
    cube = np.zeros((40, 40, 40), bool)
    cube[10:20, 10:20, 10:20] = True
    v, f = grid_mesh(cube, spec)  # type: ignore[misc]
    import trimesh

    mesh = trimesh.Trimesh(v, f, process=False)
    assert mesh.is_watertight and mesh.volume > 0  # closed, normals outward
    np.testing.assert_allclose(mesh.volume, 1000 * spec.voxel_size**3, rtol=0.1)
    idx = (v - np.asarray(spec.origin)) / spec.voxel_size
    # the level-0.5 surface of a box of voxels 10..19 lies halfway between centres: 10 .. 20
    assert idx.min() >= 10 - 1e-6 and idx.max() <= 20 + 1e-6
    ad = VoxelFillAdapter()
    assert ad.input_spec == InputSpec(n_points=None, frame="camera")
    (out,) = ad.complete([_inp(part)])
    assert isinstance(out, MeshOutput) and len(out.faces) > 0
    m = point_metrics(out.vertices, gt, (0.02,))
    assert m.d1_l1_mean < 0.03  # the filled columns stay on the object


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: MirrorAdapter(n_directions=0), "MirrorAdapter: n_directions must be >= 1, got 0"),
        (lambda: MirrorAdapter(cells=3), "MirrorAdapter: cells must be >= 4, got 3"),
        (lambda: MirrorAdapter(tolerance=float("nan")), "MirrorAdapter: tolerance must be in"),
        (lambda: MirrorAdapter(plane="best"), "plane must be 'view' or 'search'"),
        (lambda: ExtrudeAdapter(max_points=0), "ExtrudeAdapter: max_points must be >= 1, got 0"),
        (lambda: ExtrudeAdapter(thickness=-0.01), "thickness must be None or finite and > 0"),
        (lambda: ExtrudeAdapter(thickness=float("inf")), "thickness must be None or finite"),
        (lambda: ExtrudeAdapter(mode="hollow"), "mode must be 'surface' or 'solid'"),
    ],
)
def test_baseline_parameters_out_of_range_are_refused_by_name(build: object, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        build()  # type: ignore[operator]


def test_baseline_parameters_take_part_in_the_bench_fingerprint() -> None:
    """A Python-built baseline's parameters are its identity: changing one is a new run."""
    from scdata.runs.bench.chunks import adapter_identity

    a, b = (
        adapter_identity(MirrorAdapter(), None),
        adapter_identity(MirrorAdapter(plane="search"), None),
    )
    assert a["params"]["plane"] == "view" and b["params"]["plane"] == "search"
    assert a != b
    assert adapter_identity(MirrorAdapter(), None) == a  # and only they
    e = adapter_identity(ExtrudeAdapter(thickness=0.05), None)
    assert e["params"] == {
        "thickness": 0.05, "thickness_scale": 1.0, "samples_per_ray": 8, "mode": "surface",
        "max_points": 16384, "cells": 32, "seed": 0,
    }  # fmt: skip
    assert "params" not in adapter_identity(PartialAdapter(), None)  # not a dataclass


def test_a_baseline_is_a_frozen_value() -> None:
    m = MirrorAdapter(plane="search")
    with pytest.raises(AttributeError):
        m.plane = "view"  # type: ignore[misc]
    assert m == MirrorAdapter(plane="search") and m != MirrorAdapter()
    assert m.name == "mirror" and m.input_spec.frame == "camera"

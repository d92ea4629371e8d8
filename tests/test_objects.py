"""Tests of scdata.objects: the built-in procedurally generated household objects."""

from __future__ import annotations

import hashlib
import re
from functools import cache

import numpy as np
import pytest
import trimesh

from scdata.objects import (
    BuiltinObject,
    builtin_names,
    builtin_objects,
    builtin_sha256,
    get_builtin,
    mesh_sha256,
)

NAMES = builtin_names()


@cache
def _mesh(name: str) -> trimesh.Trimesh:
    """One build per object for the read-only checks (tests must not modify it)."""
    return get_builtin(name).mesh()


def winding_number(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Generalized winding number (van Oosterom & Strackee solid angles), written naively.

    1 inside a closed outward-wound surface, 0 outside, whatever the number of shells.
    """
    out = np.zeros(len(points))
    tri = np.asarray(mesh.triangles)
    for i, p in enumerate(np.asarray(points, dtype=np.float64)):
        a, b, c = (tri[:, k, :] - p for k in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        det = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = (
            la * lb * lc
            + np.einsum("ij,ij->i", a, b) * lc
            + np.einsum("ij,ij->i", b, c) * la
            + np.einsum("ij,ij->i", c, a) * lb
        )
        out[i] = np.sum(2.0 * np.arctan2(det, den)) / (4.0 * np.pi)
    return out


def section_radius(mesh: trimesh.Trimesh, z: float) -> float:
    """Largest distance from the z axis of the mesh's cross-section at height z."""
    segs = trimesh.intersections.mesh_plane(mesh, [0.0, 0.0, 1.0], [0.0, 0.0, z])
    assert len(segs) > 0, f"no section at z={z}"
    return float(np.linalg.norm(segs.reshape(-1, 3)[:, :2], axis=1).max())


def shells(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    parts = mesh.split(only_watertight=False)
    return sorted(parts, key=lambda m: -abs(m.volume))


# --------------------------------------------------------------------------------------------
# Registry


def test_registry() -> None:
    objs = builtin_objects()
    assert 12 <= len(objs) <= 16
    assert [o.name for o in objs] == NAMES
    assert len(set(NAMES)) == len(NAMES)
    for o in objs:
        assert isinstance(o, BuiltinObject)
        assert re.fullmatch(r"[a-z][a-z0-9]*(_[a-z0-9]+)*", o.name), o.name
        assert o.description and o.category
        assert get_builtin(o.name) is o
    cats = {o.category for o in objs}
    assert {"box", "can", "bottle", "mug", "bowl", "pitcher", "cup"} <= cats
    assert sum(o.category == "box" for o in objs) >= 3
    assert sum(o.category == "can" for o in objs) >= 3
    assert sum(o.category == "bottle" for o in objs) >= 2
    # builtin_objects returns a fresh list: mutating it does not change the registry
    objs.clear()
    assert builtin_names() == NAMES


def test_unknown_name_lists_known() -> None:
    with pytest.raises(KeyError) as err:
        get_builtin("teapot")
    msg = str(err.value)
    assert "teapot" in msg
    for name in NAMES:
        assert name in msg


# --------------------------------------------------------------------------------------------
# Every object


@pytest.mark.parametrize("name", NAMES)
def test_mesh_conventions(name: str) -> None:
    obj = get_builtin(name)
    mesh = _mesh(name)
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    assert v.dtype == np.float64 and np.all(np.isfinite(v))
    assert 1000 <= len(f) <= 20000
    # metres: largest extent 5 to 25 cm; bounding-box centre at the origin
    assert 0.05 <= mesh.extents.max() <= 0.25
    np.testing.assert_allclose(mesh.bounds.mean(axis=0), 0.0, atol=1e-12)
    # closed and consistently wound as promised
    assert mesh.is_watertight == obj.watertight_expected
    assert mesh.is_winding_consistent
    assert mesh.body_count == obj.shells
    # no degenerate faces, no unused vertices
    assert mesh.area_faces.min() > 1e-9
    assert len(np.unique(f)) == len(v)
    # outward normals: each shell encloses a positive signed volume
    parts = shells(mesh)
    assert len(parts) == obj.shells
    for part in parts:
        assert part.volume > 0
    np.testing.assert_allclose(sum(p.volume for p in parts), mesh.volume, rtol=1e-9)
    # plausible volume: positive, below the bounding box's
    assert 0.0 < mesh.volume < np.prod(mesh.extents)


@pytest.mark.parametrize("name", NAMES)
def test_deterministic(name: str) -> None:
    obj = get_builtin(name)
    a, b = obj.mesh(), obj.mesh()
    assert a is not b
    assert np.asarray(a.vertices).tobytes() == np.asarray(b.vertices).tobytes()
    assert np.asarray(a.faces).tobytes() == np.asarray(b.faces).tobytes()
    assert builtin_sha256(obj) == builtin_sha256(name) == mesh_sha256(a) == mesh_sha256(b)


def test_hashes_distinct() -> None:
    hashes = [mesh_sha256(_mesh(n)) for n in NAMES]
    assert len(set(hashes)) == len(hashes)
    assert all(re.fullmatch(r"[0-9a-f]{64}", h) for h in hashes)


def test_mesh_sha256_definition() -> None:
    vertices = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    expect = hashlib.sha256(
        vertices.astype("<f8").tobytes() + faces.astype("<i8").tobytes()
    ).hexdigest()
    assert mesh_sha256(mesh) == expect
    # below the 1e-9 m rounding, and -0.0 versus 0.0, the hash does not change
    jitter = vertices + np.array([[3e-12, -2e-12, 0.0]] * 4)
    jitter[0, 2] = -0.0
    assert mesh_sha256(trimesh.Trimesh(jitter, faces, process=False)) == expect
    moved = vertices.copy()
    moved[3, 2] += 1e-6
    assert mesh_sha256(trimesh.Trimesh(moved, faces, process=False)) != expect


# --------------------------------------------------------------------------------------------
# Shapes


@pytest.mark.parametrize("name", [n for n in NAMES if get_builtin(n).category == "box"])
def test_box_volume(name: str) -> None:
    mesh = _mesh(name)
    # rounded edges of 2-3 mm remove well under 1% of the box
    np.testing.assert_allclose(mesh.volume, np.prod(mesh.extents), rtol=0.01)
    assert mesh.volume < np.prod(mesh.extents)
    # flat faces: most of the area is axis-aligned and lies on the bounding box
    flat = np.abs(mesh.face_normals).max(axis=1) > 1.0 - 1e-9
    assert mesh.area_faces[flat].sum() > 0.8 * mesh.area
    k = np.abs(mesh.face_normals[flat]).argmax(axis=1)
    centres = np.abs(mesh.triangles_center[flat][np.arange(len(k)), k])
    np.testing.assert_allclose(centres, (mesh.extents / 2.0)[k], atol=1e-12)


@pytest.mark.parametrize("name", [n for n in NAMES if get_builtin(n).category == "can"])
def test_can_volume(name: str) -> None:
    mesh = _mesh(name)
    dx, dy, h = mesh.extents
    np.testing.assert_allclose(dx, dy, rtol=1e-3)  # round, axis along z
    r = dx / 2.0
    np.testing.assert_allclose(mesh.volume, np.pi * r**2 * h, rtol=0.02)
    # solid: the centre is inside, a point beside the can is not
    w = winding_number(mesh, np.array([[0.0, 0.0, 0.0], [r * 1.2, 0.0, 0.0]]))
    np.testing.assert_allclose(w, [1.0, 0.0], atol=1e-6)


@pytest.mark.parametrize("name", [n for n in NAMES if get_builtin(n).category == "bottle"])
def test_bottle_has_neck(name: str) -> None:
    mesh = _mesh(name)
    zmin, zmax = mesh.bounds[:, 2]
    h = zmax - zmin
    r_mid = section_radius(mesh, zmin + 0.5 * h)
    r_top = section_radius(mesh, zmax - 0.1 * h)
    assert r_top < 0.5 * r_mid
    assert r_mid > 0.02
    # solid bottle: inside at the middle, 1 exactly
    np.testing.assert_allclose(winding_number(mesh, np.zeros((1, 3))), 1.0, atol=1e-6)


def test_mustard_bottle_is_oval() -> None:
    mesh = _mesh("mustard_bottle")
    assert mesh.extents[1] < 0.7 * mesh.extents[0]


def _body_and_handle(name: str) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    body, handle = shells(_mesh(name))
    return body, handle


@pytest.mark.parametrize("name", ["mug", "pitcher"])
def test_handle(name: str) -> None:
    mesh = _mesh(name)
    body, handle = _body_and_handle(name)
    # the handle sticks out along +x: the mesh is wider along x than the body's diameter
    body_diameter = body.extents[1]
    assert mesh.extents[0] > body_diameter + 0.02
    assert handle.bounds[1, 0] == pytest.approx(mesh.bounds[1, 0])
    # The handle touches the body's surface without entering it: only its two end rings (and
    # their cap centres) are at the body's surface, the rest is outside; the ring vertices are
    # within 0.2 mm of the surface on both sides (no gap, no embedding).
    axis = _axis_from_base(body)
    w = winding_number(body, handle.vertices)
    at_surface = w > 0.25
    n_end = int(at_surface.sum())
    assert 2 * 12 <= n_end <= 2 * 40
    assert np.all(w[~at_surface] < 1e-6)
    ends = handle.vertices[at_surface]
    radial = np.zeros_like(ends)
    radial[:, :2] = ends[:, :2] - axis
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    np.testing.assert_allclose(winding_number(body, ends + 2e-4 * radial), 0.0, atol=1e-6)
    np.testing.assert_allclose(winding_number(body, ends - 2e-4 * radial), 1.0, atol=1e-6)


def _axis_from_base(body: trimesh.Trimesh) -> np.ndarray:
    """The revolution axis of a body whose rim (not its base) is deformed: the centre of the
    bottom's bounding box."""
    v = body.vertices
    low = v[v[:, 2] < v[:, 2].min() + 0.01]
    return (low[:, :2].min(axis=0) + low[:, :2].max(axis=0)) / 2.0


@pytest.mark.parametrize("name", ["mug", "cup", "bowl", "pitcher"])
def test_hollow(name: str) -> None:
    mesh = _mesh(name)
    body = shells(mesh)[0]
    axis = _axis_from_base(body)
    zmin, zmax = body.bounds[:, 2]
    r = body.extents[1] / 2.0
    # a point in the cavity is outside; a point inside the bottom slab (2 mm above the
    # underside, on the axis) is inside
    bottom_z = zmin + (0.006 if name == "bowl" else 0.0015)
    pts = np.array([[*axis, 0.5 * (zmin + zmax) + 0.2 * (zmax - zmin)], [*axis, bottom_z]])
    np.testing.assert_allclose(winding_number(mesh, pts), [0.0, 1.0], atol=1e-6)
    # the walls are thin: far less material than a solid of the same envelope
    assert body.volume < 0.35 * np.pi * r**2 * (zmax - zmin)


def test_pitcher_spout() -> None:
    body, _ = _body_and_handle("pitcher")
    axis = _axis_from_base(body)
    v = body.vertices
    top = v[v[:, 2] > v[:, 2].max() - 0.005]
    rel = top[:, :2] - axis
    # the rim reaches further out on -x (the spout) than along y
    assert -rel[:, 0].min() > np.abs(rel[:, 1]).max() + 0.01


def test_orange_is_squashed_sphere() -> None:
    mesh = _mesh("orange")
    a, b, c = mesh.extents / 2.0
    assert a == pytest.approx(b, rel=1e-3)
    assert 0.85 < c / a < 0.97
    np.testing.assert_allclose(mesh.volume, 4.0 / 3.0 * np.pi * a * b * c, rtol=0.01)


def test_banana_is_curved() -> None:
    mesh = _mesh("banana")
    length, width, height = mesh.extents
    assert length > 3 * width and length > 4 * height
    # curved (ends toward +y): at the middle of its length, the banana fills the -y side of
    # the bounding box but not the +y side, which lies between the two ends
    (_, ymin, _), (_, ymax, _) = mesh.bounds
    pts = np.array([[0.0, ymin + 0.004, 0.0], [0.0, ymax - 0.004, 0.0]])
    np.testing.assert_allclose(winding_number(mesh, pts), [1.0, 0.0], atol=1e-6)
    # both ends reach the +y side
    for end in (mesh.vertices[:, 0].argmin(), mesh.vertices[:, 0].argmax()):
        assert mesh.vertices[end, 1] > 0.0


def test_hammer_parts_touch() -> None:
    handle, head = sorted(shells(_mesh("hammer")), key=lambda m: -m.extents[2])
    # the handle's top cap lies in the plane of the head's flat underside
    assert handle.bounds[1, 2] == pytest.approx(head.bounds[0, 2], abs=1e-12)
    assert np.all(np.abs(handle.bounds[:, :2]) < np.abs(head.bounds[:, :2]))
    assert head.extents[0] > 3 * head.extents[1]

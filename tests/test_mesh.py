"""Mesh loading: formats, up axis, centring, repair, clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from scdata.mesh import (
    LoadOptions,
    MeshError,
    find_meshes,
    load_mesh,
    object_name_for,
    prepare_mesh,
)

TETRA_OBJ = """mtllib m.mtl
v 0 0 0
v 0.1 0 0
v 0 0.1 0
v 0 0 0.1
usemtl mat
f 1 3 2
f 1 2 4
f 1 4 3
f 2 3 4
"""


@pytest.mark.parametrize("ext", ["ply", "stl", "off", "obj", "glb"])
def test_formats_load_centred_in_metres(tmp_path: Path, ext: str) -> None:
    box = trimesh.creation.box((0.1, 0.2, 0.3))
    box.apply_translation([1.0, 2.0, 3.0])
    path = tmp_path / f"box.{ext}"
    box.export(path)
    lm = load_mesh(path, LoadOptions(up_axis="z"))
    np.testing.assert_allclose(lm.mesh.extents, [0.1, 0.2, 0.3], atol=1e-6)
    np.testing.assert_allclose(lm.mesh.bounds.mean(axis=0), 0, atol=1e-6)
    np.testing.assert_allclose(lm.offset, [-1, -2, -3], atol=1e-6)
    assert lm.watertight and len(lm.sha256) == 64


def test_gltf_is_y_up_by_default(tmp_path: Path) -> None:
    box = trimesh.creation.box((0.1, 0.2, 0.3))  # file coordinates: y extent 0.2, z extent 0.3
    box.export(tmp_path / "b.glb")
    auto = load_mesh(tmp_path / "b.glb")
    assert auto.up_axis == "y"
    # y-up -> z-up: the file's y becomes z, its z becomes -y
    np.testing.assert_allclose(auto.mesh.extents, [0.1, 0.3, 0.2], atol=1e-6)
    box.export(tmp_path / "b.ply")
    assert load_mesh(tmp_path / "b.ply").up_axis == "z"
    scaled = load_mesh(tmp_path / "b.ply", LoadOptions(scale=0.5))
    np.testing.assert_allclose(scaled.mesh.extents, [0.05, 0.1, 0.15], atol=1e-6)


def test_missing_texture_never_fails(tmp_path: Path) -> None:
    (tmp_path / "m.obj").write_text(TETRA_OBJ)
    (tmp_path / "m.mtl").write_text("newmtl mat\nmap_Kd does_not_exist.png\n")
    lm = load_mesh(tmp_path / "m.obj")
    assert len(lm.mesh.faces) == 4 and lm.watertight
    (tmp_path / "m.mtl").unlink()  # even the .mtl missing
    assert len(load_mesh(tmp_path / "m.obj").mesh.faces) == 4


def test_scene_is_flattened(tmp_path: Path) -> None:
    scene = trimesh.Scene()
    scene.add_geometry(
        trimesh.creation.box((0.1, 0.1, 0.1)),
        transform=trimesh.transformations.translation_matrix([0.2, 0, 0]),
    )
    scene.add_geometry(trimesh.creation.icosphere(2, 0.05))
    scene.export(tmp_path / "s.glb")
    lm = load_mesh(tmp_path / "s.glb", LoadOptions(up_axis="z"))
    assert lm.mesh.extents[0] == pytest.approx(0.3, abs=1e-6)  # sphere at 0 (r 0.05) + box at 0.2


def test_repair_merges_and_drops_degenerate() -> None:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0], [1, 0, 0], [2, 0, 0]], float) * 0.1
    f = np.array([[0, 1, 2], [3, 4, 2], [0, 1, 5]])  # duplicate vertices; a zero-area face
    m, report = prepare_mesh(trimesh.Trimesh(v, f, process=False), "t")
    assert len(m.faces) == 1 and len(m.vertices) == 3
    assert report["faces_in"] == 3


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"", "cannot read|empty|no geometry"),
        (b"\x00\xff junk" * 100, "cannot read|empty|no geometry|not a triangle"),
        (b"v 0 0 0\nv 1 0 0\n", "empty|no geometry|not a triangle|cannot read"),
        (b"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "NaN|cannot read"),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "out of range|cannot read|empty"),
        (b"v 0 0 0\nv 2e9 0 0\nv 0 1e9 0\nf 1 2 3\n", "metres"),
    ],
)
def test_bad_meshes_name_the_file(tmp_path: Path, content: bytes, match: str) -> None:
    p = tmp_path / "bad.obj"
    p.write_bytes(content)
    with pytest.raises(MeshError, match=match) as ei:
        load_mesh(p)
    assert "bad.obj" in str(ei.value)


def test_find_meshes_prefers_one_format_per_stem(tmp_path: Path) -> None:
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    (tmp_path / "a").mkdir()
    box.export(tmp_path / "a" / "x_textured.obj")
    box.export(tmp_path / "a" / "x_textured.glb")
    box.export(tmp_path / "y.ply")
    (tmp_path / "notes.txt").write_text("not a mesh")
    found = find_meshes([tmp_path])
    assert [p.name for p in found] == ["x_textured.obj", "y.ply"]
    assert object_name_for(found[0]) == "x"
    with pytest.raises(MeshError, match="no such file"):
        find_meshes([tmp_path / "missing"])
    with pytest.raises(MeshError, match="unsupported"):
        load_mesh(tmp_path / "notes.txt")


def test_generic_file_names_take_the_object_folder() -> None:
    assert object_name_for("ycb/003_cracker_box/google_16k/textured.obj") == "003_cracker_box"
    assert object_name_for("ycb/005_tomato_soup_can/poisson/textured.ply") == "005_tomato_soup_can"
    assert object_name_for("x/006_mustard_bottle_textured.obj") == "006_mustard_bottle"
    assert object_name_for("avocado_poisson_000.ply") == "avocado_poisson_000"


def test_center_choices(tmp_path: Path) -> None:
    # a box off the origin
    box = trimesh.creation.box((0.1, 0.2, 0.3))
    box.apply_translation(
        [0.05, 0.1, 0.15]
    )  # box from 0 to (0.1, 0.2, 0.3): centre (0.05, 0.1, 0.15)
    box.export(tmp_path / "b.ply")
    bbox = load_mesh(tmp_path / "b.ply", LoadOptions(center="bbox"))
    np.testing.assert_allclose(bbox.offset, [-0.05, -0.1, -0.15], atol=1e-9)
    origin = load_mesh(tmp_path / "b.ply", LoadOptions(center="origin"))
    np.testing.assert_allclose(origin.offset, 0.0)
    np.testing.assert_allclose(origin.mesh.bounds, [[0, 0, 0], [0.1, 0.2, 0.3]], atol=1e-9)
    # surface centroid of a box by hand: faces weighted by area = its centre too
    cen = load_mesh(tmp_path / "b.ply", LoadOptions(center="centroid"))
    np.testing.assert_allclose(cen.offset, [-0.05, -0.1, -0.15], atol=1e-9)
    # an L made of two unit-area squares: centroid = mean of the square centres
    sq = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    v = np.vstack([sq, sq + np.array([3.0, 0, 0])])
    f = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    trimesh.Trimesh(v, f, process=False).export(tmp_path / "two.ply")
    two = load_mesh(tmp_path / "two.ply", LoadOptions(center="centroid", up_axis="z"))
    np.testing.assert_allclose(two.offset, [-2.0, -0.5, 0.0], atol=1e-9)
    assert LoadOptions(center=True).center == "bbox"  # type: ignore[arg-type]
    assert LoadOptions(center=False).center == "origin"  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="center must be one of bbox, origin, centroid"):
        LoadOptions(center="middle")  # type: ignore[arg-type]

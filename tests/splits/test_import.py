"""Import of the original Varley layout, on a small tree the test writes (Open3D writes PCD)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from scdata.camera import OPENCV_TO_GAZEBO, transform_points, world_from_camera
from scdata.shard import Shard
from scdata.splits.importers import ImportError_, VarleyImportConfig, import_varley
from scdata.views import protocol_views

o3d = pytest.importorskip("open3d")
N_VIEWS = 3


def write_tree(root: Path, names: list[str], npy: bool = False) -> dict[str, list[np.ndarray]]:
    """``root/<group>/<obj>/pointclouds/...`` + ``meshes/``; returns the camera-frame clouds."""
    clouds: dict[str, list[np.ndarray]] = {}
    for i, n in enumerate(names):
        folder = root / ("ycb" if i == 0 else "grasp_database") / n
        (folder / "pointclouds").mkdir(parents=True)
        (folder / "meshes").mkdir()
        mesh = trimesh.creation.box(extents=(0.1 + 0.02 * i, 0.08, 0.06))
        mesh.export(folder / "meshes" / f"{n}.ply")
        link = np.eye(4)
        link[:3, 3] = (-1.0, 0.0, 0.0)  # the Gazebo camera link: world-aligned, at (-1, 0, 0)
        clouds[n] = []
        for v in protocol_views().views[:N_VIEWS]:
            r, p, y = v.index
            T_wo = v.world_from_object
            cfo = np.linalg.inv(world_from_camera()) @ T_wo
            pts = transform_points(cfo, mesh.sample(500, seed=1))
            pts = pts[pts[:, 2] < np.median(pts[:, 2])].astype(np.float32)  # the near half
            clouds[n].append(pts)
            stored = pts + np.array([0.0, 0.0, -1.0], np.float32)  # Varley's shift
            stem = folder / "pointclouds" / f"_{r}_{p}_{y}_"
            if npy:
                np.save(f"{stem}pc.npy", stored)
            else:
                pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(stored.astype(np.float64)))
                o3d.io.write_point_cloud(f"{stem}pc.pcd", pc)
            np.save(f"{stem}model_pose.npy", T_wo)
            np.save(f"{stem}camera_pose.npy", link)
    return clouds


def test_import_tree(tmp_path: Path) -> None:
    clouds = write_tree(tmp_path / "orig", ["mug", "box2"])
    cfg = VarleyImportConfig(n_surface_points=512, occupancy_resolution=24)
    paths = import_varley(tmp_path / "orig", tmp_path / "shards", cfg)
    assert sorted(p.name for p in paths) == ["box2.h5", "mug.h5"]
    views = protocol_views().views[:N_VIEWS]
    with Shard(tmp_path / "shards" / "mug.h5") as s:
        assert s.source == "ycb" and s.n_views == N_VIEWS
        assert s.view_ids == [v.view_id for v in views]
        for k, v in enumerate(views):
            np.testing.assert_allclose(s.camera_from_object(k), v.camera_from_object(), atol=1e-12)
            np.testing.assert_allclose(s.partial_points(k), clouds["mug"][k], atol=1e-6)
            np.testing.assert_allclose(s.view_angles()[k], v.angles, atol=1e-12)
        assert s.surface_points().shape == (512, 3)
        # gt surface on the box: |coordinate| = half extent on one axis
        half = np.array([0.05, 0.04, 0.03])
        on_face = np.isclose(np.abs(s.surface_points()), half, atol=1e-5).any(axis=1)
        assert on_face.all()
        assert set(s.conventions) == {"varley", "hyperpcr", "hyperpcr_partial"}
        assert s.grid("varley", "partial_surface", 0).sum() > 0
    with Shard(tmp_path / "shards" / "box2.h5") as s:
        assert s.source == "grasp_database"


def test_import_npy_opencv_pose_and_shift(tmp_path: Path) -> None:
    write_tree(tmp_path / "orig", ["a"], npy=True)
    # rewrite the camera poses in the optical frame
    for f in (tmp_path / "orig").rglob("*_camera_pose.npy"):
        np.save(
            f,
            np.load(f, allow_pickle=False)
            @ np.block([[OPENCV_TO_GAZEBO, np.zeros((3, 1))], [np.zeros((1, 3)), 1]]),
        )
    cfg = VarleyImportConfig(
        camera_pose_frame="opencv", n_surface_points=64, occupancy_resolution=16
    )
    import_varley(tmp_path / "orig", tmp_path / "s", cfg)
    with Shard(tmp_path / "s" / "a.h5") as s:
        v = protocol_views().views[0]
        np.testing.assert_allclose(s.camera_from_object(0), v.camera_from_object(), atol=1e-12)
    # no shift: points come back 1 m nearer
    cfg0 = VarleyImportConfig(
        cloud_shift=(0.0, 0.0, 0.0), n_surface_points=64, occupancy_resolution=16
    )
    import_varley(tmp_path / "orig", tmp_path / "s0", cfg0)
    with Shard(tmp_path / "s" / "a.h5") as s, Shard(tmp_path / "s0" / "a.h5") as s0:
        np.testing.assert_allclose(
            s.partial_points(0)[:, 2] - s0.partial_points(0)[:, 2], 1.0, atol=1e-6
        )


def test_import_errors(tmp_path: Path) -> None:
    write_tree(tmp_path / "orig", ["a"])
    pcd = next((tmp_path / "orig").rglob("_0_0_1_pc.pcd"))
    # a valid PCD header with no points (Open3D refuses to write an empty cloud)
    pcd.write_text(
        "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 0\nHEIGHT 1\n"
        "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 0\nDATA ascii\n"
    )
    small = VarleyImportConfig(n_surface_points=64, occupancy_resolution=16)
    with pytest.raises(ImportError_, match=r"_0_0_1_pc.pcd"):
        import_varley(tmp_path / "orig", tmp_path / "s", small)
    assert not (tmp_path / "s").exists() or not list((tmp_path / "s").glob("*.h5"))
    for m in (tmp_path / "orig").rglob("*.ply"):
        m.unlink()
    with pytest.raises(ImportError_, match="no ground-truth mesh"):
        import_varley(tmp_path / "orig", tmp_path / "s", small)
    with pytest.raises(ImportError_, match="no such folder"):
        import_varley(tmp_path / "missing", tmp_path / "s")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ImportError_, match="no <object>/pointclouds"):
        import_varley(tmp_path / "empty", tmp_path / "s")


def test_importer_and_renderer_agree_on_the_object_frame(tmp_path: Path) -> None:
    """The importer keeps the mesh file's origin; `render --center origin` does too, so both
    make the same solid ground truth; the default bbox centring does not."""
    from scdata.mesh import LoadOptions
    from scdata.render.pipeline import ObjectSource, RenderConfig, render_objects

    write_tree(tmp_path / "orig", ["mug"])
    cfg = VarleyImportConfig(n_surface_points=64, occupancy_resolution=16)
    (imported,) = import_varley(tmp_path / "orig", tmp_path / "imp", cfg)
    mesh = tmp_path / "orig" / "ycb" / "mug" / "meshes" / "mug.ply"
    trimesh.load(mesh).apply_translation([0.02, 0.0, 0.01]).export(mesh)  # origin != box centre
    (imported,) = import_varley(tmp_path / "orig", tmp_path / "imp2", cfg)
    src = [ObjectSource("mug", path=str(mesh))]
    for center in ("origin", "bbox"):
        rc = RenderConfig(
            renderer="raycast", views="first:1", occupancy_resolution=16, n_surface_points=64,
            load=LoadOptions(center=center),  # type: ignore[arg-type]
        )  # fmt: skip
        render_objects(src, tmp_path / center, rc, progress=False)
    with Shard(imported) as a, Shard(tmp_path / "origin" / "mug.h5") as b:
        assert a.config["load"]["center"] == b.config["load"]["center"] == "origin"
        assert a.occupancy().spec == b.occupancy().spec
        np.testing.assert_array_equal(a.occupancy().grid, b.occupancy().grid)
        origin_spec = b.occupancy().spec
    with Shard(tmp_path / "bbox" / "mug.h5") as c:
        assert c.config["load"]["center"] == "bbox"
        np.testing.assert_allclose(
            c.object_attrs()["center_offset"], [-0.02, 0.0, -0.01], atol=1e-9
        )
        assert c.occupancy().spec.origin != origin_spec.origin

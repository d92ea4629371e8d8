"""Renderer backends: analytic sphere and box depths; all available backends agree."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import trimesh

from scdata.camera import Intrinsics, backproject_depth
from scdata.render.backends import RaycastRenderer, egl_available, osmesa_available
from scdata.views import rpy_matrix

K = Intrinsics.kinect()


def pose_at(distance: float, rotation: np.ndarray | None = None) -> np.ndarray:
    """camera_from_object: object centre on the optical axis at ``distance`` m."""
    T = np.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation
    T[2, 3] = distance
    return T


def analytic_sphere_depth(r: float, d: float) -> np.ndarray:
    """z-depth of a sphere of radius r centred at (0, 0, d) through every pixel centre (0 = miss)."""
    rays = K.pixel_rays()  # z = 1 directions
    a = (rays**2).sum(-1)
    b = -2 * d * rays[..., 2]
    c = d * d - r * r
    disc = b * b - 4 * a * c
    t = np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), 0.0)
    return t  # t multiplies a z = 1 ray, so t is the z-depth


@pytest.mark.parametrize("distance", [0.6, 1.0, 1.5])
def test_raycast_sphere_matches_analytic_depth(
    sphere_mesh: trimesh.Trimesh, distance: float
) -> None:
    r = RaycastRenderer(K)
    r.set_mesh(sphere_mesh)
    depth = r.render_depth(pose_at(distance))
    ref = analytic_sphere_depth(0.1, distance)
    both = (depth > 0) & (ref > 0)
    # Silhouette pixels may differ where the tessellation cuts inside the true sphere.
    assert ((depth > 0) != (ref > 0)).mean() < 0.001
    assert both.sum() > 1000
    # Away from grazing incidence (where a facet's 4e-6 m sagitta is amplified by 1/cos) the
    # depth is exact to 1e-4 m; over all pixels the median error is far below that.
    rays = K.pixel_rays()
    hit = rays * ref[..., None]
    normal = (hit - [0, 0, distance]) / 0.1
    cos = -(normal * rays).sum(-1) / np.linalg.norm(rays, axis=-1)
    frontal = both & (cos > 0.3)
    assert frontal.sum() > 0.8 * both.sum()
    assert np.abs(depth[frontal] - ref[frontal]).max() < 1e-4
    assert np.median(np.abs(depth[both] - ref[both])) < 1e-5
    pts = backproject_depth(np.where(frontal, depth, 0), K).astype(np.float64)
    radial = np.linalg.norm(pts - [0, 0, distance], axis=1)
    assert np.abs(radial - 0.1).max() < 1e-4


def test_box_shows_visible_faces_only() -> None:
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    r = RaycastRenderer(K)
    r.set_mesh(box)
    # Face-on: only the front face (z = 1 - 0.05) is visible.
    pts = backproject_depth(r.render_depth(pose_at(1.0)), K)
    assert len(pts) > 1000
    np.testing.assert_allclose(pts[:, 2], 0.95, atol=1e-5)
    # Rotated 45 degrees about the camera's y axis: two faces seen, none of the back ones.
    R = rpy_matrix(0.0, np.pi / 4, 0.0)
    T = pose_at(1.0, R)
    pts = backproject_depth(r.render_depth(T), K).astype(np.float64)
    local = (pts - T[:3, 3]) @ R  # into the box frame
    on_face = np.isclose(np.abs(local), 0.05, atol=1e-5)
    assert on_face.any(axis=1).all(), "every point lies on a face of the box"
    # faces facing the camera: normal . (camera - point) > 0  ->  in the box frame, the camera
    # is at -R^T t; visible faces are those whose outward normal points towards it.
    cam_local = -(R.T @ T[:3, 3])
    for axis in range(3):
        for sign in (-1, 1):
            on = np.isclose(local[:, axis], sign * 0.05, atol=1e-5)
            if on.any():
                assert sign * cam_local[axis] > 0.05, (
                    f"a back face ({sign:+d} axis {axis}) is visible"
                )
    assert (
        len(
            {
                (a, s)
                for a in range(3)
                for s in (-1, 1)
                if np.isclose(local[:, a], s * 0.05, atol=1e-5).sum() > 50
            }
        )
        == 2
    )


_GL_SCRIPT = textwrap.dedent(
    """
    import json, sys
    import numpy as np, trimesh
    from scdata.camera import Intrinsics
    from scdata.render.backends import PyrenderRenderer
    backend, out = sys.argv[1], sys.argv[2]
    mesh = trimesh.util.concatenate(
        [trimesh.creation.icosphere(subdivisions=5, radius=0.1), trimesh.creation.box((0.12, 0.05, 0.3))]
    )
    poses = json.loads(sys.argv[3])
    r = PyrenderRenderer(Intrinsics.kinect(), backend)
    r.set_mesh(mesh)
    np.save(out, np.stack([r.render_depth(np.asarray(T)) for T in poses]))
    """
)


def _test_poses() -> list[np.ndarray]:
    out = []
    for ang in [(0.0, 0.0, 0.0), (0.6, -0.97, 1.2), (2.4, 0.83, 4.2)]:
        out.append(pose_at(1.0, rpy_matrix(*ang)))
    return out


def _scene_mesh() -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(subdivisions=5, radius=0.1)
    return trimesh.util.concatenate([mesh, trimesh.creation.box((0.12, 0.05, 0.3))])


@pytest.mark.parametrize("backend", ["osmesa", "egl"])
def test_gl_backends_agree_with_raycast(backend: str, tmp_path: Path) -> None:
    ok, why = osmesa_available() if backend == "osmesa" else egl_available()
    if not ok:
        pytest.skip(why)
    poses = _test_poses()
    out = tmp_path / f"{backend}.npy"
    # One GL platform per process: each GL backend renders in its own interpreter.
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            _GL_SCRIPT,
            backend,
            str(out),
            json.dumps([T.tolist() for T in poses]),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    if proc.returncode != 0 and "cannot create a GL context" in proc.stderr:
        pytest.skip(f"{backend}: no usable GL context here: {proc.stderr.strip()[-300:]}")
    assert proc.returncode == 0, proc.stderr
    gl = np.load(out, allow_pickle=False)
    rc = RaycastRenderer(K)
    rc.set_mesh(_scene_mesh())
    for i, T in enumerate(poses):
        ref = rc.render_depth(T)
        both = (gl[i] > 0) & (ref > 0)
        assert both.sum() > 1000
        assert np.median(np.abs(gl[i][both] - ref[both])) <= 1e-4
        assert ((gl[i] > 0) != (ref > 0)).mean() <= 0.005

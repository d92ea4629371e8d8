"""Camera intrinsics, back-projection and frame conversions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from scdata.camera import (
    OPENCV_TO_GAZEBO,
    OPENCV_TO_OPENGL,
    Intrinsics,
    backproject_depth,
    project_points,
    world_from_camera,
)


def test_kinect_intrinsics() -> None:
    K = Intrinsics.kinect()
    assert (K.width, K.height) == (640, 480)
    assert math.isclose(K.fx, 320 / math.tan(0.5235), rel_tol=1e-6)
    assert math.isclose(K.fx, 554.4, abs_tol=0.3) and K.fx == K.fy
    assert (K.cx, K.cy) == (320.0, 240.0)
    assert Intrinsics.from_dict(K.to_dict()) == K


def test_backprojection_round_trip() -> None:
    K = Intrinsics(500.0, 520.0, 31.5, 24.0, 64, 48)
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.5, 2.0, (48, 64)).astype(np.float32)
    depth[rng.random((48, 64)) < 0.2] = 0
    pts = backproject_depth(depth, K)
    assert len(pts) == (depth > 0).sum()
    uv = project_points(pts, K)
    vv, uu = np.nonzero(depth > 0)
    np.testing.assert_allclose(uv[:, 0], uu + 0.5, atol=1e-3)
    np.testing.assert_allclose(uv[:, 1], vv + 0.5, atol=1e-3)
    np.testing.assert_allclose(pts[:, 2], depth[depth > 0])
    with pytest.raises(ValueError, match="depth shape"):
        backproject_depth(np.zeros((3, 3)), K)


def test_frame_conversions() -> None:
    fwd = np.array([0, 0, 1.0])  # OpenCV: forward
    np.testing.assert_allclose(OPENCV_TO_OPENGL @ fwd, [0, 0, -1])  # OpenGL looks along -z
    np.testing.assert_allclose(OPENCV_TO_GAZEBO @ fwd, [1, 0, 0])  # Gazebo: x forward
    np.testing.assert_allclose(OPENCV_TO_GAZEBO @ [0, -1.0, 0], [0, 0, 1])  # image up = z up
    np.testing.assert_allclose(OPENCV_TO_GAZEBO @ [-1.0, 0, 0], [0, 1, 0])  # image left = y left
    T = world_from_camera()
    np.testing.assert_allclose(T[:3, 3], [-1, 0, 0])
    np.testing.assert_allclose(T[:3, :3] @ fwd, [1, 0, 0])  # looks along world +x
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)


def test_bad_intrinsics() -> None:
    with pytest.raises(ValueError, match="fx/fy"):
        Intrinsics(0, 1, 0, 0, 10, 10)
    with pytest.raises(ValueError, match="znear"):
        Intrinsics(1, 1, 0, 0, 10, 10, znear=2, zfar=1)

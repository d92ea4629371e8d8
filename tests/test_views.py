"""The 726 protocol views: count, order, angles, index triplets (PROTOCOL.md section 2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from scdata.render import protocol_views
from scdata.views import random_views, rpy_matrix, view_set_from_spec


def test_protocol_views_count_order_angles() -> None:
    vs = protocol_views()
    assert len(vs) == 726
    rolls = np.arange(0, 2 * math.pi, 0.6)
    pitches = np.arange(-math.pi / 2, math.pi / 2, 0.6)
    assert len(rolls) == 11 and len(pitches) == 6
    np.testing.assert_allclose(
        pitches, [-1.5708, -0.9708, -0.3708, 0.2292, 0.8292, 1.4292], atol=1e-4
    )
    k = 0
    for i, r in enumerate(rolls):
        for j, p in enumerate(pitches):
            for m, y in enumerate(rolls):
                v = vs[k]
                assert v.index == (i, j, m)
                assert v.view_id == f"{i}_{j}_{m}"
                assert v.angles == (r, p, y)
                k += 1
    assert vs[0].view_id == "0_0_0" and vs[1].view_id == "0_0_1" and vs[11].view_id == "0_1_0"
    assert vs[725].view_id == "10_5_10"
    assert len(set(vs.ids())) == 726


def test_rpy_is_fixed_axis_zyx() -> None:
    r, p, y = 0.3, -0.9708, 2.4
    R = rpy_matrix(r, p, y)
    ref = Rotation.from_euler("xyz", [r, p, y]).as_matrix()  # extrinsic x, then y, then z
    np.testing.assert_allclose(R, ref, atol=1e-12)
    Rz = Rotation.from_euler("z", y).as_matrix()
    Ry = Rotation.from_euler("y", p).as_matrix()
    Rx = Rotation.from_euler("x", r).as_matrix()
    np.testing.assert_allclose(R, Rz @ Ry @ Rx, atol=1e-12)


def test_camera_from_object_puts_object_at_one_metre() -> None:
    v = protocol_views()[0]
    T = v.camera_from_object()
    # the object origin sits 1 m straight ahead of the camera (OpenCV: +z)
    np.testing.assert_allclose(T[:3, 3], [0, 0, 1], atol=1e-12)
    # world +z (up) points to image up = camera -y, for the identity orientation
    Ti = protocol_views()[0].world_from_object
    assert np.allclose(Ti[:3, :3], rpy_matrix(*v.angles))


def test_custom_view_sets() -> None:
    so3 = random_views(50, seed=3)
    assert len(so3) == 50 and so3.ids()[0] == "s0"
    again = random_views(50, seed=3)
    np.testing.assert_array_equal(so3.angles(), again.angles())
    for v in so3.views[:5]:
        R = v.rotation
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert len(view_set_from_spec("grid:1.2")) == 6 * 3 * 6
    assert len(view_set_from_spec("every:10")) == 73
    assert view_set_from_spec("first:5").ids() == protocol_views().ids()[:5]
    with pytest.raises(ValueError, match="bad view-set spec"):
        view_set_from_spec("nonsense:3")

"""View sets: the 726 rotated views of the published protocol, and custom ones.

A view is an orientation of the object at the world origin, seen by the fixed camera of
:func:`scdata.camera.world_from_camera`. Orientations follow Gazebo / KDL ``RPY``: fixed axes,
``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``. The protocol grid is

* roll  in ``arange(0, 2 pi, 0.6)``   (11 values)
* pitch in ``arange(-pi/2, pi/2, 0.6)`` (6 values: -1.5708 ... 1.4292)
* yaw   in ``arange(0, 2 pi, 0.6)``   (11 values)

in the original order (roll outer, pitch, yaw inner), 11 x 6 x 11 = 726 views, and each view is
named by the *indices* of its three angles, ``"{r}_{p}_{y}"``, as the original files were
(``_{r}_{p}_{y}_pc.pcd``). A sample id is ``"<object>/<view id>"`` everywhere in scdata.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from scdata.camera import DEFAULT_CAMERA_POSITION, world_from_camera
from scdata.limits import limit, over_limit

PROTOCOL_STEP = 0.6


def rpy_matrix(roll: float, pitch: float, yaw: float) -> NDArray[np.float64]:
    """Fixed-axis roll-pitch-yaw rotation ``Rz(yaw) Ry(pitch) Rx(roll)`` (KDL ``Rotation.RPY``)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


@dataclass(frozen=True)
class View:
    """One object orientation.

    ``index`` is the (roll, pitch, yaw) index triplet of a grid view set (for a random SO(3)
    set: ``(k, 0, 0)``); ``view_id`` is the name used in sample ids; ``angles`` are radians.
    """

    view_id: str
    index: tuple[int, int, int]
    angles: tuple[float, float, float]

    @property
    def rotation(self) -> NDArray[np.float64]:
        """3 x 3 rotation of the object in the world (object frame -> world frame)."""
        return rpy_matrix(*self.angles)

    @property
    def world_from_object(self) -> NDArray[np.float64]:
        """4 x 4 model pose (the original ``_model_pose.npy``): rotation about the origin."""
        T = np.eye(4)
        T[:3, :3] = self.rotation
        return T

    def camera_from_object(
        self, camera_position: tuple[float, float, float] = DEFAULT_CAMERA_POSITION
    ) -> NDArray[np.float64]:
        """4 x 4 transform taking object-frame points into the camera (OpenCV) frame."""
        return np.linalg.inv(world_from_camera(camera_position)) @ self.world_from_object


@dataclass(frozen=True)
class ViewSet:
    """An ordered set of views with a name that says how it was made (stored in shards)."""

    name: str
    views: tuple[View, ...]

    def __len__(self) -> int:
        return len(self.views)

    def __iter__(self) -> Iterator[View]:
        return iter(self.views)

    def __getitem__(self, i: int) -> View:
        return self.views[i]

    def ids(self) -> list[str]:
        return [v.view_id for v in self.views]

    def indices(self) -> NDArray[np.int16]:
        return np.array([v.index for v in self.views], dtype=np.int16).reshape(-1, 3)

    def angles(self) -> NDArray[np.float64]:
        return np.array([v.angles for v in self.views], dtype=np.float64).reshape(-1, 3)


def _arange(start: float, stop: float, step: float) -> NDArray[np.float64]:
    # np.arange with float steps is what the original scripts used; keep it for bit-equal angles.
    return np.arange(start, stop, step)


def grid_view_count(step: float) -> int:
    """How many views :func:`grid_views` makes for ``step`` (computed without making them)."""
    if step < 1e-3:  # arange would allocate; the count is what matters
        return math.ceil(2 * math.pi / step) ** 2 * math.ceil(math.pi / step)
    return len(_arange(0.0, 2 * math.pi, step)) ** 2 * len(_arange(-math.pi / 2, math.pi / 2, step))


def grid_views(step: float = PROTOCOL_STEP) -> ViewSet:
    """The roll/pitch/yaw grid of the protocol with angle step ``step`` (radians)."""
    if not (step > 0 and math.isfinite(step)):
        raise ValueError(f"grid_views: step must be a positive number of radians, got {step}")
    n = grid_view_count(step)
    if n > limit("views"):
        raise over_limit("views", n, f"grid_views: step {step!r}: the number of views")
    rolls = _arange(0.0, 2 * math.pi, step)
    pitches = _arange(-math.pi / 2, math.pi / 2, step)
    yaws = _arange(0.0, 2 * math.pi, step)
    views = [
        View(f"{i}_{j}_{k}", (i, j, k), (float(r), float(p), float(y)))
        for i, r in enumerate(rolls)
        for j, p in enumerate(pitches)
        for k, y in enumerate(yaws)
    ]
    name = "protocol" if step == PROTOCOL_STEP else f"grid(step={step!r})"
    return ViewSet(name, tuple(views))


def protocol_views() -> ViewSet:
    """The 726 views of the published protocol in the original order (roll, pitch, yaw inner)."""
    return grid_views(PROTOCOL_STEP)


def random_views(n: int, seed: int = 0) -> ViewSet:
    """``n`` rotations uniform on SO(3) (seeded), expressed as fixed-axis RPY angles."""
    if n <= 0:
        raise ValueError(f"random_views: n must be positive, got {n}")
    if n > limit("views"):
        raise over_limit("views", n, "random_views: the number of views")
    rot = Rotation.random(n, random_state=np.random.default_rng(seed))
    # scipy's extrinsic "xyz" Euler angles are exactly fixed-axis roll, pitch, yaw.
    eul = rot.as_euler("xyz")
    views = [
        View(f"s{k}", (k, 0, 0), (float(a[0]), float(a[1]), float(a[2]))) for k, a in enumerate(eul)
    ]
    return ViewSet(f"so3(n={n},seed={seed})", tuple(views))


def subset(views: ViewSet, ids: Sequence[str]) -> ViewSet:
    """The views of ``views`` whose ids are in ``ids``, in the original order."""
    wanted = set(ids)
    unknown = wanted - set(views.ids())
    if unknown:
        raise ValueError(f"subset: unknown view ids {sorted(unknown)[:10]}")
    return ViewSet(
        f"{views.name}[subset {len(wanted)}]", tuple(v for v in views if v.view_id in wanted)
    )


def view_set_from_spec(spec: str) -> ViewSet:
    """Parse a view-set spec: ``protocol``, ``grid:STEP``, ``so3:N[:SEED]``, ``first:N`` (the first N protocol views), ``every:K`` (every K-th protocol view)."""
    s = spec.strip()
    if s == "protocol":
        return protocol_views()
    kind, _, rest = s.partition(":")
    try:
        if kind == "grid":
            return grid_views(float(rest))
        if kind == "so3":
            n, _, seed = rest.partition(":")
            return random_views(int(n), int(seed) if seed else 0)
        if kind == "first":
            pv = protocol_views()
            count = int(rest)
            if not 1 <= count <= len(pv):
                raise ValueError(f"first:N takes N in 1..{len(pv)} (the protocol's views)")
            return ViewSet(f"protocol[:{count}]", pv.views[:count])
        if kind == "every":
            pv = protocol_views()
            k = int(rest)
            if not 1 <= k <= len(pv):
                raise ValueError(f"every:K takes K in 1..{len(pv)}")
            return ViewSet(f"protocol[::{k}]", pv.views[::k])
    except ValueError as e:
        raise ValueError(f"bad view-set spec {spec!r}: {e}") from None
    raise ValueError(
        f"bad view-set spec {spec!r}: expected protocol, grid:STEP, so3:N[:SEED], first:N or "
        "every:K"
    )

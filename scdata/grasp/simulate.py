"""Executing a planned grasp on the ground-truth object in MuJoCo, in the view's camera frame.

The scene is the view's camera frame (OpenCV: x right, y down, z forward, metres): the object
(the ground truth's convex pieces, :mod:`scdata.grasp.decompose`) sits at its pose
``camera_from_object``, where the camera saw it; there is no table. Gravity points along the
camera's +y (image down): the protocol's camera is level (it looks along the world's +x with z
up), so image-down is world-down. A trial:

1. **Approach** (kinematic): the open gripper moves along its approach axis from
   ``approach_distance`` back to the grasp pose in steps of ``approach_step``; any contact with
   the object deeper than ``approach_tolerance`` is ``collision_on_approach``. The object is
   held where it was seen.
2. **Close** (dynamic, no gravity): the coupled fingers close with ``grip_force`` per finger at
   the gripper's closing speed for ``close_time``; the object is free and may be pushed. If the
   two pads do not both touch the object: ``no_contact``.
3. **Release and shake**: gravity is switched on for ``hold_time``; then the shake: each phase
   ``(axis, acceleration, duration)`` accelerates the gripper along its own ``x`` / ``y`` / ``z``
   axis. The gripper stays put and the object feels the inertial force instead (gravity becomes
   ``g - a``: exact for translations, as the shake is in the gripper's frame); then
   ``settle_time`` under gravity alone. If the pads do not both still touch the object at the
   end: ``slipped``; else ``success``.

A non-finite state (the solver diverged) is ``sim_unstable``. MuJoCo is deterministic on one
machine: the same trial gives the same numbers.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from scdata.grasp.decompose import ObjectBody
from scdata.grasp.gripper import GripperSpec, gripper_actuation_mjcf, gripper_mjcf

OUTCOMES = (
    "success",
    "collision_on_approach",
    "no_contact",
    "slipped",
    "no_candidate",
    "sim_unstable",
)
G = 9.81

#: The default shake: ``(gripper axis, acceleration m/s^2, seconds)`` phases, up and down the
#: approach axis, then both ways across the pads, at about one g.
DEFAULT_SHAKE: tuple[tuple[str, float, float], ...] = (
    ("z", 10.0, 0.2),
    ("z", -10.0, 0.2),
    ("y", 10.0, 0.2),
    ("y", -10.0, 0.2),
)


@dataclass(frozen=True)
class SimConfig:
    """How a grasp is executed (see the module docstring). ``friction``: the sliding friction
    coefficient of the pad-object contact (default 0.75, a rubber pad on cardboard or plastic,
    order 0.5-1); ``torsional_friction`` (metres: friction torque per newton about the contact
    normal, ~ the pads' contact-patch radius times ``friction``) and ``rolling_friction``;
    ``timestep`` in seconds; ``gravity`` in the camera frame (m/s^2)."""

    friction: float = 0.75
    torsional_friction: float = 0.005
    rolling_friction: float = 0.0001
    timestep: float = 0.002
    approach_distance: float = 0.10
    approach_step: float = 0.002
    approach_tolerance: float = 0.001
    close_time: float = 0.6
    hold_time: float = 0.3
    shake: tuple[tuple[str, float, float], ...] = DEFAULT_SHAKE
    settle_time: float = 0.2
    gravity: tuple[float, float, float] = (0.0, G, 0.0)

    def __post_init__(self) -> None:
        if not (self.friction >= 0 and math.isfinite(self.friction)):
            raise ValueError(f"SimConfig: friction must be >= 0, got {self.friction}")
        for k in ("timestep", "approach_step"):
            if not getattr(self, k) > 0:
                raise ValueError(f"SimConfig: {k} must be > 0")
        if self.timestep > 0.002:
            raise ValueError(
                "SimConfig: timestep above 0.002 s makes the stiff pad contacts unstable"
            )
        for k in (
            "approach_distance",
            "approach_tolerance",
            "close_time",
            "hold_time",
            "settle_time",
        ):
            if not getattr(self, k) >= 0:
                raise ValueError(f"SimConfig: {k} must be >= 0")
        for ph in self.shake:
            if len(ph) != 3 or ph[0] not in ("x", "y", "z") or not ph[2] >= 0:
                raise ValueError(
                    f"SimConfig: shake phases are (axis x|y|z, m/s^2, seconds), got {ph}"
                )

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["shake"] = [list(p) for p in self.shake]
        d["gravity"] = list(self.gravity)
        d["units"] = "metres, seconds, m/s^2 (gravity and shake); shake axes in the gripper frame"
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SimConfig:
        kw = {k: v for k, v in d.items() if k in cls.__dataclass_fields__}
        if "shake" in kw:
            kw["shake"] = tuple((str(a), float(b), float(c)) for a, b, c in kw["shake"])
        if "gravity" in kw:
            kw["gravity"] = tuple(float(x) for x in kw["gravity"])
        return cls(**kw)


@dataclass
class TrialResult:
    """One executed grasp: ``outcome`` (one of :data:`OUTCOMES`), ``success``, the achieved
    contact points on the two pads (camera frame, NaN where a pad touched nothing; mean contact
    position per pad after closing), ``opening`` after closing (m), the object's displacement
    relative to the gripper from after closing to the end (m), and where the approach collided
    (camera frame; NaN if it did not)."""

    outcome: str
    success: bool
    achieved_contacts: NDArray[np.float64] = field(default_factory=lambda: np.full((2, 3), np.nan))
    opening: float = float("nan")
    displacement: float = float("nan")
    collision_point: NDArray[np.float64] = field(default_factory=lambda: np.full(3, np.nan))


def _f(v: float) -> str:
    return repr(float(v))


def _arr(a: NDArray[Any]) -> str:
    return " ".join(
        repr(float(x)) if isinstance(x, float | np.floating) else str(int(x))
        for x in np.asarray(a).ravel()
    )


def scene_mjcf(body: ObjectBody, gripper: GripperSpec, cfg: SimConfig) -> str:
    """The MJCF scene of one object and the gripper (the world frame is the camera frame)."""
    fr = (cfg.friction, cfg.torsional_friction, cfg.rolling_friction)
    contact = {"solref": "0.004 1", "solimp": "0.95 0.99 0.001", "margin": "0"}
    assets = []
    geoms = []
    frs = " ".join(_f(x) for x in fr)
    for i, (v, f) in enumerate(body.pieces):
        assets.append(f'    <mesh name="piece{i}" vertex="{_arr(v)}" face="{_arr(f)}"/>\n')
        geoms.append(
            f'      <geom name="piece{i}" type="mesh" mesh="piece{i}" contype="0" conaffinity="1" '
            f'condim="4" friction="{frs}" solref="0.004 1" solimp="0.95 0.99 0.001" margin="0"/>\n'
        )
    I = body.inertia
    full = f"{_f(I[0, 0])} {_f(I[1, 1])} {_f(I[2, 2])} {_f(I[0, 1])} {_f(I[0, 2])} {_f(I[1, 2])}"
    return (
        f'<mujoco model="scdata_grasp_{body.name}">\n'
        '  <compiler angle="radian" inertiafromgeom="auto" boundmass="1e-6" boundinertia="1e-12"/>\n'
        f'  <option timestep="{_f(cfg.timestep)}" gravity="0 0 0" integrator="implicitfast" '
        'cone="elliptic" impratio="10"/>\n'
        '  <size memory="32M"/>\n'
        "  <asset>\n" + "".join(assets) + "  </asset>\n"
        "  <worldbody>\n"
        + gripper_mjcf(gripper, fr, contact)
        + '    <body name="object" pos="0 0 0">\n'
        '      <freejoint name="object"/>\n'
        f'      <inertial pos="{_arr(body.com)}" mass="{_f(body.mass)}" fullinertia="{full}"/>\n'
        + "".join(geoms)
        + "    </body>\n"
        "  </worldbody>\n" + gripper_actuation_mjcf(gripper) + "</mujoco>\n"
    )


class GraspSimulator:
    """One compiled MuJoCo scene per object; :meth:`run` executes one grasp on it."""

    def __init__(
        self, body: ObjectBody, gripper: GripperSpec | None = None, config: SimConfig | None = None
    ) -> None:
        import mujoco

        self._mj = mujoco
        self.body = body
        self.gripper = gripper or GripperSpec()
        self.config = config or SimConfig()
        self.xml = scene_mjcf(body, self.gripper, self.config)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        name = mujoco.mjtObj
        self._pad = [mujoco.mj_name2id(m, name.mjOBJ_GEOM, n) for n in ("finger_neg", "finger_pos")]
        self._palm = mujoco.mj_name2id(m, name.mjOBJ_GEOM, "palm")
        self._gripper_geoms = {*self._pad, self._palm}
        obj = mujoco.mj_name2id(m, name.mjOBJ_BODY, "object")
        self._obj_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == obj}
        self._qadr = [
            m.jnt_qposadr[mujoco.mj_name2id(m, name.mjOBJ_JOINT, n)]
            for n in ("finger_neg", "finger_pos")
        ]
        self._oq = m.jnt_qposadr[mujoco.mj_name2id(m, name.mjOBJ_JOINT, "object")]
        self._obj_body = obj

    # -- state ------------------------------------------------------------------------------
    def _reset(
        self,
        camera_from_object: NDArray[np.float64],
        R: NDArray[np.float64],
        p: NDArray[np.float64],
    ) -> None:
        mj, m, d = self._mj, self.model, self.data
        mj.mj_resetData(m, d)
        q = np.empty(4)
        mj.mju_mat2Quat(
            q, np.ascontiguousarray(camera_from_object[:3, :3], dtype=np.float64).ravel()
        )
        d.qpos[self._oq : self._oq + 3] = camera_from_object[:3, 3]
        d.qpos[self._oq + 3 : self._oq + 7] = q
        for a in self._qadr:
            d.qpos[a] = 0.0
        self._set_gripper(R, p)
        m.opt.gravity[:] = 0.0

    def _set_gripper(self, R: NDArray[np.float64], p: NDArray[np.float64]) -> None:
        q = np.empty(4)
        self._mj.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).ravel())
        self.data.mocap_pos[0] = p
        self.data.mocap_quat[0] = q

    def _contacts(self) -> list[tuple[int, float, NDArray[np.float64]]]:
        """(gripper geom, distance, position) of every gripper-object contact."""
        d = self.data
        out = []
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in self._gripper_geoms and g2 in self._obj_geoms:
                out.append((g1, float(c.dist), np.array(c.pos)))
            elif g2 in self._gripper_geoms and g1 in self._obj_geoms:
                out.append((g2, float(c.dist), np.array(c.pos)))
        return out

    def _pad_contacts(self) -> NDArray[np.float64]:
        pts = np.full((2, 3), np.nan)
        cs = self._contacts()
        for k, g in enumerate(self._pad):
            mine = [pos for gg, dist, pos in cs if gg == g and dist <= 0.0005]
            if mine:
                pts[k] = np.mean(mine, axis=0)
        return pts

    def _steps(self, seconds: float) -> bool:
        n = round(seconds / self.config.timestep)
        mj, m, d = self._mj, self.model, self.data
        for _ in range(n):
            mj.mj_step(m, d)
        return bool(np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all())

    def _object_in_gripper(
        self, R: NDArray[np.float64], p: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        return R.T @ (np.array(self.data.xpos[self._obj_body]) - p)

    # -- one trial --------------------------------------------------------------------------
    def run(
        self,
        camera_from_object: NDArray[np.float64],
        rotation: NDArray[np.float64],
        center: NDArray[np.float64],
    ) -> TrialResult:
        """Execute the grasp ``(rotation, center)`` (gripper frame -> camera frame: columns of
        ``rotation`` are the gripper's x / y / z axes; ``center`` its tool centre point) on the
        object posed by ``camera_from_object``."""
        mj, m, d, cfg = self._mj, self.model, self.data, self.config
        R = np.asarray(rotation, np.float64)
        c = np.asarray(center, np.float64)
        T = np.asarray(camera_from_object, np.float64)
        self._reset(T, R, c)
        # 1. approach, kinematic
        n = max(1, math.ceil(cfg.approach_distance / cfg.approach_step))
        for s in np.linspace(cfg.approach_distance, 0.0, n + 1):
            self._set_gripper(R, c - R[:, 2] * s)
            mj.mj_kinematics(m, d)
            mj.mj_collision(m, d)
            hit = [pos for _, dist, pos in self._contacts() if dist < -cfg.approach_tolerance]
            if hit:
                return TrialResult(
                    "collision_on_approach", False, collision_point=np.asarray(hit[0])
                )
        self._set_gripper(R, c)
        mj.mj_forward(m, d)
        # 2. close without gravity
        d.ctrl[0] = self.gripper.grip_force
        if not self._steps(cfg.close_time):
            return TrialResult("sim_unstable", False)
        mj.mj_forward(m, d)
        pads = self._pad_contacts()
        opening = float(self.gripper.max_opening - d.qpos[self._qadr[0]] - d.qpos[self._qadr[1]])
        if np.isnan(pads).any():
            return TrialResult("no_contact", False, achieved_contacts=pads, opening=opening)
        start = self._object_in_gripper(R, c)
        # 3. release under gravity, shake, settle
        g = np.asarray(cfg.gravity, np.float64)
        m.opt.gravity[:] = g
        ok = self._steps(cfg.hold_time)
        axes = {"x": R[:, 0], "y": R[:, 1], "z": R[:, 2]}
        for axis, acc, secs in cfg.shake:
            if not ok:
                break
            m.opt.gravity[:] = g - axes[axis] * acc
            ok = self._steps(secs)
        if ok:
            m.opt.gravity[:] = g
            ok = self._steps(cfg.settle_time)
        if not ok:
            return TrialResult("sim_unstable", False, achieved_contacts=pads, opening=opening)
        mj.mj_forward(m, d)
        end_pads = self._pad_contacts()
        moved = float(np.linalg.norm(self._object_in_gripper(R, c) - start))
        held = not np.isnan(end_pads).any()
        return TrialResult(
            "success" if held else "slipped",
            held,
            achieved_contacts=pads,
            opening=opening,
            displacement=moved,
        )

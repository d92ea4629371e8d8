"""Executing a planned grasp on the ground-truth object in MuJoCo, in the view's camera frame.

The scene is the view's camera frame (OpenCV: x right, y down, z forward, metres): the object
(the ground truth's convex pieces, :mod:`scdata.grasp.decompose`) sits at its pose
``camera_from_object``, where the camera saw it. Gravity is world ``-z``, the camera's ``+y``
(the protocol's camera is level, :mod:`scdata.grasp.scene`). With ``support="plane"`` (the
default) the object stands on a table: a static plane normal to world up at the object's
lowest point in this view (:func:`scdata.grasp.scene.support_plane`); ``"none"``: no table. The
gripper's housing is a heavy free body whose pose and velocity the simulator prescribes every
step (a robot arm's position control: contacts push the object, never the hand), its fingers
close under their own force. A trial:

1. **Approach** (kinematic): the open gripper moves along its approach axis from
   ``approach_distance`` back to the grasp pose in steps of ``approach_step``; any contact with
   the object or the table deeper than ``approach_tolerance`` is ``collision_on_approach``
   (fingers or housing through the table included). The object is held where it was seen.
2. **Close** (dynamic, no gravity, the hand still): the coupled fingers close with
   ``grip_force`` per finger at the gripper's closing speed for ``close_time``; the object is
   free and may be pushed (and pushed against the table). If the two pads do not both touch the
   object: ``no_contact``.
3. **Lift, shake, settle** (gravity on): the hand rises ``lift_height`` along world up in
   ``lift_time`` (a minimum-jerk profile, at rest at both ends); then the shake, ACRONYM-like
   (Eppner et al. 2021: lift, then shake the hand), in the hand's own axes: each phase
   ``(kind, axis, amplitude, frequency)`` is one period of ``amplitude x sin(2 pi f t)`` under a
   Hann window ``(1 - cos(2 pi f t)) / 2`` (starting and ending at rest; the peak excursion is
   0.65 x ``amplitude``), a translation along (``translate``, metres) or a rotation about the
   tool centre point around (``rotate``, degrees) the gripper's ``x`` (closing), ``y`` (across
   the pads) or ``z`` (approach) axis. Default: 2 cm along z, 2 cm along y, 10 degrees about x,
   10 degrees about y, at 2 Hz (peak accelerations ~ 3 m/s^2 and ~ 25 rad/s^2); then
   ``settle_time`` still. An object that left the fingers (the pads do not both touch it) or
   that did not rise with the hand (its centre lifted by less than half of ``lift_height``)
   has ``slipped``; else ``success``.

A non-finite state (the solver diverged) is ``sim_unstable``. MuJoCo is deterministic on one
machine: the same trial gives the same numbers.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from scdata.bounds import bounded, check_bounds
from scdata.grasp.decompose import ObjectBody
from scdata.grasp.gripper import GripperSpec, gripper_actuation_mjcf, gripper_mjcf
from scdata.grasp.scene import SUPPORTS, WORLD_UP_CAMERA, SupportPlane, support_plane

OUTCOMES = (
    "success",
    "collision_on_approach",
    "no_contact",
    "slipped",
    "no_candidate",
    "sim_unstable",
)
G = 9.81

#: The default shake: ``(kind, gripper axis, amplitude, Hz)`` phases, one Hann-windowed period
#: each (module docstring): along the approach axis, across the pads, about the closing axis,
#: about the across-pads axis. Amplitudes: metres for ``translate``, degrees for ``rotate``.
DEFAULT_SHAKE: tuple[tuple[str, str, float, float], ...] = (
    ("translate", "z", 0.02, 2.0),
    ("translate", "y", 0.02, 2.0),
    ("rotate", "x", 10.0, 2.0),
    ("rotate", "y", 10.0, 2.0),
)
SHAKE_KINDS = ("translate", "rotate")


@dataclass(frozen=True)
class SimConfig:
    """How a grasp is executed (see the module docstring). ``friction``: the sliding friction
    coefficient of the pad-object contact (default 0.75, a rubber pad on cardboard or plastic,
    order 0.5-1); ``torsional_friction`` (metres: friction torque per newton about the contact
    normal, ~ the pads' contact-patch radius times ``friction``) and ``rolling_friction``;
    ``timestep`` in seconds; ``gravity`` in the camera frame (m/s^2, world -z); ``support``
    ``plane`` (a table under the object) or ``none``; ``table_friction`` its sliding friction."""

    friction: float = bounded(0.75, ge=0, finite=True)
    torsional_friction: float = 0.005
    rolling_friction: float = 0.0001
    timestep: float = bounded(0.002, gt=0)
    approach_distance: float = bounded(0.10, ge=0)
    approach_step: float = bounded(0.002, gt=0)
    approach_tolerance: float = bounded(0.001, ge=0)
    close_time: float = bounded(0.6, ge=0)
    lift_height: float = bounded(0.10, ge=0)
    lift_time: float = bounded(0.5, ge=0)
    shake: tuple[tuple[str, str, float, float], ...] = DEFAULT_SHAKE
    settle_time: float = bounded(0.2, ge=0)
    gravity: tuple[float, float, float] = (0.0, G, 0.0)
    support: str = "plane"
    table_friction: float = bounded(0.5, ge=0)

    def __post_init__(self) -> None:
        check_bounds(self)
        if self.timestep > 0.002:
            raise ValueError(
                "SimConfig: timestep above 0.002 s makes the stiff pad contacts unstable"
            )
        if self.support not in SUPPORTS:
            raise ValueError(f"SimConfig: support must be one of {SUPPORTS}, got {self.support!r}")
        for ph in self.shake:
            if (
                len(ph) != 4
                or ph[0] not in SHAKE_KINDS
                or ph[1] not in ("x", "y", "z")
                or not (math.isfinite(ph[2]) and ph[3] > 0)
            ):
                raise ValueError(
                    "SimConfig: shake phases are (translate|rotate, axis x|y|z, amplitude, Hz > 0),"
                    f" got {ph}"
                )

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["shake"] = [list(p) for p in self.shake]
        d["gravity"] = list(self.gravity)
        d["units"] = (
            "metres, seconds, m/s^2 (gravity); shake: gripper-frame axes, metres (translate) or "
            "degrees (rotate), Hz"
        )
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SimConfig:
        kw = {k: v for k, v in d.items() if k in cls.__dataclass_fields__}
        if "shake" in kw:
            kw["shake"] = tuple((str(a), str(b), float(c), float(f)) for a, b, c, f in kw["shake"])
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
    """The MJCF scene of one object, the gripper and (``support="plane"``) the table, posed per
    trial (the world frame is the camera frame)."""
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
        + (
            # a mocap body, posed per trial: MuJoCo computes the poses of the world body's own
            # geoms once (mj_setConst), so a world geom moved in the model would stay where it
            # was compiled (the camera plane z = 0), far from the object
            '    <body name="table" mocap="true">\n'
            '      <geom name="support" type="plane" size="0 0 1" contype="1" conaffinity="1" '
            f'condim="3" friction="{_f(cfg.table_friction)} 0.005 0.0001" solref="0.004 1" '
            'solimp="0.95 0.99 0.001" margin="0"/>\n'
            "    </body>\n"
            if cfg.support == "plane"
            else ""
        )
        + gripper_mjcf(gripper, fr, contact)
        + '    <body name="object" pos="0 0 0">\n'
        '      <freejoint name="object"/>\n'
        f'      <inertial pos="{_arr(body.com)}" mass="{_f(body.mass)}" fullinertia="{full}"/>\n'
        + "".join(geoms)
        + "    </body>\n"
        "  </worldbody>\n" + gripper_actuation_mjcf(gripper) + "</mujoco>\n"
    )


def _quat(R: NDArray[np.float64]) -> NDArray[np.float64]:
    import mujoco

    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).ravel())
    return q


def _axis_rotation(axis: NDArray[np.float64], angle: float) -> NDArray[np.float64]:
    """Rodrigues' rotation by ``angle`` (radians) about the unit ``axis``."""
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def _min_jerk(tau: float) -> tuple[float, float]:
    """Position and d/dtau of the minimum-jerk profile 10 t^3 - 15 t^4 + 6 t^5 on [0, 1]."""
    t = min(max(tau, 0.0), 1.0)
    return 10 * t**3 - 15 * t**4 + 6 * t**5, 30 * t**2 - 60 * t**3 + 30 * t**4


def _hann_sine(t: float, f: float) -> tuple[float, float]:
    """One period of ``sin(w t) (1 - cos(w t)) / 2``, ``w = 2 pi f``, and its time derivative."""
    w = 2.0 * math.pi * f
    s, c = math.sin(w * t), math.cos(w * t)
    return s * (1.0 - c) / 2.0, w * (c * (1.0 - c) + s * s) / 2.0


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
        self._plane = mujoco.mj_name2id(m, name.mjOBJ_GEOM, "support")  # -1 without a table
        table = mujoco.mj_name2id(m, name.mjOBJ_BODY, "table")
        self._table = int(m.body_mocapid[table]) if table >= 0 else -1
        obj = mujoco.mj_name2id(m, name.mjOBJ_BODY, "object")
        self._obj_geoms = {g for g in range(m.ngeom) if m.geom_bodyid[g] == obj}
        self._qadr = [
            m.jnt_qposadr[mujoco.mj_name2id(m, name.mjOBJ_JOINT, n)]
            for n in ("finger_neg", "finger_pos")
        ]
        self._oq = m.jnt_qposadr[mujoco.mj_name2id(m, name.mjOBJ_JOINT, "object")]
        gj = mujoco.mj_name2id(m, name.mjOBJ_JOINT, "gripper")
        self._gq, self._gv = m.jnt_qposadr[gj], m.jnt_dofadr[gj]
        self._obj_body = obj
        self._vertices = np.concatenate([v for v, _ in body.pieces])

    def support_plane(self, camera_from_object: NDArray[np.float64]) -> SupportPlane | None:
        """The table under the object posed by ``camera_from_object`` (its body's lowest
        vertex), or ``None`` when the configuration has no support."""
        if self.config.support != "plane":
            return None
        return support_plane(camera_from_object, self._vertices, WORLD_UP_CAMERA)

    # -- state ------------------------------------------------------------------------------
    def _reset(
        self,
        camera_from_object: NDArray[np.float64],
        R: NDArray[np.float64],
        p: NDArray[np.float64],
    ) -> None:
        mj, m, d = self._mj, self.model, self.data
        mj.mj_resetData(m, d)
        d.qpos[self._oq : self._oq + 3] = camera_from_object[:3, 3]
        d.qpos[self._oq + 3 : self._oq + 7] = _quat(camera_from_object[:3, :3])
        for a in self._qadr:
            d.qpos[a] = 0.0
        plane = self.support_plane(camera_from_object)
        if plane is not None:
            # the plane geom's local z is its normal
            z = np.array([0.0, 0.0, 1.0])
            axis = np.cross(z, plane.up)
            s = float(np.linalg.norm(axis))
            ang = math.atan2(s, float(z @ plane.up))
            Rp = _axis_rotation(axis / s, ang) if s > 1e-12 else np.eye(3) * (1 if ang < 1 else -1)
            d.mocap_pos[self._table] = plane.origin()
            d.mocap_quat[self._table] = _quat(Rp)
        self._set_gripper(R, p)
        m.opt.gravity[:] = 0.0

    def _set_gripper(
        self,
        R: NDArray[np.float64],
        p: NDArray[np.float64],
        v: NDArray[np.float64] | None = None,
        w_local: NDArray[np.float64] | None = None,
    ) -> None:
        """Prescribe the housing's pose and velocity (linear: camera frame; angular: its own)."""
        d, q, dv = self.data, self._gq, self._gv
        d.qpos[q : q + 3] = p
        d.qpos[q + 3 : q + 7] = _quat(R)
        d.qvel[dv : dv + 3] = 0.0 if v is None else v
        d.qvel[dv + 3 : dv + 6] = 0.0 if w_local is None else w_local

    def _contacts(self) -> list[tuple[int, int, float, NDArray[np.float64]]]:
        """(gripper geom, other geom, distance, position) of every contact of the gripper with
        the object or the table."""
        d = self.data
        out = []
        other = self._obj_geoms | {self._plane}
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in self._gripper_geoms and g2 in other:
                out.append((g1, g2, float(c.dist), np.array(c.pos)))
            elif g2 in self._gripper_geoms and g1 in other:
                out.append((g2, g1, float(c.dist), np.array(c.pos)))
        return out

    def _pad_contacts(self) -> NDArray[np.float64]:
        pts = np.full((2, 3), np.nan)
        cs = [c for c in self._contacts() if c[1] in self._obj_geoms]
        for k, g in enumerate(self._pad):
            mine = [pos for gg, _, dist, pos in cs if gg == g and dist <= 0.0005]
            if mine:
                pts[k] = np.mean(mine, axis=0)
        return pts

    def _move(self, seconds: float, path: Any) -> bool:
        """Step ``seconds``, the housing following ``path(t) -> (R, p, v, w_local)``."""
        n = round(seconds / self.config.timestep)
        mj, m, d, dt = self._mj, self.model, self.data, self.config.timestep
        for i in range(n):
            self._set_gripper(*path(i * dt))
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
            hit = [pos for _, _, dist, pos in self._contacts() if dist < -cfg.approach_tolerance]
            if hit:
                return TrialResult(
                    "collision_on_approach", False, collision_point=np.asarray(hit[0])
                )
        self._set_gripper(R, c)
        mj.mj_forward(m, d)

        def still(R_: NDArray[np.float64], p_: NDArray[np.float64]) -> Any:
            return lambda t: (R_, p_, None, None)

        # 2. close without gravity, the hand still
        d.ctrl[0] = self.gripper.grip_force
        if not self._move(cfg.close_time, still(R, c)):
            return TrialResult("sim_unstable", False)
        mj.mj_forward(m, d)
        pads = self._pad_contacts()
        opening = float(self.gripper.max_opening - d.qpos[self._qadr[0]] - d.qpos[self._qadr[1]])
        if np.isnan(pads).any():
            return TrialResult("no_contact", False, achieved_contacts=pads, opening=opening)
        start = self._object_in_gripper(R, c)
        up = WORLD_UP_CAMERA
        h0 = float(np.array(d.xpos[self._obj_body]) @ up)
        # 3. lift under gravity, shake, settle
        m.opt.gravity[:] = np.asarray(cfg.gravity, np.float64)
        H, TL = cfg.lift_height, max(cfg.lift_time, cfg.timestep)

        def lift(t: float) -> Any:
            s, ds = _min_jerk(t / TL)
            return R, c + up * (H * s), up * (H * ds / TL), None

        ok = self._move(cfg.lift_time, lift)
        c1 = c + up * H
        for kind, axis, amp, f in cfg.shake:
            if not ok:
                break
            k = "xyz".index(axis)
            e_local = np.eye(3)[k]

            def shake(t: float, k: int = k, e: Any = e_local, kind: str = kind, amp: float = amp,
                      f: float = f) -> Any:  # fmt: skip
                s, ds = _hann_sine(t, f)
                if kind == "translate":
                    return R, c1 + R[:, k] * (amp * s), R[:, k] * (amp * ds), None
                a = math.radians(amp)
                return R @ _axis_rotation(e, a * s), c1, None, e * (a * ds)

            ok = self._move(1.0 / f, shake)
        if ok:
            ok = self._move(cfg.settle_time, still(R, c1))
        if not ok:
            return TrialResult("sim_unstable", False, achieved_contacts=pads, opening=opening)
        mj.mj_forward(m, d)
        end_pads = self._pad_contacts()
        moved = float(np.linalg.norm(self._object_in_gripper(R, c1) - start))
        rose = float(np.array(d.xpos[self._obj_body]) @ up) - h0
        held = not np.isnan(end_pads).any() and (H <= 0 or rose >= 0.5 * H)
        return TrialResult(
            "success" if held else "slipped",
            held,
            achieved_contacts=pads,
            opening=opening,
            displacement=moved,
        )

"""The parallel-jaw gripper: a parametric box model with the Robotiq 2F-85's dimensions.

Gripper frame (``G``), used by the planner and the simulator alike:

* origin = the tool centre point, midway between the two finger pads' centres;
* ``+z`` = the approach axis (the gripper moves along +z onto the object);
* ``x``  = the closing axis (the pads move along -x and +x towards the origin);
* ``y``  = ``z x x``, across the pads' width.

Geometry (all in metres), with where each default comes from:

===========================  ===========  ==================================================
parameter                    default      source
===========================  ===========  ==================================================
``max_opening``              0.085        Robotiq 2F-85 datasheet: 85 mm stroke
``pad_width`` (along y)      0.022        mujoco_menagerie ``robotiq_2f85`` pad boxes (2 x 0.011)
``pad_length`` (along z)     0.0375       the same two stacked pad boxes (2 x 2 x 0.009375)
``pad_thickness`` (along x)  0.008        the same pad boxes (2 x 0.004)
``finger_length``            0.030        approximate: the 2F-85 finger linkage between the pad
                                          and the housing (menagerie's pinch point lies ~145 mm
                                          from the mounting face, ~45 mm beyond the housing)
``palm`` (x, y, z)           0.090 x      approximate: the order of the 2F-85 housing's
                             0.060 x      cross-section and depth (not a CAD model)
                             0.060
``grip_force``               50 N         chosen within the 2F-85's 20-235 N range (datasheet),
                                          near its low end, as for household objects
``closing_speed``            0.10 m/s     within the 2F-85's 20-150 mm/s range (datasheet)
``finger_mass``              0.03 kg      per finger (pad and link), approximate
``finger_armature``          0.2 kg       the finger drive's reflected inertia: without it
                                          the light fingers chatter on stiff contacts (a
                                          pad bounced off a 74 mm bottle every 80 ms)
``palm_mass``                5 kg         the housing (and the arm behind it) as a heavy body:
                                          the simulator prescribes its motion, so contacts
                                          barely perturb it between steps
===========================  ===========  ==================================================

The model is boxes, not the 2F-85's meshes (no model is downloaded at run time): pads and
finger links as one box per finger, the housing as a box. The two fingers are coupled (they
move symmetrically, as the 2F-85's linkage does in its parallel phase) and close under a
constant force ``grip_force`` per finger, at ``closing_speed`` until they touch.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from scdata.bounds import bounded, check_bounds


@dataclass(frozen=True)
class GripperSpec:
    """A parallel-jaw gripper (see the module docstring for the frame and the sources)."""

    max_opening: float = bounded(0.085, gt=0, finite=True)
    pad_width: float = bounded(0.022, gt=0, finite=True)
    pad_length: float = bounded(0.0375, gt=0, finite=True)
    pad_thickness: float = bounded(0.008, gt=0, finite=True)
    finger_length: float = bounded(0.030, gt=0, finite=True)
    palm_size: tuple[float, float, float] = (0.090, 0.060, 0.060)
    grip_force: float = bounded(50.0, gt=0, finite=True)
    closing_speed: float = bounded(0.10, gt=0, finite=True)
    finger_mass: float = bounded(0.03, gt=0, finite=True)
    finger_armature: float = bounded(0.2, gt=0, finite=True)
    palm_mass: float = bounded(5.0, gt=0, finite=True)

    def __post_init__(self) -> None:
        check_bounds(self)
        if len(self.palm_size) != 3 or not all(math.isfinite(v) and v > 0 for v in self.palm_size):
            raise ValueError(
                f"GripperSpec: palm_size must be 3 positive lengths, got {self.palm_size}"
            )
        if self.max_opening > 0.5:
            raise ValueError(
                f"GripperSpec: max_opening {self.max_opening} m is not a hand (metres?)"
            )

    @property
    def palm_z(self) -> tuple[float, float]:
        """The palm box's extent along z (gripper frame): behind the finger links."""
        top = -self.pad_length / 2.0 - self.finger_length
        return (top - self.palm_size[2], top)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["palm_size"] = list(self.palm_size)
        d["units"] = "metres, newtons, metres/second, kilograms"
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> GripperSpec:
        kw = {k: v for k, v in d.items() if k in cls.__dataclass_fields__}
        if "palm_size" in kw:
            kw["palm_size"] = tuple(kw["palm_size"])
        return cls(**kw)

    def boxes(
        self, half_opening: float, sweep: float = 0.0
    ) -> list[tuple[str, NDArray[np.float64], NDArray[np.float64]]]:
        """The gripper's volume as axis-aligned boxes in the gripper frame, ``(name, lo, hi)``,
        with the pads' inner faces at ``x = -half_opening`` and ``+half_opening``.

        ``sweep`` > 0 extends every box backwards along -z by that distance: the volume the
        gripper sweeps while approaching from ``sweep`` metres back along its axis.
        """
        t, w, length = self.pad_thickness, self.pad_width, self.pad_length
        z_lo = -length / 2.0 - self.finger_length - sweep
        z_hi = length / 2.0
        q = float(half_opening)
        out = [
            ("finger_neg", np.array([-q - t, -w / 2, z_lo]), np.array([-q, w / 2, z_hi])),
            ("finger_pos", np.array([q, -w / 2, z_lo]), np.array([q + t, w / 2, z_hi])),
        ]
        px, py, _ = self.palm_size
        p_lo, p_hi = self.palm_z
        out.append(
            ("palm", np.array([-px / 2, -py / 2, p_lo - sweep]), np.array([px / 2, py / 2, p_hi]))
        )
        return out


def _f(v: float) -> str:
    return repr(float(v))


def _vec(v: Any) -> str:
    return " ".join(_f(x) for x in np.asarray(v, dtype=np.float64).ravel())


def gripper_mjcf(
    spec: GripperSpec, friction: tuple[float, float, float], contact: dict[str, str]
) -> str:
    """The gripper's MJCF bodies (a free-jointed housing, moved along a prescribed path by the
    simulator, with two coupled slide-jointed fingers), to be placed inside ``<worldbody>``. Joint ``finger_neg`` / ``finger_pos`` value = how far each
    pad has moved in from fully open (0 = open, ``max_opening / 2`` = closed)."""
    t, w, length = spec.pad_thickness, spec.pad_width, spec.pad_length
    q0 = spec.max_opening / 2.0
    flen = spec.finger_length + length
    zc = length / 2.0 - flen / 2.0  # finger box centre along z (pad + link as one box)
    px, py, pz = spec.palm_size
    p_lo, p_hi = spec.palm_z
    fr = _vec(friction)
    ca = " ".join(f'{k}="{v}"' for k, v in contact.items())
    geom = f'contype="1" conaffinity="0" condim="4" friction="{fr}" {ca}'
    rng = f"0 {_f(q0)}"
    fingers = []
    for name, sign in (("finger_neg", -1.0), ("finger_pos", 1.0)):
        cx = sign * (q0 + t / 2.0)
        fingers.append(
            f'    <body name="{name}" pos="0 0 0" gravcomp="1">\n'
            f'      <joint name="{name}" type="slide" axis="{_f(-sign)} 0 0" range="{rng}" '
            f'limited="true" damping="{_f(spec.grip_force / spec.closing_speed)}" '
            f'armature="{_f(spec.finger_armature)}"/>\n'
            f'      <geom name="{name}" type="box" pos="{_f(cx)} 0 {_f(zc)}" '
            f'size="{_f(t / 2)} {_f(w / 2)} {_f(flen / 2)}" mass="{_f(spec.finger_mass)}" {geom}/>\n'
            f"    </body>\n"
        )
    return (
        '  <body name="gripper" pos="0 0 0" gravcomp="1">\n'
        '    <freejoint name="gripper"/>\n'
        f'    <geom name="palm" type="box" pos="0 0 {_f((p_lo + p_hi) / 2)}" '
        f'size="{_f(px / 2)} {_f(py / 2)} {_f(pz / 2)}" mass="{_f(spec.palm_mass)}" {geom}/>\n'
        + "".join(fingers)
        + "  </body>\n"
    )


def gripper_actuation_mjcf(spec: GripperSpec) -> str:
    """Coupling (the fingers move together) and the closing motor (``grip_force`` per finger)."""
    return (
        "  <tendon>\n"
        '    <fixed name="grip"><joint joint="finger_neg" coef="1"/><joint joint="finger_pos" coef="1"/></fixed>\n'
        "  </tendon>\n"
        "  <equality>\n"
        '    <joint joint1="finger_neg" joint2="finger_pos" polycoef="0 1 0 0 0" '
        'solref="0.004 1" solimp="0.95 0.99 0.001"/>\n'
        "  </equality>\n"
        "  <actuator>\n"
        f'    <motor name="grip" tendon="grip" gear="1" ctrlrange="0 {_f(spec.grip_force)}" ctrllimited="true"/>\n'
        "  </actuator>\n"
    )

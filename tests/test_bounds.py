"""The grasp configurations' field bounds (scdata.bounds): one check, one message form."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from scdata.bounds import Bounds, bounded, check_bounds
from scdata.grasp.decompose import DecompositionConfig
from scdata.grasp.gripper import GripperSpec
from scdata.grasp.planner import PlannerConfig
from scdata.grasp.simulate import SimConfig


@dataclass(frozen=True)
class _Cfg:
    a: float = bounded(1.0, gt=0)
    b: int = bounded(1, ge=1)
    c: float = bounded(0.5, gt=0, le=1)
    d: float = bounded(2.0, ge=0, finite=True)
    e: float = 3.0

    def __post_init__(self) -> None:
        check_bounds(self)


def test_defaults_pass_and_stay_plain_values() -> None:
    cfg = _Cfg()
    assert (cfg.a, cfg.b, cfg.c, cfg.d, cfg.e) == (1.0, 1, 0.5, 2.0, 3.0)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"a": 0.0}, "_Cfg: a must be > 0, got 0.0"),
        ({"a": math.nan}, "_Cfg: a must be > 0, got nan"),
        ({"b": 0}, "_Cfg: b must be >= 1, got 0"),
        ({"c": 1.5}, "_Cfg: c must be in (0, 1], got 1.5"),
        ({"c": 0.0}, "_Cfg: c must be in (0, 1], got 0.0"),
        ({"d": math.inf}, "_Cfg: d must be finite and >= 0, got inf"),
    ],
)
def test_out_of_range_is_refused_with_the_range(kw: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError) as e:
        _Cfg(**kw)  # type: ignore[arg-type]
    assert str(e.value) == message


def test_bounds_text() -> None:
    assert str(Bounds(gt=0, lt=90)) == "in (0, 90)"
    assert str(Bounds(ge=0, le=1)) == "in [0, 1]"
    assert str(Bounds(lt=2)) == "< 2"
    assert str(Bounds(le=2)) == "<= 2"
    assert Bounds(ge=0).holds(0) and not Bounds(gt=0).holds(0)
    assert Bounds().holds(math.inf) and not Bounds(finite=True).holds(math.inf)


@pytest.mark.parametrize(
    ("cls", "kw", "field"),
    [
        (GripperSpec, {"pad_width": -0.01}, "pad_width"),
        (GripperSpec, {"palm_mass": math.inf}, "palm_mass"),
        (PlannerConfig, {"cone_angle": 90.0}, "cone_angle"),
        (PlannerConfig, {"n_rim_samples": -1}, "n_rim_samples"),
        (SimConfig, {"friction": math.nan}, "friction"),
        (SimConfig, {"settle_time": -1.0}, "settle_time"),
        (DecompositionConfig, {"threshold": 0.0}, "threshold"),
    ],
)
def test_grasp_configs_check_their_bounds(cls: type, kw: dict[str, float], field: str) -> None:
    with pytest.raises(ValueError, match=rf"^{cls.__name__}: {field} must be "):
        cls(**kw)

"""Grasp success as a completion metric (the optional extra ``scdata[grasp]``: MuJoCo + CoACD).

A parallel-jaw gripper with the Robotiq 2F-85's dimensions (:mod:`~scdata.grasp.gripper`)
plans antipodal grasps on a model's completion only (:mod:`~scdata.grasp.planner`) and executes
them on the ground-truth object, a CoACD decomposition of its mesh cached by hash
(:mod:`~scdata.grasp.decompose`), in MuJoCo in the view's camera frame
(:mod:`~scdata.grasp.simulate`); :mod:`~scdata.grasp.run` scores whole splits
(``scdata grasp``). ``import scdata.grasp`` imports neither MuJoCo nor CoACD; they load where
used, and :func:`require` says how to install them when they are missing.
"""

from __future__ import annotations

import importlib.util

#: The packages the grasp metric needs: import name -> PyPI name.
REQUIRED = {"mujoco": "mujoco", "coacd": "coacd"}


def missing_packages() -> list[str]:
    """The PyPI names of the grasp extra's packages that are not installed."""
    return [pypi for mod, pypi in REQUIRED.items() if importlib.util.find_spec(mod) is None]


def require() -> None:
    """Raise ``RuntimeError`` naming the missing packages and the install command."""
    miss = missing_packages()
    if miss:
        raise RuntimeError(f"the grasp metric needs {', '.join(miss)}: pip install 'scdata[grasp]'")

"""Bounds declared beside the fields of a configuration dataclass, and the one check of them.

Used by the grasp configurations and the built-in baselines (:mod:`scdata.adapters.baselines`).

A field written ``gap: float = bounded(0.008, gt=0)`` has the default 0.008 and must stay
``> 0``; :func:`check_bounds`, called from the dataclass's ``__post_init__``, raises
``ValueError("PlannerConfig: gap must be > 0, got -1.0")`` when it does not. NaN fails every
bound. The checks that relate several fields (or look inside tuples) stay in each class's
``__post_init__``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, TypeVar

T = TypeVar("T")

#: The metadata key of a field's :class:`Bounds`.
BOUNDS_KEY = "scdata.bounds"


@dataclass(frozen=True)
class Bounds:
    """A field's allowed range: ``gt`` / ``ge`` a lower bound (open / closed), ``lt`` / ``le``
    an upper one, ``finite``: no infinity (NaN is always refused)."""

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    finite: bool = False

    def holds(self, v: Any) -> bool:
        """Whether the value ``v`` (a number) lies in the range.

        Parameters
        ----------
        v : float or int
            The field's value.

        Returns
        -------
        bool
            False for NaN, and for infinity when ``finite``.
        """
        if self.finite and not math.isfinite(v):
            return False
        return bool(
            (self.gt is None or v > self.gt)
            and (self.ge is None or v >= self.ge)
            and (self.lt is None or v < self.lt)
            and (self.le is None or v <= self.le)
        )

    def __str__(self) -> str:
        lo = [(b, s) for b, s in ((self.gt, "("), (self.ge, "[")) if b is not None]
        hi = [(b, s) for b, s in ((self.lt, ")"), (self.le, "]")) if b is not None]
        if lo and hi:
            rule = f"in {lo[0][1]}{lo[0][0]:g}, {hi[0][0]:g}{hi[0][1]}"
        elif lo:
            rule = f"{'>' if lo[0][1] == '(' else '>='} {lo[0][0]:g}"
        elif hi:
            rule = f"{'<' if hi[0][1] == ')' else '<='} {hi[0][0]:g}"
        else:
            rule = "a number"
        return f"finite and {rule}" if self.finite else rule


def bounded(
    default: T,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    finite: bool = False,
) -> T:
    """A dataclass field with the default ``default`` whose value :func:`check_bounds` keeps
    in the range given by ``gt`` / ``ge`` / ``lt`` / ``le`` (and ``finite``).

    Parameters
    ----------
    default : float or int
        The field's default value.
    gt, ge, lt, le : float, optional
        Open / closed lower and upper bounds.
    finite : bool
        Refuse infinity as well.

    Returns
    -------
    dataclasses.Field
        Typed as the default's type, so that ``x: float = bounded(1.0, gt=0)`` reads as a
        plain field declaration.
    """
    b = Bounds(gt=gt, ge=ge, lt=lt, le=le, finite=finite)
    out: T = field(default=default, metadata={BOUNDS_KEY: b})
    return out


def check_bounds(obj: Any) -> None:
    """Check every :func:`bounded` field of the dataclass instance ``obj``, in field order.

    Parameters
    ----------
    obj : dataclass instance
        A configuration whose fields may carry :class:`Bounds`.

    Returns
    -------
    None
        Raises ``ValueError("<class>: <field> must be <range>, got <value>")`` at the first
        field out of its range.
    """
    for f in fields(obj):
        b = f.metadata.get(BOUNDS_KEY)
        if b is None:
            continue
        v = getattr(obj, f.name)
        if not b.holds(v):
            raise ValueError(f"{type(obj).__name__}: {f.name} must be {b}, got {v!r}")

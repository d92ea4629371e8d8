"""Shared numpydoc text: one home for the parameters and sections many functions document alike.

Several public functions take the same arguments under the same contract (the ``pred`` / ``gt``
clouds of the point metrics, the nearest-neighbour queries' inputs and outputs, the
bootstrap's ``n_boot`` / ``confidence`` / ``seed``, the score config, a completion's
``sample_id``); their text stands once here, in :data:`DOCS`, and :func:`fill_doc` writes it
into each docstring at import, so that a convention (a frame, a unit, a shape) is stated once
and cannot drift between the functions that share it. This is the pattern of MNE-Python's and
nilearn's ``fill_doc`` (and scipy's ``doccer``); ``help()``, Sphinx and ``doctest`` see the
filled text.

A placeholder stands alone on its line, indented as the text it stands for (here a whole
``Parameters`` section)::

    @fill_doc
    def chamfer_l1(pred, gt):
        '''Chamfer distance CD-L1.

        %(parameters_pred_gt)s

        Returns
        ...
        '''

Each line of the entry is indented as the placeholder was. An unknown key, or a placeholder
inside other text, raises at import naming the function and the key.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import TypeVar

F = TypeVar("F", bound=Callable[..., object])

#: Shared docstring text, key -> lines (numpydoc, written without indentation).
DOCS: dict[str, str] = {
    "parameters_pred_gt": """\
Parameters
----------
pred : array_like, shape (N, 3)
    The predicted points, any real dtype (used as float64), in some frame and unit (the
    camera frame, metres, when scored by scdata).
gt : array_like, shape (M, 3)
    The ground-truth points, in the same frame and unit.""",
    "raises_cloud": """\
Raises
------
ValueError
    A cloud of the wrong shape or dtype, empty, or with NaN / inf coordinates.""",
    "parameters_nn": """\
Parameters
----------
p : numpy.ndarray, shape (N, 3), float64
    C-contiguous, finite, non-empty (:func:`scdata.metrics.points.as_points`).
g : numpy.ndarray, shape (M, 3), float64
    The same, in the same frame and unit.""",
    "returns_nn": """\
Returns
-------
d1 : numpy.ndarray, shape (N,), float64
    Squared distances p -> g (input units squared), in the order ``order_p``.
d2 : numpy.ndarray, shape (M,), float64
    Squared distances g -> p, in the order ``order_g``.
order_p, order_g : numpy.ndarray of intp, shapes (N,), (M,)
    The permutations of ``p`` and ``g`` the distances follow.""",
    "nn_query": """\
Parameters
----------
query : numpy.ndarray, shape (N, 3), float64
    C-contiguous, finite, non-empty.
reference : numpy.ndarray, shape (M, 3), float64
    The same, in the same frame and unit.

Returns
-------
numpy.ndarray, shape (N,), float64
    Squared distances (input units squared), in ``query``'s order.""",
    "bootstrap": """\
n_boot : int, default 1000
    Bootstrap resamples (>= 1).
confidence : float, default 0.95
    The interval's level, in (0, 1).
seed : int, default 0
    Seed of the resampling (the interval is deterministic).""",
    "parameters_score_config": """\
Parameters
----------
config : ScoreConfig
    The scoring configuration (conventions, taus, percentile, confidence tau).""",
    "completion_sample_id": """\
sample_id : str
    ``<object>/<view_id>``.""",
}

_PLACEHOLDER = re.compile(r"%\((\w+)\)s")


def fill_docstring(doc: str, where: str = "docstring") -> str:
    """``doc`` with each ``%(key)s`` line replaced by ``DOCS[key]``, indented as the placeholder.

    Parameters
    ----------
    doc : str
        A docstring whose placeholders stand alone on their lines.
    where : str, default "docstring"
        What the docstring belongs to, for the error message.

    Returns
    -------
    str
        The filled docstring.

    Raises
    ------
    KeyError
        A key not in :data:`DOCS`.
    ValueError
        A placeholder that shares its line with other text.

    Examples
    --------
    >>> print(fill_docstring("Parameters\\n    ----------\\n    %(completion_sample_id)s"))
    Parameters
        ----------
        sample_id : str
            ``<object>/<view_id>``.
    """
    out = []
    for line in doc.split("\n"):
        keys = _PLACEHOLDER.findall(line)
        if not keys:
            out.append(line)
            continue
        stripped = line.strip()
        if len(keys) != 1 or stripped != f"%({keys[0]})s":
            raise ValueError(f"{where}: a placeholder must stand alone on its line: {stripped!r}")
        if keys[0] not in DOCS:
            raise KeyError(
                f"{where}: no shared docstring text {keys[0]!r} (scdata.docstrings.DOCS)"
            )
        indent = line[: len(line) - len(line.lstrip())]
        out.extend(indent + x if x else x for x in DOCS[keys[0]].split("\n"))
    return "\n".join(out)


def fill_doc(obj: F) -> F:
    """Decorator: fill ``obj.__doc__``'s placeholders from :data:`DOCS` (see the module text).

    Parameters
    ----------
    obj : function or class
        Its docstring may be None (``python -OO``); it is then left alone.

    Returns
    -------
    function or class
        ``obj`` itself, its ``__doc__`` filled.
    """
    if obj.__doc__:
        where = f"{obj.__module__}.{getattr(obj, '__qualname__', repr(obj))}"
        obj.__doc__ = fill_docstring(obj.__doc__, where)
    return obj

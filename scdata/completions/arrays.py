"""Arrays -> :class:`~scdata.completion.Completion`: points, points + confidence, a 40^3 grid
(told apart by shape) or a mesh, checked with errors that name the file and the sample.

Nothing here reads a file: the readers (:mod:`scdata.completions.files` and the source
formats) hand their arrays to :func:`completion_from_array` / :func:`completion_from_mesh`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from scdata.completion import Completion, CompletionError
from scdata.completions.frames import as_frame
from scdata.docstrings import fill_doc
from scdata.grids import GRID_RESOLUTION
from scdata.occupancy import binarize

#: The shape of a grid completion.
GRID_SHAPE = (GRID_RESOLUTION,) * 3


def plain_array(a: Any, where: str) -> NDArray[Any]:
    """``a`` as a numeric array; :class:`~scdata.completion.CompletionError` naming ``where``
    for an object, string or void dtype."""
    arr = np.asarray(a)
    if arr.dtype == object or arr.dtype.kind in "OUSV":
        raise CompletionError(f"{where}: expected a numeric array, got dtype {arr.dtype}")
    return arr


@fill_doc
def completion_from_array(
    sample_id: str,
    array: NDArray[Any],
    *,
    confidence: NDArray[Any] | None = None,
    frame: str | None = None,
    normalization: str | None = None,
    grid_convention: str | None = None,
    source: str = "",
) -> Completion:
    """One sample's completion from an array, its form told by the shape.

    Parameters
    ----------
    %(completion_sample_id)s
    array : ndarray
        Points ``(M, 3)`` float, points + confidence ``(M, 4)`` float (confidence in the 4th
        column), or a ``(40, 40, 40)`` grid: bool, 0/1 integer or probabilities in ``[0, 1]``.
    confidence : ndarray, optional
        ``(M,)`` numeric per-point confidence, given apart from ``(M, 3)`` points.
    frame, normalization : str, optional
        The points' declared frame (default ``camera``) and, for ``normalized``, whose box.
    grid_convention : str, optional
        The placement of a grid (required for grids).
    source : str
        The file, for messages and :attr:`Completion.source`.

    Returns
    -------
    Completion
        Kind ``points`` (float32 points in the declared frame) or ``grid`` (integer grids as
        bool, probabilities kept).

    Raises
    ------
    CompletionError
        For any other shape or dtype, a grid without its convention, integer grids other than
        0 / 1, probabilities outside ``[0, 1]`` or not finite, confidence given twice or of
        the wrong length.
    """
    where = f"{source}: {sample_id}" if source else sample_id
    a = plain_array(array, where)
    if a.ndim == 3:
        if a.shape != GRID_SHAPE:
            raise CompletionError(f"{where}: a grid must be {GRID_SHAPE}, got {a.shape}")
        if not grid_convention:
            raise CompletionError(
                f"{where}: a grid completion needs its convention (--grid-convention)"
            )
        if np.issubdtype(a.dtype, np.integer):
            if a.size and not np.isin(a, (0, 1)).all():
                raise CompletionError(f"{where}: integer grids must hold only 0 and 1")
            a = a.astype(bool)
        if a.dtype != bool and np.issubdtype(a.dtype, np.floating):
            try:
                binarize(a, where)
            except ValueError as e:
                raise CompletionError(str(e)) from None
        return Completion.from_grid(sample_id, a, grid_convention, source=source)
    if a.ndim != 2 or a.shape[1] not in (3, 4):
        raise CompletionError(
            f"{where}: expected points (M, 3), points + confidence (M, 4) or a {GRID_SHAPE} "
            f"grid, got shape {a.shape}"
        )
    if not np.issubdtype(a.dtype, np.floating):
        raise CompletionError(f"{where}: points must be floating point, got dtype {a.dtype}")
    pts = a[:, :3]
    conf = a[:, 3] if a.shape[1] == 4 else None
    if confidence is not None:
        if conf is not None:
            raise CompletionError(f"{where}: confidence given twice (4th column and a dataset)")
        conf = plain_array(confidence, f"{where} confidence")
    if conf is not None:
        c = np.asarray(conf)
        if c.shape != (len(pts),):
            raise CompletionError(f"{where}: confidence shape {c.shape} != ({len(pts)},)")
        if not np.issubdtype(c.dtype, np.floating) and not np.issubdtype(c.dtype, np.integer):
            raise CompletionError(f"{where}: confidence must be numeric, got {c.dtype}")
    return Completion.from_points(
        sample_id,
        pts,
        conf,
        frame=as_frame(frame),
        normalization=normalization,
        source=source,
    )


@fill_doc
def completion_from_mesh(
    sample_id: str,
    vertices: NDArray[Any],
    faces: NDArray[Any],
    *,
    frame: str | None = None,
    normalization: str | None = None,
    source: str = "",
) -> Completion:
    """One sample's completion as a mesh.

    Parameters
    ----------
    %(completion_sample_id)s
    vertices : ndarray
        ``(V, 3)`` float, in the declared frame.
    faces : ndarray
        ``(F, 3)`` integer indices into ``vertices``.
    frame, normalization : str, optional
        The declared frame (default ``camera``) and, for ``normalized``, whose box.
    source : str
        The file, for messages.

    Returns
    -------
    Completion
        Kind ``mesh`` (float64 vertices, int64 faces).

    Raises
    ------
    CompletionError
        For non-float vertices, non-integer faces, wrong shapes or face indices out of range.
    """
    where = f"{source}: {sample_id}" if source else sample_id
    v = plain_array(vertices, where)
    f = plain_array(faces, where)
    if not np.issubdtype(v.dtype, np.floating):
        raise CompletionError(f"{where}: mesh vertices must be floating point, got {v.dtype}")
    if not np.issubdtype(f.dtype, np.integer):
        raise CompletionError(f"{where}: mesh faces must be integers, got {f.dtype}")
    return Completion.from_mesh(
        sample_id, v, f, frame=as_frame(frame), normalization=normalization, source=source
    )

"""The adapter protocol: how any shape-completion model plugs into scdata.

An adapter is a small class with a ``name``, an :class:`InputSpec` saying what input the model
was trained on, and a batch ``complete(inputs) -> outputs``. scdata prepares each input as the
spec asks (fixed point count, frame, normalisation computed WITHOUT the ground truth unless the
spec explicitly asks for ``gt_bbox``), calls the model, converts every output back to the
sample's camera frame and scores it.

An output is one of :class:`PointsOutput` (optionally with per-point confidence),
:class:`GridOutput` (40^3 bool / probability in a named convention), :class:`MeshOutput`, or
:class:`ImplicitOutput` (an occupancy function g(p) -> [0, 1] in the input's frame, turned into
points by the seed's gradient-based sampler, :func:`scdata.adapters.sampling.sample_implicit`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from scdata.grids import Normalization


@dataclass(frozen=True)
class InputSpec:
    """What the model expects.

    ``n_points``: fixed input size (pad by repetition / subsample, seeded), or None for the raw
    cloud. ``frame``: ``camera`` | ``object`` | ``normalized``. ``normalization``: for the
    ``normalized`` frame, ``partial_bbox`` (the partial's box; no test-time leak) or ``gt_bbox``
    (the ground truth's box, as Rosasco et al.'s evaluation did; recorded in every score).
    ``needs_ground_truth``: only for pipeline checks such as the oracle.
    """

    n_points: int | None = 2048
    frame: str = "normalized"
    normalization: str = "partial_bbox"
    needs_ground_truth: bool = False


@dataclass(frozen=True)
class ModelInput:
    """One prepared input. ``points`` are in ``frame``; ``normalization`` maps camera-frame
    points to that frame (``p_n = (p - center) / scale``) when the frame is ``normalized``."""

    sample_id: str
    points: NDArray[np.float32]
    frame: str
    normalization: Normalization | None
    camera_from_object: NDArray[np.float64]
    gt_points: NDArray[np.float32] | None = None  # only when InputSpec.needs_ground_truth
    extras: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class PointsOutput:
    """Completed points in the input's frame, optional per-point confidence in [0, 1]."""

    points: NDArray[np.floating[Any]]
    confidence: NDArray[np.floating[Any]] | None = None

    def to_numpy(self) -> PointsOutput:
        """This output with numpy arrays (``np.asarray`` of what the model returned, e.g. a
        CPU tensor or a list), values and dtypes unchanged; checks come later."""
        c = None if self.confidence is None else np.asarray(self.confidence)
        return replace(self, points=np.asarray(self.points), confidence=c)


@dataclass(frozen=True)
class GridOutput:
    """A 40^3 occupancy grid (bool or probability) placed by the sample's ``convention`` grid."""

    grid: NDArray[Any]
    convention: str = "varley"

    def to_numpy(self) -> GridOutput:
        """This output with a numpy grid (see :meth:`PointsOutput.to_numpy`)."""
        return replace(self, grid=np.asarray(self.grid))


@dataclass(frozen=True)
class MeshOutput:
    """A triangle mesh in the input's frame."""

    vertices: NDArray[np.floating[Any]]
    faces: NDArray[np.integer[Any]]

    def to_numpy(self) -> MeshOutput:
        """This output with numpy arrays (see :meth:`PointsOutput.to_numpy`)."""
        return replace(self, vertices=np.asarray(self.vertices), faces=np.asarray(self.faces))


@dataclass(frozen=True)
class ImplicitOutput:
    """An occupancy function of points in the input's frame: ``fn(points (N, 3)) -> (N,)``.

    ``output`` states what ``fn`` returns: ``"probability"`` (occupancy in [0, 1]) or
    ``"logit"`` (the pre-sigmoid value, occupancy = sigmoid(logit)). The sampler steps in logit
    space either way; logits keep the signal where a float32 sigmoid would underflow, so a
    network should return them. ``fn`` may be a torch module / callable (autograd gives the
    gradient) or a numpy callable with an optional analytic ``grad`` (of what ``fn`` returns);
    ``sampler`` overrides the sampler's defaults (dict of
    :class:`scdata.adapters.sampling.SamplerConfig` fields; its ``output`` is this one).
    """

    fn: Callable[..., Any]
    grad: Callable[..., Any] | None = None
    sampler: dict[str, Any] = field(default_factory=dict)
    output: Literal["probability", "logit"] = "probability"

    def __post_init__(self) -> None:
        if self.output not in ("probability", "logit"):
            raise ValueError(
                f"ImplicitOutput.output must be 'probability' or 'logit', got {self.output!r}"
            )
        if "output" in self.sampler and self.sampler["output"] != self.output:
            raise ValueError(
                f"ImplicitOutput: sampler['output']={self.sampler['output']!r} contradicts "
                f"output={self.output!r}; set ImplicitOutput.output only"
            )


Output = PointsOutput | GridOutput | MeshOutput | ImplicitOutput
#: The outputs made of arrays alone (each has ``to_numpy()``); an ImplicitOutput holds a function.
ARRAY_OUTPUTS = (PointsOutput, GridOutput, MeshOutput)


@runtime_checkable
class Adapter(Protocol):
    """What scdata needs of a model."""

    name: str
    input_spec: InputSpec

    def complete(self, inputs: Sequence[ModelInput]) -> Sequence[Output | None]:
        """One output per input, in order (None = the model produced nothing for it)."""
        ...

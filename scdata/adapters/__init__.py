"""Models plugged into scdata: the adapter protocol, the seed's sampler, FPS, baselines."""

from __future__ import annotations

from scdata.adapters.base import (
    Adapter,
    GridOutput,
    ImplicitOutput,
    InputSpec,
    MeshOutput,
    ModelInput,
    Output,
    PointsOutput,
)
from scdata.adapters.sampling import SamplerConfig, SampleResult, initial_points, sample_implicit
from scdata.fps import (
    FPS_METHODS,
    FpsMethod,
    farthest_point_sample,
    farthest_point_sample_points,
)

__all__ = [
    "FPS_METHODS",
    "Adapter",
    "FpsMethod",
    "GridOutput",
    "ImplicitOutput",
    "InputSpec",
    "MeshOutput",
    "ModelInput",
    "Output",
    "PointsOutput",
    "SampleResult",
    "SamplerConfig",
    "farthest_point_sample",
    "farthest_point_sample_points",
    "initial_points",
    "sample_implicit",
]

"""A complete external adapter: a tiny implicit-occupancy "model" written as a numpy function.

Use it as ``scdata bench --adapter examples.example_adapter:Factory --adapter-arg radius=0.45``
(from the repository root) or as the template for your own model. The model sees the seed's
input (2048 partial points, normalised by the partial's own bounding box: no ground truth)
and returns an occupancy function g(p) in the same normalised frame: here a sphere shell
around the partial's centroid, high on the surface (as the seed's network is), with its
analytic gradient. scdata samples it with the seed's Algorithm 1 into points, each with its
occupancy as confidence, maps them back to the camera frame and scores them.

A real model would put its network in ``__init__`` and evaluate it in ``complete``; returning
``PointsOutput`` (points + confidence), ``GridOutput`` (40^3) or ``MeshOutput`` works the same.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from scdata.adapters import ImplicitOutput, InputSpec, ModelInput, PointsOutput


class SphereShellModel:
    """g(p) = exp(-(|p - c| - r)^2 / (2 w^2)): high on a sphere of radius r around c."""

    def __init__(self, center: np.ndarray, radius: float, width: float) -> None:
        self.c, self.r, self.w = np.asarray(center, np.float64), radius, width

    def __call__(self, p: np.ndarray) -> np.ndarray:
        d = np.linalg.norm(p - self.c, axis=1) - self.r
        return np.exp(-(d**2) / (2 * self.w**2))

    def grad(self, p: np.ndarray) -> np.ndarray:
        q = p - self.c
        n = np.maximum(np.linalg.norm(q, axis=1), 1e-12)
        d = n - self.r
        g = np.exp(-(d**2) / (2 * self.w**2))
        return (-(d / self.w**2) * g / n)[:, None] * q


class ExampleAdapter:
    """The adapter protocol: ``name``, ``input_spec`` and a batch ``complete``."""

    input_spec = InputSpec(n_points=2048, frame="normalized", normalization="partial_bbox")

    def __init__(self, radius: float = 0.4, width: float = 0.02, n_points: int = 20000,
                 as_points: bool = False) -> None:  # fmt: skip
        self.name = "example-sphere"
        self.radius, self.width = radius, width
        self.n_points = n_points  # sampler start points (the paper's N is 1e5)
        self.as_points = as_points

    def complete(self, inputs: Sequence[ModelInput]) -> list[Any]:
        out: list[Any] = []
        for inp in inputs:
            # The partial sees the front: put the centre behind the centroid along the view
            # (+z in the normalised frame, which keeps the camera's axes).
            c = inp.points.mean(axis=0) + np.array([0.0, 0.0, 0.5 * self.radius])
            model = SphereShellModel(c, self.radius, self.width)
            if self.as_points:  # the same model, sampled by hand: a points output
                d = np.random.default_rng(0).normal(size=(4096, 3))
                d /= np.linalg.norm(d, axis=1, keepdims=True)
                out.append(PointsOutput(c + self.radius * d, np.ones(4096)))
                continue
            out.append(
                ImplicitOutput(
                    model,
                    grad=model.grad,
                    # step = w^2 makes the paper's step x += step * grad log g a Newton step
                    # onto this shell (|grad log g| = |d| / w^2).
                    sampler={
                        "n_points": self.n_points,
                        "iterations": 5,
                        "step": self.width**2,
                        "start": "uniform",
                        "fps_points": 4096,
                    },
                )
            )
        return out


def Factory(**kwargs: Any) -> ExampleAdapter:
    """``--adapter examples.example_adapter:Factory --adapter-arg radius=0.45``"""
    return ExampleAdapter(**kwargs)

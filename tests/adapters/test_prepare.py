"""InputSpec -> ModelInput and outputs -> camera-frame Completion, on hand-made samples."""

from __future__ import annotations

import numpy as np
import pytest

from scdata.adapters.base import (
    GridOutput,
    ImplicitOutput,
    InputSpec,
    MeshOutput,
    PointsOutput,
)
from scdata.adapters.prepare import AdapterOutputError, prepare_input, to_completion
from scdata.camera import Intrinsics, transform_points
from scdata.grids import GridSpec
from scdata.splits.reader import Sample


def make_sample(index: int = 3) -> Sample:
    rng = np.random.default_rng(index)
    gt_obj = rng.normal(size=(500, 3)).astype(np.float32) * 0.05
    T = np.eye(4)
    T[:3, 3] = (0.01, -0.02, 1.0)
    partial = transform_points(T, gt_obj[gt_obj[:, 2] < 0])[:120].astype(np.float32)
    spec = GridSpec.varley(partial)
    return Sample(index, f"ball/{index}_0_0", "ball", f"{index}_0_0", (index, 0, 0), (0.0, 0.0, 0.0),
                  partial, len(partial), T, Intrinsics.kinect(), gt_obj, 0, "synthetic", {},
                  {"varley": spec})  # fmt: skip


def test_fixed_size_seeded_and_frames() -> None:
    s = make_sample()
    spec = InputSpec(n_points=2048, frame="normalized", normalization="partial_bbox")
    a, b = prepare_input(s, spec, seed=1), prepare_input(s, spec, seed=1)
    assert a.points.shape == (2048, 3)
    np.testing.assert_array_equal(a.points, b.points)
    assert not np.array_equal(a.points, prepare_input(s, spec, seed=2).points)
    # normalised by the partial's box: the box of the whole partial is [-0.5, 0.5] on its long side
    lo, hi = a.points.min(0), a.points.max(0)
    assert np.isclose((hi - lo).max(), 1.0, atol=1e-5)
    assert a.normalization is not None and a.normalization.source == "partial"
    assert a.extras["normalization"] == "partial_bbox" and a.gt_points is None
    obj = prepare_input(s, InputSpec(n_points=None, frame="object"))
    np.testing.assert_allclose(obj.points, s.partial_points_object, atol=1e-6)


def test_gt_bbox_is_recorded() -> None:
    s = make_sample()
    m = prepare_input(s, InputSpec(n_points=None, frame="normalized", normalization="gt_bbox"))
    assert m.normalization is not None and m.normalization.source == "ground_truth"
    assert m.extras["normalization"] == "gt_bbox"


def test_outputs_back_to_camera() -> None:
    s = make_sample()
    spec = InputSpec(n_points=None, frame="normalized", normalization="partial_bbox")
    m = prepare_input(s, spec)
    c = to_completion(PointsOutput(m.points, np.full(len(m.points), 0.3)), m, s)
    assert c.frame == "camera"
    np.testing.assert_allclose(c.points, s.partial_points, atol=1e-6)
    mo = prepare_input(s, InputSpec(n_points=None, frame="object"))
    v = np.array([[0.0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]])
    cm = to_completion(MeshOutput(v, np.array([[0, 1, 2]])), mo, s)
    np.testing.assert_allclose(cm.mesh_vertices, v + s.camera_from_object[:3, 3], atol=1e-12)
    g = to_completion(GridOutput(np.zeros((40, 40, 40), np.float32) + 0.7), m, s)
    assert g.kind == "grid" and g.grid_convention == "varley"


def test_implicit_sampled_with_confidence() -> None:
    s = make_sample()
    m = prepare_input(s, InputSpec(n_points=256, frame="normalized"))

    def g(p: np.ndarray) -> np.ndarray:  # shell of radius 0.3 around the normalised origin
        return np.exp(-((np.linalg.norm(p, axis=1) - 0.3) ** 2) / (2 * 0.02**2))

    out = ImplicitOutput(g, sampler={"n_points": 4000, "iterations": 3, "step": 1e-9,
                                     "start": "uniform", "fps_points": 500})  # fmt: skip
    c = to_completion(out, m, s)
    assert c.confidence is not None and (c.confidence > 0.85).all()
    assert m.normalization is not None
    r = np.linalg.norm(m.normalization.apply(c.points), axis=1)
    assert np.all(np.abs(r - 0.3) < 0.02 * np.sqrt(2 * np.log(1 / 0.85)) + 1e-4)


@pytest.mark.parametrize(
    ("out", "msg"),
    [
        (None, "returned nothing"),
        (PointsOutput(np.zeros((5, 2))), "shape"),
        (PointsOutput(np.full((5, 3), np.nan)), "NaN"),
        (PointsOutput(np.zeros((0, 3))), "no points"),
        (PointsOutput(np.zeros((5, 3)), np.ones(4)), "confidence"),
        (GridOutput(np.zeros((10, 10, 10))), "shape"),
        (GridOutput(np.zeros((40, 40, 40)), "hyperpcr"), "convention"),
        ("hello", "unknown output type"),
    ],
)
def test_bad_outputs_raise_naming_the_sample(out: object, msg: str) -> None:
    s = make_sample()
    m = prepare_input(s, InputSpec(n_points=None, frame="camera"))
    with pytest.raises(AdapterOutputError, match=msg) as e:
        to_completion(out, m, s)  # type: ignore[arg-type]
    assert s.sample_id in str(e.value)


def test_array_outputs_to_numpy_keep_values_dtypes_and_subclass() -> None:
    """What leaves a model's process: plain numpy arrays, nothing else changed."""
    from dataclasses import dataclass

    from scdata.adapters.base import ARRAY_OUTPUTS, GridOutput, ImplicitOutput, MeshOutput

    p = PointsOutput([[0.0, 1.0, 2.0]], [0.5])  # type: ignore[arg-type]
    q = p.to_numpy()
    assert isinstance(q.points, np.ndarray) and q.points.tolist() == [[0.0, 1.0, 2.0]]
    assert isinstance(q.confidence, np.ndarray) and q.confidence.tolist() == [0.5]
    assert PointsOutput(np.zeros((2, 3), np.float16)).to_numpy().points.dtype == np.float16
    assert PointsOutput(np.zeros((2, 3))).to_numpy().confidence is None
    g = GridOutput(np.zeros((40, 40, 40), bool).tolist(), "hyperpcr").to_numpy()  # type: ignore[arg-type]
    assert g.grid.shape == (40, 40, 40) and g.grid.dtype == bool and g.convention == "hyperpcr"
    m = MeshOutput([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]).to_numpy()  # type: ignore[arg-type]
    assert m.vertices.shape == (3, 3) and m.faces.dtype.kind == "i"

    @dataclass(frozen=True)
    class Tagged(PointsOutput):
        tag: str = "x"

    t = Tagged([[1.0, 2.0, 3.0]], None, "mine").to_numpy()  # type: ignore[arg-type]
    assert type(t) is Tagged and t.tag == "mine" and isinstance(t.points, np.ndarray)
    assert not isinstance(ImplicitOutput(lambda x: x), ARRAY_OUTPUTS)

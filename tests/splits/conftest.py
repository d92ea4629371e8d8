"""Synthetic shards for the split tests: small, seeded, written with the real shard writer."""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest

from scdata.camera import Intrinsics, transform_points, world_from_camera
from scdata.grids import GridSpec, Occupancy
from scdata.shard import ShardContent, ViewGrids, write_shard
from scdata.views import protocol_views

CONVS = ("varley", "hyperpcr")


def make_content(
    name: str,
    n_views: int = 12,
    seed: int = 0,
    mesh_sha256: str | None = None,
    n_gt: int = 300,
    fail_every: int = 0,
) -> ShardContent:
    """An object: gt points on an ellipsoid; view v sees a random-size subset of the points
    facing the camera (plus noise). ``fail_every``: every k-th view fails Varley's filter."""
    rng = np.random.default_rng(seed)
    axes = rng.uniform(0.05, 0.15, 3)
    d = rng.normal(size=(n_gt, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    gt = (d * axes).astype(np.float32)
    normals = d.astype(np.float32)
    views = protocol_views().views[:n_views]
    w_from_c = world_from_camera()
    cfo = np.stack([v.camera_from_object() for v in views])
    partial: list[np.ndarray] = []
    specs: dict[str, list[GridSpec | None]] = {c: [] for c in CONVS}
    grids = {c: {k: np.zeros((n_views, 40, 40, 40), bool) for k in ("p", "s", "f")} for c in CONVS}
    for i in range(n_views):
        cam = transform_points(cfo[i], gt)
        nrm = normals @ cfo[i][:3, :3].T
        vis = nrm[:, 2] < 0
        k = int(rng.integers(20, 60))
        idx = np.flatnonzero(vis)[:k]
        p = (cam[idx] + rng.normal(scale=1e-3, size=(len(idx), 3))).astype(np.float32)
        partial.append(p)
        for c in CONVS:
            spec = GridSpec.for_convention(c, p, cam)
            specs[c].append(spec)
            grids[c]["p"][i] = spec.voxelize(p)
            grids[c]["s"][i] = spec.voxelize(cam)
            grids[c]["f"][i] = spec.voxelize(cam)
    occ_spec = GridSpec((-0.2, -0.2, -0.2), 0.01, (40, 40, 40), "object", "drop", "object")
    occ = Occupancy(occ_spec.voxelize(gt), occ_spec, "filled", "synthetic")
    vp = np.ones(n_views, bool)
    if fail_every:
        vp[::fail_every] = False
    return ShardContent(
        object_name=name,
        source="synthetic",
        mesh_path=f"/meshes/{name}.ply",
        mesh_sha256=mesh_sha256 or hashlib.sha256(name.encode()).hexdigest(),
        intrinsics=Intrinsics.kinect(),
        world_from_camera=w_from_c,
        view_set="protocol[:n]",
        view_ids=[v.view_id for v in views],
        view_index=np.array([v.index for v in views], np.int16),
        view_angles=np.array([v.angles for v in views]),
        world_from_object=np.stack([v.world_from_object for v in views]),
        camera_from_object=cfo,
        partial_points=partial,
        surface_points=gt,
        surface_normals=normals,
        occupancy=occ,
        grids={c: _packed(specs[c], grids[c]) for c in CONVS},
        varley_pass=vp,
        partial_voxels=np.array([len(p) for p in partial], np.int32),
        partial_in_gt=np.ones(n_views, np.float32),
    )


ShardFactory = Callable[..., Path]


@pytest.fixture
def make_shards(tmp_path: Path) -> ShardFactory:
    """``make_shards(n_objects=8, views=(12, 30), names=None, **kw) -> folder`` of shards."""
    counter = [0]

    def factory(
        n_objects: int = 8,
        views: tuple[int, int] = (12, 30),
        names: Sequence[str] | None = None,
        folder: str | None = None,
        **kw: object,
    ) -> Path:
        counter[0] += 1
        out = tmp_path / (folder or f"shards{counter[0]}")
        names = list(names) if names is not None else [f"obj_{i:02d}" for i in range(n_objects)]
        rng = np.random.default_rng(len(names))
        for i, n in enumerate(names):
            nv = int(rng.integers(views[0], views[1] + 1))
            write_shard(out / f"{n}.h5", make_content(n, nv, seed=i, **kw))  # type: ignore[arg-type]
        return out

    return factory


def _packed(specs: list[GridSpec | None], g: dict[str, np.ndarray]) -> ViewGrids:
    vg = ViewGrids.empty(len(specs))
    for v, spec in enumerate(specs):
        vg.set(v, spec, g["p"][v], g["s"][v], g["f"][v])
    return vg

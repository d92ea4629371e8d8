"""USN's mesh Jaccard (binvox -pb -e -d 80): hand-computed cases and a naive exact voxelizer."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from scdata.metrics.mesh_jaccard import usn_mesh_jaccard
from scdata.voxelize import binvox_spec, surface_voxels


def _naive_surface_voxels(mesh: trimesh.Trimesh, lo: np.ndarray, h: float, n: int) -> np.ndarray:
    """Every voxel whose closed box a triangle overlaps, by the separating-axis theorem (13 axes:
    3 box normals, the triangle normal, 9 edge cross products), voxel by voxel."""
    idx = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    centres = lo + (idx + 0.5) * h
    out = np.zeros(len(idx), bool)
    r = h / 2
    for tri in np.asarray(mesh.triangles):
        v = tri[None, :, :] - centres[:, None, :]  # (C, 3 vertices, 3)
        e = [tri[1] - tri[0], tri[2] - tri[1], tri[0] - tri[2]]
        axes = [*np.eye(3), np.cross(e[0], e[1])]
        axes += [np.cross(a, ed) for a in np.eye(3) for ed in e]
        hit = np.ones(len(idx), bool)
        for ax in axes:
            if np.linalg.norm(ax) < 1e-15:
                continue
            p = v @ ax
            rad = r * np.abs(ax).sum()
            hit &= ~((p.min(axis=1) > rad) | (p.max(axis=1) < -rad))
        out |= hit
    return out.reshape(n, n, n)


def test_exact_surface_voxels_match_a_naive_separating_axis_test() -> None:
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=0.3)
    sphere.apply_translation([0.1, -0.05, 0.2])
    v = np.asarray(sphere.vertices)
    spec = binvox_spec(v.min(0), v.max(0), 12)
    ref = _naive_surface_voxels(sphere, np.asarray(spec.origin), spec.voxel_size, 12)
    np.testing.assert_array_equal(surface_voxels(sphere, spec), ref)
    # a grid smaller than the mesh: triangles crossing its end are clipped, not folded in
    part = binvox_spec(v.min(0) + 0.1, v.max(0) - 0.15, 12)
    ref = _naive_surface_voxels(sphere, np.asarray(part.origin), part.voxel_size, 12)
    got = surface_voxels(sphere, part)
    assert ref.sum() > 0
    np.testing.assert_array_equal(got, ref)


def test_hand_computed_mesh_jaccard() -> None:
    cube = trimesh.creation.box((1.0, 1.0, 1.0))
    cube.apply_translation([0.5, 0.5, 0.5])  # [0, 1]^3: voxel 1/80, surface = 80^3 - 78^3
    n_gt = 80**3 - 78**3
    same = usn_mesh_jaccard(cube.vertices, cube.faces, cube.vertices, cube.faces)
    assert same.jaccard == 1.0 and same.n_gt == n_gt == 37448
    # the face x = 0 alone (two triangles): the 80 x 80 voxels of layer x = 0, all in the gt
    face = cube.faces[np.all(cube.vertices[cube.faces][:, :, 0] == 0.0, axis=1)]
    assert len(face) == 2
    r = usn_mesh_jaccard(cube.vertices, face, cube.vertices, cube.faces)
    assert (r.intersection, r.union, r.n_pred) == (6400, n_gt, 6400)
    assert r.jaccard == pytest.approx(6400 / 37448)
    # a completion outside the gt's box is clipped away; nothing predicted scores 0
    far = cube.copy()
    far.apply_translation([5.0, 0.0, 0.0])
    assert usn_mesh_jaccard(far.vertices, far.faces, cube.vertices, cube.faces).jaccard == 0.0
    empty = usn_mesh_jaccard(np.zeros((0, 3)), np.zeros((0, 3), int), cube.vertices, cube.faces)
    assert empty.jaccard == 0.0 and empty.union == n_gt


def test_surface_only_no_fill() -> None:
    # a solid prediction's interior is not counted: a smaller cube inside the gt cube shares
    # no voxel with the gt's shell
    cube = trimesh.creation.box((1.0, 1.0, 1.0))
    inner = trimesh.creation.box((0.5, 0.5, 0.5))
    r = usn_mesh_jaccard(inner.vertices, inner.faces, cube.vertices, cube.faces)
    assert r.intersection == 0 and r.jaccard == 0.0
    with pytest.raises(ValueError, match="face indices"):
        usn_mesh_jaccard(cube.vertices, cube.faces + 100, cube.vertices, cube.faces)

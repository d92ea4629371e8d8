"""Finding the ground-truth mesh of each object of a split, for the simulator.

A split stores each object's ``mesh_sha256`` (the hash recorded when its shard was rendered),
not the mesh. :func:`resolve_meshes` finds a mesh whose hash matches: a built-in object
(:mod:`scdata.objects`) of that name and hash, else a file in ``meshes_dir`` (searched
recursively, named as ``scdata render`` names objects) whose sha256 matches. A found mesh is
loaded into the OBJECT frame as the renderer loaded it (default :class:`~scdata.mesh.LoadOptions`)
and checked against the split's ground-truth surface points, so a mesh loaded with other options
(scale, up axis) is refused instead of simulated in the wrong place.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: A loaded mesh must lie within this median distance (metres) of the split's ground truth.
MAX_MEDIAN_DISTANCE = 0.002


@dataclass(frozen=True)
class MeshRef:
    """Where an object's ground-truth mesh comes from: ``kind`` ``builtin`` (``name``) or
    ``file`` (``path``), with the hash the split recorded."""

    name: str
    kind: str
    sha256: str
    path: str = ""


def resolve_meshes(
    objects: dict[str, str], meshes_dir: str | os.PathLike[str] | None = None
) -> tuple[dict[str, MeshRef], dict[str, str]]:
    """``objects`` = name -> recorded mesh sha256. Returns (found refs, name -> why not found)."""
    from scdata.objects import builtin_names, builtin_sha256

    found: dict[str, MeshRef] = {}
    missing: dict[str, str] = {}
    builtins = set(builtin_names())
    files: dict[str, list[Path]] = {}
    if meshes_dir is not None:
        from scdata.mesh import find_meshes, object_name_for

        for p in find_meshes([meshes_dir]):
            files.setdefault(object_name_for(p), []).append(p)
    for name, sha in objects.items():
        if name in builtins and builtin_sha256(name) == sha:
            found[name] = MeshRef(name, "builtin", sha)
            continue
        hit = None
        if name in files:
            from scdata.shard import sha256_file

            hit = next((p for p in files[name] if sha256_file(p) == sha), None)
        if hit is not None:
            found[name] = MeshRef(name, "file", sha, str(Path(hit).resolve()))
            continue
        why = f"no ground-truth mesh for {name!r} (sha256 {sha[:12]}...)"
        if name in files:
            why += f": {len(files[name])} file(s) of that name in {meshes_dir}, none with that hash"
        elif meshes_dir is None:
            why += ": not a built-in object; pass the meshes folder (--meshes DIR)"
        else:
            why += f": no mesh of that name in {meshes_dir}"
        missing[name] = why
    return found, missing


def load_ground_truth(ref: MeshRef) -> Any:
    """The OBJECT-frame trimesh of ``ref`` (as the renderer loaded it)."""
    from scdata.mesh import from_trimesh, load_mesh

    if ref.kind == "builtin":
        from scdata.objects import get_builtin

        return from_trimesh(get_builtin(ref.name).mesh(), f"builtin:{ref.name}", ref.sha256).mesh
    return load_mesh(ref.path).mesh


def check_against_surface(mesh: Any, gt_points_object: np.ndarray, name: str) -> float:
    """Median distance (m) from up to 1,000 of the split's ground-truth surface points to the
    mesh (by 20,000 seeded surface samples); raises ``ValueError`` above
    :data:`MAX_MEDIAN_DISTANCE`."""
    import trimesh
    from scipy.spatial import cKDTree

    pts, _ = trimesh.sample.sample_surface(mesh, 20000, seed=np.random.default_rng(0))
    g = np.asarray(gt_points_object, np.float64)
    g = g[:: max(1, len(g) // 1000)]
    d, _ = cKDTree(pts).query(g)
    med = float(np.median(d))
    if med > MAX_MEDIAN_DISTANCE:
        raise ValueError(
            f"{name}: the mesh found for it lies {med * 1000:.1f} mm (median) from the split's "
            "ground truth: loaded with other options (scale, up axis) than the render used?"
        )
    return med

"""The ground-truth object as a rigid body: CoACD convex pieces, mass and inertia.

MuJoCo collides convex shapes, so the ground-truth mesh becomes the union of the convex pieces
of an approximate convex decomposition (CoACD, Wei et al. 2022, the ``coacd`` package). The
decomposition depends only on the mesh and the CoACD parameters, so it is computed once per
object and cached on disk under a key hashing both (and the coacd version): a cached file is
never recomputed, a changed mesh or parameter gets a new key.

Mass properties come from the *mesh* (not the pieces, whose union over-covers concave parts):
``mass = density * volume`` with the mesh's centre of mass and inertia (trimesh), when the mesh
is watertight; otherwise from the convex pieces (their summed volume, stated in the record).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from scdata.bounds import bounded, check_bounds
from scdata.jobs import atomic_path

#: Cache format version: bump when the cached file layout changes.
CACHE_VERSION = 1


@dataclass(frozen=True)
class DecompositionConfig:
    """CoACD parameters (names as in ``coacd.run_coacd``) and the object's stated density.

    ``threshold``: CoACD's concavity threshold (smaller = more, tighter pieces);
    ``max_convex_hull``: at most this many pieces (-1: no limit); ``preprocess_resolution`` /
    ``resolution``: CoACD's manifold-preprocessing and sampling resolutions; ``mcts_*``: its tree
    search; ``seed``: its random seed. ``density`` in kg/m^3: the default 500 lies between YCB's
    cracker box (411 g in ~2.0 L, ~210 kg/m^3) and its soup can (349 g in ~0.35 L,
    ~1000 kg/m^3).
    """

    threshold: float = bounded(0.05, gt=0, le=1)
    max_convex_hull: int = 16
    preprocess_resolution: int = 30
    resolution: int = 1000
    mcts_iterations: int = 60
    mcts_max_depth: int = 2
    mcts_nodes: int = 10
    seed: int = 0
    density: float = bounded(500.0, gt=0, finite=True)

    def __post_init__(self) -> None:
        check_bounds(self)
        if self.max_convex_hull == 0 or self.max_convex_hull < -1:
            raise ValueError("DecompositionConfig: max_convex_hull must be -1 or >= 1")

    def coacd_params(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("density")
        return d

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["density_units"] = "kg/m^3"
        return d


@dataclass(frozen=True)
class ObjectBody:
    """A rigid ground-truth object in its OBJECT frame (metres): convex ``pieces`` (each
    ``(vertices (V, 3), faces (F, 3))``), ``mass`` (kg), centre of mass ``com`` (3,) and
    ``inertia`` (3, 3) about the centre of mass (kg m^2), how the mass was found
    (``mass_from``: ``mesh`` or ``pieces``), the mesh hash and the cache key."""

    name: str
    pieces: list[tuple[NDArray[np.float64], NDArray[np.int64]]]
    mass: float
    com: NDArray[np.float64]
    inertia: NDArray[np.float64]
    volume: float
    mass_from: str
    mesh_sha256: str
    cache_key: str
    info: dict[str, Any] = field(default_factory=dict)

    def record(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "n_pieces": len(self.pieces),
            "mass_kg": self.mass,
            "volume_m3": self.volume,
            "mass_from": self.mass_from,
            "mesh_sha256": self.mesh_sha256,
            "cache_key": self.cache_key,
        }


def default_cache_dir() -> Path:
    """``$SCDATA_CACHE/coacd``, else ``$XDG_CACHE_HOME/scdata/coacd``, else ``~/.cache/scdata/coacd``."""
    if os.environ.get("SCDATA_CACHE"):
        return Path(os.environ["SCDATA_CACHE"]) / "coacd"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "scdata" / "coacd"


def _coacd_version() -> str:
    from scdata.jobs import package_versions

    return package_versions(("coacd",)).get("coacd", "unknown")


def cache_key(mesh_sha256: str, config: DecompositionConfig) -> str:
    """The cache key of one object's decomposition: sha256 of the mesh hash, the CoACD
    parameters, the coacd version and :data:`CACHE_VERSION`."""
    d = {
        "mesh_sha256": mesh_sha256,
        "coacd": config.coacd_params(),
        "coacd_version": _coacd_version(),
        "cache_version": CACHE_VERSION,
    }
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def decompose_mesh(
    vertices: NDArray[np.floating[Any]],
    faces: NDArray[np.integer[Any]],
    config: DecompositionConfig,
) -> list[tuple[NDArray[np.float64], NDArray[np.int64]]]:
    """CoACD's convex pieces of a mesh (a convex mesh gives one piece, its hull)."""
    import coacd

    coacd.set_log_level("error")
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int32)
    parts = coacd.run_coacd(coacd.Mesh(v, f), **config.coacd_params())
    out = []
    for pv, pf in parts:
        pv = np.asarray(pv, dtype=np.float64)
        pf = np.asarray(pf, dtype=np.int64)
        if len(pv) >= 4 and len(pf) >= 4:
            out.append((pv, pf))
    if not out:
        raise ValueError("CoACD returned no convex piece with a volume")
    return out


def _save_pieces(
    path: Path, pieces: list[tuple[NDArray[np.float64], NDArray[np.int64]]], meta: dict[str, Any]
) -> None:
    v = np.concatenate([p[0] for p in pieces])
    f = np.concatenate([p[1] for p in pieces])
    voff = np.cumsum([0] + [len(p[0]) for p in pieces]).astype(np.int64)
    foff = np.cumsum([0] + [len(p[1]) for p in pieces]).astype(np.int64)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(
            fh, vertices=v, faces=f, v_offsets=voff, f_offsets=foff, meta=np.array(json.dumps(meta))
        )


def _load_pieces(path: Path) -> list[tuple[NDArray[np.float64], NDArray[np.int64]]] | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            v, f = z["vertices"], z["faces"]
            voff, foff = z["v_offsets"], z["f_offsets"]
    except (OSError, KeyError, ValueError):
        return None  # unreadable: recompute (and overwrite it atomically)
    return [
        (
            np.asarray(v[voff[i] : voff[i + 1]], np.float64),
            np.asarray(f[foff[i] : foff[i + 1]], np.int64),
        )
        for i in range(len(voff) - 1)
    ]


def object_body(
    name: str,
    mesh: Any,
    mesh_sha256: str,
    config: DecompositionConfig | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
) -> ObjectBody:
    """The rigid body of a ground-truth ``mesh`` (a trimesh, OBJECT frame, metres): convex
    pieces from the cache (``cache_dir``, default :func:`default_cache_dir`) or CoACD, mass
    from the stated density."""
    import trimesh

    cfg = config or DecompositionConfig()
    key = cache_key(mesh_sha256, cfg)
    cdir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    path = cdir / f"{key}.npz"
    pieces = _load_pieces(path) if path.is_file() else None
    cached = pieces is not None
    if pieces is None:
        pieces = decompose_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), cfg)
        with contextlib.suppress(OSError):  # an unwritable cache only costs time
            _save_pieces(
                path,
                pieces,
                {"name": name, "mesh_sha256": mesh_sha256, "coacd": cfg.coacd_params()},
            )
    m = trimesh.Trimesh(
        np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces), process=False
    )
    if m.is_watertight and m.is_volume:
        volume = float(m.volume)
        com = np.asarray(m.center_mass, np.float64)
        # trimesh's moment_inertia is about the centre of mass, for unit density
        inertia = np.asarray(m.moment_inertia, np.float64) * cfg.density
        mass_from = "mesh"
    else:
        hulls = [trimesh.Trimesh(v, f, process=False) for v, f in pieces]
        vols = np.array([abs(float(h.volume)) for h in hulls])
        volume = float(vols.sum())
        coms = np.array([h.center_mass for h in hulls])
        com = (coms * vols[:, None]).sum(axis=0) / max(volume, 1e-18)
        inertia = np.zeros((3, 3))
        for h, vol, c in zip(hulls, vols, coms):
            d = c - com  # parallel-axis theorem, per piece
            inertia += np.asarray(h.moment_inertia) * cfg.density + vol * cfg.density * (
                float(d @ d) * np.eye(3) - np.outer(d, d)
            )
        mass_from = "pieces"
    if not volume > 0:
        raise ValueError(f"{name}: the ground-truth mesh has no volume")
    return ObjectBody(
        name=name,
        pieces=pieces,
        mass=cfg.density * volume,
        com=com,
        inertia=inertia,
        volume=volume,
        mass_from=mass_from,
        mesh_sha256=mesh_sha256,
        cache_key=key,
        info={"cached": cached, "cache_file": str(path)},
    )

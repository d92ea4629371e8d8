"""Antipodal grasp candidates on a completed point cloud: what a planner sees is the completion
only (never the ground truth).

GPD-like in spirit (ten Pas et al. 2017: sample surface points, build hands around them,
keep the collision-free ones), with a geometric antipodal score in place of GPD's learned
classifier. It is a reference planner for comparing completions, not a reimplementation of GPD.

For a completion (camera frame, metres):

1. **Planning cloud**: the points on a ``voxel_size`` grid (the first point of each occupied
   voxel, in voxel order), normals estimated by Open3D (``estimate_normals``, hybrid search
   ``normal_radius`` / ``normal_max_nn``; unoriented: only ``|n . axis|`` is used).
2. **Candidates**: ``n_samples`` reference points drawn (seeded). At each, the closing axis is
   the point's normal and the approach axis one of ``n_rotations`` directions around it. The
   points the pads would sweep (the slab ``|y| <= pad_width / 2``, ``|z| <= pad_length / 2``
   along the closing line) split into surfaces where consecutive points along the axis are more
   than ``gap`` apart; every run of consecutive surfaces containing the reference point whose
   extent fits the opening (``<= max_opening - 2 clearance``) is a candidate: the gripper
   centred on it, contacts = the points within ``contact_band`` of its two ends. (A single
   surface seen from one side is a candidate too: the completion claims nothing lies behind it.)
3. **Antipodal quality** = the smaller, over the two contacts, of the mean ``|n . x|`` (the
   cosine between the contact normals and the closing axis); candidates outside the friction
   cone (``quality < cos(cone_angle)``) are dropped. Ranking score = quality minus
   ``center_weight`` x (distance of the grasp centre to the cloud's centroid / the cloud's
   extent): grasps near the middle resist torques better. ``rank="confidence"`` (the seed's
   proposed confidence-guided grasping) ranks by the completion's mean per-point confidence at
   the contacts (the smaller of the two), the antipodal score breaking ties.
4. **Collision filter** against the completed cloud: in rank order, a candidate is kept when no
   planning point lies in the open gripper's boxes inflated by ``collision_margin``, swept back
   along the approach axis by ``approach_distance`` (the path it comes in on), and it is not
   within ``nms_distance`` / ``nms_angle`` of a kept one; at most ``max_checks`` are tested.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from scdata.grasp.gripper import GripperSpec

RankBy = Literal["antipodal", "confidence"]
RANKINGS = ("antipodal", "confidence")


@dataclass(frozen=True)
class PlannerConfig:
    """The planner's parameters (metres, degrees; see the module docstring)."""

    voxel_size: float = 0.004
    normal_radius: float = 0.01
    normal_max_nn: int = 30
    n_samples: int = 128
    n_rotations: int = 8
    gap: float = 0.008
    contact_band: float = 0.003
    clearance: float = 0.005
    cone_angle: float = 30.0
    center_weight: float = 0.25
    collision_margin: float = 0.002
    approach_distance: float = 0.10
    nms_distance: float = 0.01
    nms_angle: float = 20.0
    max_checks: int = 1500
    rank: str = "antipodal"

    def __post_init__(self) -> None:
        for k in ("voxel_size", "normal_radius", "gap", "contact_band"):
            if not getattr(self, k) > 0:
                raise ValueError(f"PlannerConfig: {k} must be > 0")
        for k in ("normal_max_nn", "n_samples", "n_rotations", "max_checks"):
            if int(getattr(self, k)) < 1:
                raise ValueError(f"PlannerConfig: {k} must be >= 1")
        if not 0 < self.cone_angle < 90:
            raise ValueError(
                f"PlannerConfig: cone_angle must be in (0, 90) degrees, got {self.cone_angle}"
            )
        if self.rank not in RANKINGS:
            raise ValueError(f"PlannerConfig: rank must be one of {RANKINGS}, got {self.rank!r}")
        for k in (
            "clearance",
            "collision_margin",
            "approach_distance",
            "nms_distance",
            "nms_angle",
        ):
            if not getattr(self, k) >= 0:
                raise ValueError(f"PlannerConfig: {k} must be >= 0")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["units"] = "metres; cone_angle and nms_angle in degrees"
        return d


@dataclass(frozen=True)
class Grasp:
    """A planned grasp in the camera frame: ``rotation`` (3, 3) with columns the gripper's x
    (closing), y and z (approach) axes; ``center`` (3,) the tool centre point; ``width`` the
    completion's extent between the contacts; ``contacts`` (2, 3) the planned contact points
    (on the -x and +x pad); ``quality`` the antipodal quality in [0, 1]; ``score`` the ranking
    score; ``confidence`` the completion's confidence at the contacts (NaN without one)."""

    rotation: NDArray[np.float64]
    center: NDArray[np.float64]
    width: float
    contacts: NDArray[np.float64]
    quality: float
    score: float
    confidence: float = float("nan")


@dataclass
class PlanResult:
    """The ranked, collision-free grasps (at most ``k``) and the planner's counts."""

    grasps: list[Grasp]
    n_points: int
    n_candidates: int
    n_checked: int
    n_collision_free: int
    planning_cloud: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))


def planner_rng(seed: int, sample_id: str) -> np.random.Generator:
    """The planner's RNG for one sample: keyed by ``(seed, crc32(sample_id))``, so a sample gets
    the same grasps whatever the chunking or worker."""
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(sample_id.encode()), 17])


def voxel_subsample(points: NDArray[np.float64], voxel: float) -> NDArray[np.int64]:
    """Indices of the first point in each occupied ``voxel``-sized cell, in cell order
    (deterministic; numpy only)."""
    keys = np.floor(points / voxel).astype(np.int64)
    _, idx = np.unique(keys, axis=0, return_index=True)
    return np.asarray(idx, dtype=np.int64)


def estimate_normals(
    points: NDArray[np.float64], radius: float, max_nn: int
) -> NDArray[np.float64]:
    """Unit normals by Open3D's local PCA (unoriented)."""
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(
        o3d.utility.Vector3dVector(np.ascontiguousarray(points, np.float64))
    )
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=int(max_nn)))
    n = np.asarray(pcd.normals, dtype=np.float64)
    if len(n) != len(points):  # pragma: no cover - Open3D always returns one per point
        raise RuntimeError("Open3D returned no normals")
    return n


def _basis(x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    e = np.zeros(3)
    e[int(np.argmin(np.abs(x)))] = 1.0
    u = np.cross(x, e)
    u /= np.linalg.norm(u)
    return u, np.cross(x, u)


def _runs(dx_sorted: NDArray[np.float64], gap: float) -> list[tuple[int, int]]:
    """Index ranges [i, j) of the sorted values split where consecutive values differ by > gap."""
    breaks = np.flatnonzero(np.diff(dx_sorted) > gap) + 1
    starts = np.concatenate([[0], breaks])
    ends = np.concatenate([breaks, [len(dx_sorted)]])
    return list(zip(starts.tolist(), ends.tolist()))


def gripper_collides(
    points_local: NDArray[np.float64],
    gripper: GripperSpec,
    half_opening: float,
    sweep: float,
    margin: float,
) -> bool:
    """Whether any point (gripper frame) lies in the gripper's boxes (inflated by ``margin``)
    swept back along -z by ``sweep``."""
    boxes = gripper.boxes(half_opening, sweep)
    lo_all = np.min([b[1] for b in boxes], axis=0) - margin
    hi_all = np.max([b[2] for b in boxes], axis=0) + margin
    # the boxes' common bounding box first: most points of an object lie outside it
    near = points_local[np.all((points_local >= lo_all) & (points_local <= hi_all), axis=1)]
    if len(near) == 0:
        return False
    for _, lo, hi in boxes:
        if np.all((near >= lo - margin) & (near <= hi + margin), axis=1).any():
            return True
    return False


def plan_grasps(
    points: NDArray[np.floating[Any]],
    k: int,
    gripper: GripperSpec | None = None,
    config: PlannerConfig | None = None,
    confidence: NDArray[np.floating[Any]] | None = None,
    rng: np.random.Generator | None = None,
) -> PlanResult:
    """Up to ``k`` ranked, collision-free antipodal grasps on the completion ``points``
    (camera frame, metres; optional per-point ``confidence`` in [0, 1])."""
    g = gripper or GripperSpec()
    cfg = config or PlannerConfig()
    rng = rng or np.random.default_rng(0)
    if cfg.rank == "confidence" and confidence is None:
        raise ValueError("rank='confidence' needs a completion with per-point confidence")
    P = np.asarray(points, dtype=np.float64)
    if len(P) == 0:
        return PlanResult([], 0, 0, 0, 0)
    keep = voxel_subsample(P, cfg.voxel_size)
    Q = P[keep]
    conf = None if confidence is None else np.asarray(confidence, np.float64)[keep]
    if len(Q) < 10:
        return PlanResult([], len(Q), 0, 0, 0, Q)
    N = estimate_normals(Q, cfg.normal_radius, cfg.normal_max_nn)
    centroid = Q.mean(axis=0)
    extent = float(np.linalg.norm(Q.max(axis=0) - Q.min(axis=0))) or 1.0
    hw, hl = g.pad_width / 2.0, g.pad_length / 2.0
    max_w = g.max_opening - 2.0 * cfg.clearance
    q0 = g.max_opening / 2.0
    cos_cone = math.cos(math.radians(cfg.cone_angle))
    refs = rng.choice(len(Q), size=min(cfg.n_samples, len(Q)), replace=False)
    angles = 2.0 * np.pi * np.arange(cfg.n_rotations) / cfg.n_rotations
    cands: list[tuple[float, float, int, tuple[Any, ...], float, float, float]] = []
    rc2 = hw * hw + hl * hl  # the pads' slab, whatever the approach angle, lies in this cylinder
    cos_a, sin_a = np.cos(angles), np.sin(angles)
    for r in refs:
        p, x = Q[r], N[r]
        loc_all = Q - p
        dx_all = loc_all @ x
        perp2 = np.einsum("ij,ij->i", loc_all, loc_all) - dx_all * dx_all
        nb = np.flatnonzero((perp2 <= rc2 + 1e-12) & (np.abs(dx_all) <= g.max_opening))
        loc = loc_all[nb]
        dx = dx_all[nb]
        u, v = _basis(x)
        du, dv = loc @ u, loc @ v
        nx = np.abs(N[nb] @ x)
        DZ = np.outer(cos_a, du) + np.outer(sin_a, dv)
        DY = np.outer(-sin_a, du) + np.outer(cos_a, dv)  # y = z x x
        M = (np.abs(DY) <= hw) & (np.abs(DZ) <= hl)
        for ai in range(len(angles)):
            ca, sa = float(cos_a[ai]), float(sin_a[ai])
            m = M[ai]
            if not m.any():
                continue
            sel = np.flatnonzero(m)
            order = np.argsort(dx[sel], kind="stable")
            sel = sel[order]
            xs = dx[sel]
            runs = _runs(xs, cfg.gap)
            # the reference point itself has dx == 0 exactly
            r0 = next(i for i, (s, e) in enumerate(runs) if xs[s] <= 0.0 <= xs[e - 1])
            for i in range(r0 + 1):
                for j in range(r0, len(runs)):
                    lo, hi = xs[runs[i][0]], xs[runs[j][1] - 1]
                    if hi - lo > max_w:
                        break
                    mid = 0.5 * (lo + hi)
                    # nothing else between the open pads: the fingers would close on it first
                    if i > 0 and xs[runs[i - 1][1] - 1] > mid - q0:
                        continue
                    if j + 1 < len(runs) and xs[runs[j + 1][0]] < mid + q0:
                        continue
                    band_a = sel[(xs >= lo) & (xs <= lo + cfg.contact_band)]
                    band_b = sel[(xs <= hi) & (xs >= hi - cfg.contact_band)]
                    qa, qb = float(nx[band_a].mean()), float(nx[band_b].mean())
                    quality = min(qa, qb)
                    if quality < cos_cone:
                        continue
                    center = p + x * mid
                    score = (
                        quality
                        - cfg.center_weight * float(np.linalg.norm(center - centroid)) / extent
                    )
                    cc = float("nan")
                    if conf is not None:
                        cc = min(float(conf[nb[band_a]].mean()), float(conf[nb[band_b]].mean()))
                    primary = cc if cfg.rank == "confidence" else score
                    # the pose and contacts are built only for the candidates checked below
                    cands.append((primary, score, len(cands), (r, ca, sa, u, v, center, nb[band_a], nb[band_b]),
                                  float(hi - lo), quality, cc))  # fmt: skip
    if not cands:
        return PlanResult([], len(Q), 0, 0, 0, Q)
    cands.sort(key=lambda c: (-c[0], -c[1], c[2]))
    kept: list[Grasp] = []
    n_checked = n_free = 0
    cos_nms = math.cos(math.radians(cfg.nms_angle))
    for _, score, _, (r, ca, sa, u, v, center, ia, ib), width, quality, cc in cands:
        if len(kept) >= k or n_checked >= cfg.max_checks:
            break
        x = N[r]
        z = ca * u + sa * v
        R = np.stack([x, np.cross(z, x), z], axis=1)
        if any(
            np.linalg.norm(center - gk.center) <= cfg.nms_distance
            and abs(float(R[:, 0] @ gk.rotation[:, 0])) >= cos_nms
            and float(R[:, 2] @ gk.rotation[:, 2]) >= cos_nms
            for gk in kept
        ):
            continue
        n_checked += 1
        local = (Q - center) @ R
        if gripper_collides(
            local, g, g.max_opening / 2.0, cfg.approach_distance, cfg.collision_margin
        ):
            continue
        n_free += 1
        contacts = np.stack([Q[ia].mean(axis=0), Q[ib].mean(axis=0)])
        kept.append(Grasp(R, center, width, contacts, quality, score, cc))
    return PlanResult(kept, len(Q), len(cands), n_checked, n_free, Q)

"""Antipodal grasp candidates on a completed point cloud: what a planner sees is the completion
only (never the ground truth), and the table the object stands on (:mod:`scdata.grasp.scene`).

GPD-like in spirit (ten Pas et al. 2017: sample surface points, build hands around them,
keep the collision-free ones), with a geometric antipodal score in place of GPD's learned
classifier. It is a reference planner for comparing completions, not a reimplementation of GPD.

For a completion (camera frame, metres):

1. **Planning cloud**: the points on a ``voxel_size`` grid (the first point of each occupied
   voxel, in voxel order). Normals by Open3D (``estimate_normals``, hybrid search
   ``normal_radius`` / ``normal_max_nn``), oriented towards the camera
   (``orient_normals_towards_camera_location`` at the camera-frame origin: every normal gets
   ``n . (0 - p) >= 0``, right for all that a depth camera saw). **Silhouette rims**: the
   boundary points of the cloud (Open3D ``compute_boundary_points``, radius ``normal_radius``,
   angle gap > ``rim_angle``); where a one-sided view ends, the surface turns away from the
   camera, so a rim point also carries a *rim normal*: the direction from its neighbours'
   centroid (within ``normal_radius``) to the point, made perpendicular to the view ray
   through it (a soup can seen from the side: left and right; a box seen face-on: outward
   across its face's edges). A closed completion has few rim points.
2. **Candidates**: ``n_samples`` reference points drawn (seeded) plus ``n_rim_samples`` drawn
   among the rim points. At each, the closing axis is the point's normal (and, at a rim point,
   also its rim normal) and the approach axis one of ``n_rotations`` directions around it. The
   points the pads would sweep (the slab ``|y| <= pad_width / 2``, ``|z| <= pad_length / 2``
   along the closing line) split into surfaces where consecutive points along the axis are more
   than ``gap`` apart; every run of consecutive surfaces containing the reference point whose
   extent fits the opening (``<= max_opening - 2 clearance``) with nothing else between the
   open pads is a hand placement: the gripper centred on it, its two contacts the mean of the
   points within ``contact_band`` of the run's two ends (the first points each pad meets).
3. **Valid antipodal grasps only**: the contacts must be at least ``min_width`` apart (8 mm,
   the thickness of one 2F-85 pad: a thinner "object" is a sheet the completion left without
   depth, and two contacts at one point are no grasp) and at most the 85 mm opening, and the
   contact normals opposed, each inside the friction cone (``cone_angle``) around the closing
   axis: at the -x contact the outward normal points along -x, at the +x contact along +x.
   The contacts are the extreme points of the slab along the axis, so a surface normal there
   faces outwards along the axis by construction and its alignment is ``|n . x|``; a rim normal
   is signed and counts only when it points outwards (``-m . x`` at the -x contact, ``m . x``
   at the +x one). Antipodal quality = the smaller, over the two contacts, of the mean
   alignment (per point the better of its normal and its rim normal); grasps with
   ``quality < cos(cone_angle)`` are dropped. Ranking score = quality minus ``center_weight``
   x (distance of the grasp centre to the cloud's centroid / the cloud's extent): grasps near
   the middle resist torques better. ``rank="confidence"`` (the seed's proposed
   confidence-guided grasping) ranks by the completion's mean per-point confidence at the
   contacts (the smaller of the two), the antipodal score breaking ties.
4. **Collision filter and distinct grasps**: in rank order, a candidate is kept when no
   planning point lies in the open gripper's boxes inflated by ``collision_margin``, swept back
   along the approach axis by ``approach_distance`` (the path it comes in on), every corner of
   those boxes stays at least ``collision_margin`` above the support plane if one is given
   (the clearance it keeps from the cloud; allowing the boxes 2 mm *into* the table instead
   let the simulator, which tolerates 1 mm, find 3-6% of the oracle's trials running into
   it), and it is not a near-duplicate of a kept grasp: non-maximum suppression over the
   grasp centre and the closing axis, a candidate within ``nms_distance``
   (1 cm) of a kept grasp's centre *and* within ``nms_angle`` (20 degrees, sign-free) of its
   closing axis is dropped, whatever its approach direction, so the top-k are k distinct
   grasps. At most ``max_checks`` candidates are tested.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from scdata.bounds import bounded, check_bounds
from scdata.grasp.gripper import GripperSpec
from scdata.grasp.scene import SupportPlane, box_corners

RankBy = Literal["antipodal", "confidence"]
RANKINGS = ("antipodal", "confidence")


@dataclass(frozen=True)
class PlannerConfig:
    """The planner's parameters (metres, degrees; see the module docstring)."""

    voxel_size: float = bounded(0.004, gt=0)
    normal_radius: float = bounded(0.01, gt=0)
    normal_max_nn: int = bounded(30, ge=1)
    n_samples: int = bounded(128, ge=1)
    n_rim_samples: int = bounded(32, ge=0)
    rim_angle: float = bounded(90.0, gt=0, lt=360)
    n_rotations: int = bounded(8, ge=1)
    gap: float = bounded(0.008, gt=0)
    contact_band: float = bounded(0.003, gt=0)
    clearance: float = bounded(0.005, ge=0)
    min_width: float = bounded(0.008, gt=0)
    cone_angle: float = bounded(30.0, gt=0, lt=90)
    center_weight: float = 0.25
    collision_margin: float = bounded(0.002, ge=0)
    approach_distance: float = bounded(0.10, ge=0)
    nms_distance: float = bounded(0.01, ge=0)
    nms_angle: float = bounded(20.0, ge=0)
    max_checks: int = bounded(1500, ge=1)
    rank: str = "antipodal"

    def __post_init__(self) -> None:
        check_bounds(self)
        if self.rank not in RANKINGS:
            raise ValueError(f"PlannerConfig: rank must be one of {RANKINGS}, got {self.rank!r}")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["units"] = "metres; cone_angle, rim_angle and nms_angle in degrees"
        return d


@dataclass(frozen=True)
class Grasp:
    """A planned grasp in the camera frame: ``rotation`` (3, 3) with columns the gripper's x
    (closing), y and z (approach) axes; ``center`` (3,) the tool centre point; ``width`` the
    completion's extent between the contacts; ``contacts`` (2, 3) the planned contact points
    (on the -x and +x pad, at least ``min_width`` apart); ``quality`` the antipodal quality in
    [0, 1]; ``score`` the ranking score; ``confidence`` the completion's confidence at the
    contacts (NaN without one)."""

    rotation: NDArray[np.float64]
    center: NDArray[np.float64]
    width: float
    contacts: NDArray[np.float64]
    quality: float
    score: float
    confidence: float = float("nan")


@dataclass
class PlanResult:
    """The ranked, collision-free, distinct grasps (at most ``k``) and the planner's counts:
    ``n_rim`` silhouette-rim points, ``n_candidates`` valid antipodal candidates."""

    grasps: list[Grasp]
    n_points: int
    n_candidates: int
    n_checked: int
    n_collision_free: int
    planning_cloud: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    n_rim: int = 0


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
    """Unit normals by Open3D's local PCA, oriented towards the camera at the camera-frame
    origin (``n . p <= 0``)."""
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(
        o3d.utility.Vector3dVector(np.ascontiguousarray(points, np.float64))
    )
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=int(max_nn)))
    pcd.orient_normals_towards_camera_location(np.zeros(3))
    n = np.asarray(pcd.normals, dtype=np.float64)
    if len(n) != len(points):  # pragma: no cover - Open3D always returns one per point
        raise RuntimeError("Open3D returned no normals")
    return n


def rim_normals(
    points: NDArray[np.float64],
    normals: NDArray[np.float64],
    radius: float,
    max_nn: int,
    angle: float,
) -> NDArray[np.float64]:
    """Silhouette-rim normals (see the module docstring): (N, 3), zero where a point is not on
    the cloud's boundary (Open3D ``compute_boundary_points``); camera at the origin."""
    import open3d as o3d
    from scipy.spatial import cKDTree

    out = np.zeros_like(points)
    f64, cpu = o3d.core.float64, o3d.core.Device("CPU:0")
    pcd = o3d.t.geometry.PointCloud(
        o3d.core.Tensor(np.ascontiguousarray(points, np.float64), f64, cpu)
    )
    pcd.point.normals = o3d.core.Tensor(np.ascontiguousarray(normals, np.float64), f64, cpu)
    _, mask = pcd.compute_boundary_points(float(radius), int(max_nn), float(angle))
    idx = np.flatnonzero(mask.numpy())
    if len(idx) == 0:
        return out
    tree = cKDTree(points)
    for i in idx:
        nb = tree.query_ball_point(points[i], radius)
        d = points[i] - points[nb].mean(axis=0)
        ray = points[i] / (np.linalg.norm(points[i]) or 1.0)
        d -= ray * float(d @ ray)  # perpendicular to the view ray
        norm = float(np.linalg.norm(d))
        if norm > 1e-9:
            out[i] = d / norm
    return out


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


def gripper_below_plane(
    rotation: NDArray[np.float64],
    center: NDArray[np.float64],
    gripper: GripperSpec,
    half_opening: float,
    sweep: float,
    margin: float,
    plane: SupportPlane,
) -> bool:
    """Whether the open gripper, swept back along its approach by ``sweep``, comes within
    ``margin`` of the support ``plane`` or below it (camera frame)."""
    corners = np.concatenate(
        [box_corners(lo, hi) for _, lo, hi in gripper.boxes(half_opening, sweep)]
    )
    return bool(plane.signed_height(corners @ rotation.T + center).min() < margin)


def plan_grasps(
    points: NDArray[np.floating[Any]],
    k: int,
    gripper: GripperSpec | None = None,
    config: PlannerConfig | None = None,
    confidence: NDArray[np.floating[Any]] | None = None,
    rng: np.random.Generator | None = None,
    support: SupportPlane | None = None,
) -> PlanResult:
    """Up to ``k`` ranked, collision-free, distinct antipodal grasps on the completion
    ``points`` (camera frame, metres; optional per-point ``confidence`` in [0, 1]), clear of
    the ``support`` plane when one is given."""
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
    M = rim_normals(Q, N, cfg.normal_radius, cfg.normal_max_nn, cfg.rim_angle)
    is_rim = np.any(M != 0.0, axis=1)
    rims = np.flatnonzero(is_rim)
    centroid = Q.mean(axis=0)
    extent = float(np.linalg.norm(Q.max(axis=0) - Q.min(axis=0))) or 1.0
    hw, hl = g.pad_width / 2.0, g.pad_length / 2.0
    max_w = g.max_opening - 2.0 * cfg.clearance
    q0 = g.max_opening / 2.0
    cos_cone = math.cos(math.radians(cfg.cone_angle))
    refs = rng.choice(len(Q), size=min(cfg.n_samples, len(Q)), replace=False)
    rim_refs = rng.choice(rims, size=min(cfg.n_rim_samples, len(rims)), replace=False)
    # (reference point, closing axis): the normal at every reference; the rim normal at rims
    pairs = [(int(r), N[r]) for r in refs]
    pairs += [(int(r), M[r]) for r in np.concatenate([refs[is_rim[refs]], rim_refs])]
    angles = 2.0 * np.pi * np.arange(cfg.n_rotations) / cfg.n_rotations
    cands: list[tuple[float, float, int, tuple[Any, ...], float, float, float]] = []
    rc2 = hw * hw + hl * hl  # the pads' slab, whatever the approach angle, lies in this cylinder
    cos_a, sin_a = np.cos(angles), np.sin(angles)
    for r, x in pairs:
        p = Q[r]
        loc_all = Q - p
        dx_all = loc_all @ x
        perp2 = np.einsum("ij,ij->i", loc_all, loc_all) - dx_all * dx_all
        nb = np.flatnonzero((perp2 <= rc2 + 1e-12) & (np.abs(dx_all) <= g.max_opening))
        loc = loc_all[nb]
        dx = dx_all[nb]
        u, v = _basis(x)
        du, dv = loc @ u, loc @ v
        # per point, how well it can take a pad pushing along -x (at the +x end: outward +x)
        # or +x (at the -x end): |n . x| for the surface normal, the signed rim normal
        nx = np.abs(N[nb] @ x)
        mx = M[nb] @ x
        align_pos = np.maximum(nx, mx)
        align_neg = np.maximum(nx, -mx)
        DZ = np.outer(cos_a, du) + np.outer(sin_a, dv)
        DY = np.outer(-sin_a, du) + np.outer(cos_a, dv)  # y = z x x
        S = (np.abs(DY) <= hw) & (np.abs(DZ) <= hl)
        for ai in range(len(angles)):
            ca, sa = float(cos_a[ai]), float(sin_a[ai])
            m = S[ai]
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
                    if hi - lo < cfg.min_width:
                        continue
                    mid = 0.5 * (lo + hi)
                    # nothing else between the open pads: the fingers would close on it first
                    if i > 0 and xs[runs[i - 1][1] - 1] > mid - q0:
                        continue
                    if j + 1 < len(runs) and xs[runs[j + 1][0]] < mid + q0:
                        continue
                    band_a = sel[(xs >= lo) & (xs <= lo + cfg.contact_band)]
                    band_b = sel[(xs <= hi) & (xs >= hi - cfg.contact_band)]
                    quality = min(float(align_neg[band_a].mean()), float(align_pos[band_b].mean()))
                    if quality < cos_cone:
                        continue
                    ca_pt, cb_pt = Q[nb[band_a]].mean(axis=0), Q[nb[band_b]].mean(axis=0)
                    if float(np.linalg.norm(cb_pt - ca_pt)) < cfg.min_width:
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
                    # the pose is built only for the candidates checked below
                    cands.append((primary, score, len(cands), (x, ca, sa, u, v, center, ca_pt, cb_pt),
                                  float(hi - lo), quality, cc))  # fmt: skip
    if not cands:
        return PlanResult([], len(Q), 0, 0, 0, Q, len(rims))
    cands.sort(key=lambda c: (-c[0], -c[1], c[2]))
    kept: list[Grasp] = []
    n_checked = n_free = 0
    cos_nms = math.cos(math.radians(cfg.nms_angle))
    for _, score, _, (x, ca, sa, u, v, center, ca_pt, cb_pt), width, quality, cc in cands:
        if len(kept) >= k or n_checked >= cfg.max_checks:
            break
        # non-maximum suppression over the centre and the (sign-free) closing axis
        if any(
            np.linalg.norm(center - gk.center) <= cfg.nms_distance
            and abs(float(x @ gk.rotation[:, 0])) >= cos_nms
            for gk in kept
        ):
            continue
        z = ca * u + sa * v
        R = np.stack([x, np.cross(z, x), z], axis=1)
        n_checked += 1
        local = (Q - center) @ R
        if gripper_collides(local, g, q0, cfg.approach_distance, cfg.collision_margin):
            continue
        if support is not None and gripper_below_plane(
            R, center, g, q0, cfg.approach_distance, cfg.collision_margin, support
        ):
            continue
        n_free += 1
        kept.append(Grasp(R, center, width, np.stack([ca_pt, cb_pt]), quality, score, cc))
    return PlanResult(kept, len(Q), len(cands), n_checked, n_free, Q, len(rims))

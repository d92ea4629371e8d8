"""Built-in baselines: honest reference points for any completion model's numbers.

All work on the whole partial cloud in the camera frame (OpenCV: the camera at the origin, z
forward, metres) and return points with a per-point confidence (1 = observed, lower = guessed).

``partial``  the input itself: the floor any completion must beat (its chamfer d1 is ~0, its
             d2 / recall show what is missing).
``oracle``   the ground-truth surface points: checks the pipeline end to end (surface-convention
             Jaccard 1, chamfer ~0); it reads the ground truth, so it is not a model.
``mirror``   symmetry completion in the spirit of Bohg et al. 2011 ("Mind the gap: robotic
             grasping under incomplete observation"): reflect the partial through an estimated
             symmetry plane and keep the union. See :class:`MirrorAdapter`.
``extrude``  extend the visible surface along the viewing rays by an estimated thickness (the
             smaller lateral extent of the partial), giving a back surface and side walls.

Both estimators test candidate geometry against what the camera saw, using a coarse angular
depth map of the partial (:class:`ViewDepthMap`): a point that projects outside the observed
silhouette, or in front of the observed surface, lies in space the camera saw to be empty.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from scdata.adapters.base import InputSpec, ModelInput, Output, PointsOutput
from scdata.bounds import bounded, check_bounds

#: Confidence given to points the baselines infer (observed points get 1).
INFERRED_CONFIDENCE = 0.5


class PartialAdapter:
    """The partial cloud itself (camera frame, all points), confidence 1."""

    name = "partial"
    input_spec = InputSpec(n_points=None, frame="camera")

    def complete(self, inputs: Sequence[ModelInput]) -> list[Output | None]:
        return [PointsOutput(i.points, np.ones(len(i.points), np.float32)) for i in inputs]


class OracleAdapter:
    """The ground-truth surface points (a pipeline check, not a model), confidence 1."""

    name = "oracle"
    input_spec = InputSpec(n_points=None, frame="camera", needs_ground_truth=True)

    def complete(self, inputs: Sequence[ModelInput]) -> list[Output | None]:
        out: list[Output | None] = []
        for i in inputs:
            g = i.gt_points
            out.append(None if g is None else PointsOutput(g, np.ones(len(g), np.float32)))
        return out


@dataclass
class ViewDepthMap:
    """The partial's silhouette and nearest depth on a coarse grid of viewing directions.

    Directions are ``(x / z, y / z)`` (the pinhole image plane at unit depth); ``cells`` cells
    span the partial's larger angular extent, and the silhouette is dilated by ``dilate`` cells
    to forgive the coarse sampling. ``depth`` is the smallest observed z in (the 3x3
    neighbourhood of) each cell, ``inf`` outside the silhouette.
    """

    origin: NDArray[np.float64]
    cell: float
    inside: NDArray[np.bool_]
    depth: NDArray[np.float64]
    edge: NDArray[np.bool_]

    @classmethod
    def build(
        cls, points: NDArray[np.floating[Any]], cells: int = 32, dilate: int = 1
    ) -> ViewDepthMap:
        from scipy import ndimage

        p = np.asarray(points, np.float64)
        z = np.maximum(p[:, 2], 1e-9)
        ab = p[:, :2] / z[:, None]
        lo, hi = ab.min(axis=0), ab.max(axis=0)
        cell = max(float((hi - lo).max()) / cells, 1e-9)
        pad = dilate + 2
        origin = lo - pad * cell
        shape = tuple(int(np.ceil((hi[d] - lo[d]) / cell)) + 2 * pad + 1 for d in range(2))
        ij = np.floor((ab - origin) / cell).astype(np.int64)
        raw = np.full(shape, np.inf)
        np.minimum.at(raw, (ij[:, 0], ij[:, 1]), p[:, 2])
        seen = np.isfinite(raw)
        size = 2 * dilate + 1
        inside = ndimage.binary_dilation(seen, iterations=dilate) if dilate else seen
        depth = ndimage.minimum_filter(raw, size=size, mode="constant", cval=np.inf)
        depth = np.where(inside, depth, np.inf)
        edge = seen & ~ndimage.binary_erosion(seen, np.ones((3, 3), bool), border_value=0)
        return cls(origin, cell, inside, depth, edge)

    def cells_of(self, points: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
        z = points[..., 2]
        safe = np.where(z > 1e-9, z, 1e-9)
        ab = points[..., :2] / safe[..., None]
        ij = np.floor((ab - self.origin) / self.cell).astype(np.int64)
        ok = (
            (z > 1e-9)
            & (ij[..., 0] >= 0)
            & (ij[..., 0] < self.inside.shape[0])
            & (ij[..., 1] >= 0)
            & (ij[..., 1] < self.inside.shape[1])
        )
        return np.where(ok[..., None], ij, 0), ok

    def lookup(self, points: NDArray[np.float64]) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        """For points (..., 3): inside the silhouette?, and the observed depth there."""
        ij, ok = self.cells_of(points)
        inside = ok & self.inside[ij[..., 0], ij[..., 1]]
        return inside, np.where(inside, self.depth[ij[..., 0], ij[..., 1]], np.inf)

    def on_edge(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        ij, ok = self.cells_of(points)
        return ok & self.edge[ij[..., 0], ij[..., 1]]


def view_direction(points: NDArray[np.floating[Any]]) -> NDArray[np.float64]:
    """Unit vector from the camera (the origin) to the partial's centroid."""
    c = np.asarray(points, np.float64).mean(axis=0)
    n = float(np.linalg.norm(c))
    return c / n if n > 0 else np.array([0.0, 0.0, 1.0])


def _fibonacci_sphere(n: int) -> NDArray[np.float64]:
    i = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * i / n)
    theta = np.pi * (1.0 + 5.0**0.5) * i
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], 1)


@dataclass(frozen=True)
class MirrorPlane:
    """The chosen plane ``{x : n . x = d}`` and its scores on the search subset."""

    normal: NDArray[np.float64]
    offset: float
    novel_fraction: float
    violating_fraction: float
    coverage: float


class _PointCloudBaseline:
    """A baseline that completes each partial cloud on its own: ``complete`` calls
    ``complete_points`` per input and wraps its result in a :class:`PointsOutput`."""

    def complete_points(
        self, points: NDArray[np.floating[Any]]
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """The completion of one partial cloud.

        Parameters
        ----------
        points : (N, 3) float array
            The whole partial cloud, camera frame (OpenCV), metres.

        Returns
        -------
        points : (M, 3) float32
            The completion, camera frame, metres (the partial's points first).
        confidence : (M,) float32
            1 for observed points, :data:`INFERRED_CONFIDENCE` for inferred ones.
        """
        raise NotImplementedError

    def complete(self, inputs: Sequence[ModelInput]) -> list[Output | None]:
        """One :class:`PointsOutput` per input (see :meth:`complete_points`)."""
        out: list[Output | None] = []
        for i in inputs:
            pts, conf = self.complete_points(i.points)
            out.append(PointsOutput(pts, conf))
        return out


def _rim_points(p: NDArray[np.float64], depth_map: ViewDepthMap) -> NDArray[np.float64]:
    """The points of ``p`` (N, 3) on the silhouette's edge of ``depth_map``; all of ``p`` when
    fewer than 3 lie there."""
    rim = p[depth_map.on_edge(p)]
    return rim if len(rim) >= 3 else p


@dataclass(frozen=True)
class MirrorAdapter(_PointCloudBaseline):
    """Symmetry completion (after Bohg et al. 2011): reflect the partial through a plane.

    ``plane="view"`` (default): the plane is perpendicular to the viewing direction ``v``
    (camera -> centroid) and passes through the ``rim_percentile``-th percentile depth along ``v`` of the partial's
    silhouette-rim points (rim cells also hold front points seen at grazing angles; the
    deepest rim points lie nearest the true contour), where a closed surface folds from its front to its back: the front
    is mirrored behind itself. Exact for bodies of revolution seen from the side and for
    spheres; for a box seen face-on it adds nothing (the rim lies on the front face).

    ``plane="search"``: a search over planes. Candidate plane normals: ``n_directions`` directions spread over the hemisphere facing away
    from the camera, the view direction and the partial's three principal axes. Each candidate
    plane starts through the partial's silhouette rim (the ``rim_percentile``-th percentile of the rim points
    along the normal: a closed surface folds from front to back there) and is shifted back along its
    normal by the smallest offset (``n_offsets`` steps up to half the partial's extent) at which at most
    ``tolerance`` of the reflected points *violate* the observation: project outside the
    (dilated) silhouette or lie more than ``margin`` x extent in front of the observed surface
    (Bohg et al.'s visibility constraint). Among the candidates that reach that, the one whose
    reflection adds the most *new* surface (points more than ``novelty`` x extent behind the
    observed surface, inside the silhouette) times the share of the observed silhouette it covers
    (a true symmetry maps the silhouette onto itself) wins. The completion is the partial (confidence 1)
    plus its reflection (confidence 0.5). When no candidate satisfies the tolerance, the
    completion is the partial alone. The search runs on a seeded subset of ``search_points``.
    """

    name = "mirror"
    input_spec = InputSpec(n_points=None, frame="camera")

    n_directions: int = bounded(48, ge=1)
    n_offsets: int = bounded(16, ge=1)
    search_points: int = bounded(384, ge=1)
    tolerance: float = bounded(0.02, ge=0, le=1)
    margin: float = bounded(0.01, ge=0, finite=True)
    novelty: float = bounded(0.05, ge=0, finite=True)
    cells: int = bounded(32, ge=4)
    rim_percentile: float = bounded(90.0, ge=0, le=100)
    seed: int = 0
    plane: str = "view"

    def __post_init__(self) -> None:
        if self.plane not in ("view", "search"):
            raise ValueError(f"MirrorAdapter: plane must be 'view' or 'search', got {self.plane!r}")
        check_bounds(self)

    def candidate_normals(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        v = view_direction(points)
        d = _fibonacci_sphere(2 * self.n_directions)
        d = d[d @ v > 0]
        q = points - points.mean(axis=0)
        _, _, axes = np.linalg.svd(q, full_matrices=False)
        extra = np.vstack([v[None], axes])
        extra = np.where((extra @ v)[:, None] < 0, -extra, extra)
        n = np.vstack([extra, d])
        return np.asarray(n / np.linalg.norm(n, axis=1, keepdims=True), np.float64)

    def fit_plane(self, points: NDArray[np.floating[Any]]) -> MirrorPlane | None:
        p = np.asarray(points, np.float64)
        if len(p) < 3:
            return None
        if self.plane == "view":
            return self._view_plane(p)
        rng = np.random.default_rng(self.seed)
        sub = (
            p
            if len(p) <= self.search_points
            else p[rng.choice(len(p), self.search_points, replace=False)]
        )
        dm = ViewDepthMap.build(p, self.cells)
        extent = float((p.max(axis=0) - p.min(axis=0)).max())
        if extent <= 0:
            return None
        rim = _rim_points(p, dm)
        steps = np.linspace(0.0, 0.5 * extent, self.n_offsets)
        # Coverage of the observed silhouette by the reflection, on a coarser undilated map
        # (so that the subset can cover it): a true symmetry maps the silhouette onto itself.
        cover = ViewDepthMap.build(p, max(4, self.cells // 4), dilate=0)
        n_cover = max(1, int(cover.inside.sum()))
        best: MirrorPlane | None = None
        best_score = -1.0
        for n in self.candidate_normals(p):
            # Start where front and back meet: a closed surface folds over at its silhouette
            # rim, so the plane passes through the deepest rim points (``rim_percentile`` along
            # n: the rim cells also hold front points seen at a grazing angle).
            d0 = float(np.percentile(rim @ n, self.rim_percentile))
            offsets = d0 + steps
            base = sub - 2.0 * (sub @ n)[:, None] * n  # reflection through the plane n.x = 0
            refl = base[None, :, :] + 2.0 * offsets[:, None, None] * n  # (S, P, 3)
            inside, zobs = dm.lookup(refl)
            z = refl[..., 2]
            bad = ~inside | (z < zobs - self.margin * extent)
            bad_frac = bad.mean(axis=1)
            ok = np.flatnonzero(bad_frac <= self.tolerance)
            if len(ok) == 0:
                continue
            k = int(ok[0])
            novel = float((inside[k] & (z[k] > zobs[k] + self.novelty * extent)).mean())
            ij, okc = cover.cells_of(refl[k])
            hit = np.zeros_like(cover.inside)
            hit[ij[okc, 0], ij[okc, 1]] = True
            coverage = float((hit & cover.inside).sum() / n_cover)
            score = novel * coverage
            if best is None or score > best_score + 1e-9:
                best = MirrorPlane(n, float(offsets[k]), novel, float(bad_frac[k]), coverage)
                best_score = score
        return best

    def _view_plane(self, p: NDArray[np.float64]) -> MirrorPlane | None:
        v = view_direction(p)
        dm = ViewDepthMap.build(p, self.cells)
        rim = _rim_points(p, dm)
        d = float(np.percentile(rim @ v, self.rim_percentile))
        refl = p - 2.0 * (p @ v - d)[:, None] * v
        novel = float(((refl - p) @ v > 0).mean())
        return MirrorPlane(v, d, novel, 0.0, 1.0)

    def complete_points(
        self, points: NDArray[np.floating[Any]]
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        p = np.asarray(points, np.float64)
        plane = self.fit_plane(p)
        ones = np.ones(len(p), np.float32)
        if plane is None:
            return p.astype(np.float32), ones
        n = plane.normal
        refl = p - 2.0 * (p @ n - plane.offset)[:, None] * n
        conf = np.concatenate([ones, np.full(len(refl), INFERRED_CONFIDENCE, np.float32)])
        return np.vstack([p, refl]).astype(np.float32), conf


@dataclass(frozen=True)
class ExtrudeAdapter(_PointCloudBaseline):
    """Depth extrusion: extend the visible surface along the viewing rays.

    The object's thickness along the view direction ``v`` (camera -> centroid) is taken as
    ``thickness`` metres, or, when None, ``thickness_scale`` x the *smaller* extent of the
    partial across the view (a sphere or a can seen from the side is as deep as it is narrow).
    Each observed point is extended along its own viewing ray up to the back plane
    perpendicular to ``v`` at ``thickness`` behind the nearest observed point. ``mode``:
    ``"surface"`` keeps each ray's end point (the back surface) and, for rays on the
    silhouette's edge, ``samples_per_ray`` points along the ray (the side walls); ``"solid"``
    keeps ``samples_per_ray`` points along every ray (a filled volume). Inferred points get
    confidence 0.5; at most ``max_points`` (seeded subset) are returned.
    """

    name = "extrude"
    input_spec = InputSpec(n_points=None, frame="camera")

    thickness: float | None = None
    thickness_scale: float = bounded(1.0, gt=0, finite=True)
    samples_per_ray: int = bounded(8, ge=1)
    mode: str = "surface"
    max_points: int = bounded(16384, ge=1)
    cells: int = bounded(32, ge=4)
    seed: int = 0

    def __post_init__(self) -> None:
        if self.mode not in ("surface", "solid"):
            raise ValueError(
                f"ExtrudeAdapter: mode must be 'surface' or 'solid', got {self.mode!r}"
            )
        if self.thickness is not None and not (
            math.isfinite(self.thickness) and self.thickness > 0
        ):
            raise ValueError(
                f"ExtrudeAdapter: thickness must be None or finite and > 0, got {self.thickness!r}"
            )
        check_bounds(self)

    def estimate_thickness(self, points: NDArray[np.float64]) -> float:
        if self.thickness is not None:
            return float(self.thickness)
        v = view_direction(points)
        a = np.cross(v, [1.0, 0.0, 0.0] if abs(v[0]) < 0.9 else [0.0, 1.0, 0.0])
        a /= np.linalg.norm(a)
        b = np.cross(v, a)
        ext = [float(np.ptp(points @ a)), float(np.ptp(points @ b))]
        return self.thickness_scale * min(ext)

    def complete_points(
        self, points: NDArray[np.floating[Any]]
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        p = np.asarray(points, np.float64)
        ones = np.ones(len(p), np.float32)
        T = self.estimate_thickness(p)
        if len(p) < 3 or T <= 0:
            return p.astype(np.float32), ones
        v = view_direction(p)
        r = p / np.maximum(np.linalg.norm(p, axis=1, keepdims=True), 1e-12)
        depth = p @ v
        back = depth.min() + T
        t_end = np.maximum((back - depth) / np.maximum(r @ v, 1e-6), 0.0)  # along each ray
        fr = np.arange(1, self.samples_per_ray + 1) / self.samples_per_ray
        if self.mode == "solid":
            rays = np.ones(len(p), bool)
            extra = [p]
        else:
            rays = ViewDepthMap.build(p, self.cells).on_edge(p)
            extra = [p, p + r * t_end[:, None]]
        walls = p[rays, None, :] + r[rays, None, :] * (t_end[rays, None, None] * fr[None, :, None])
        extra.append(walls.reshape(-1, 3))
        pts = np.vstack(extra)
        conf = np.full(len(pts), INFERRED_CONFIDENCE, np.float32)
        conf[: len(p)] = 1.0
        if len(pts) > self.max_points:
            keep = np.sort(
                np.random.default_rng(self.seed).choice(len(pts), self.max_points, replace=False)
            )
            pts, conf = pts[keep], conf[keep]
        return pts.astype(np.float32), conf

"""Built-in household objects: the embedded default data set.

Fifteen procedurally generated meshes in the spirit of the YCB object set (boxes, cans,
bottles, a mug, a bowl, a pitcher, a cup, fruit, a hammer), so that ``scdata render --builtin``
and the tests need no downloaded meshes.

Conventions of every mesh returned by :meth:`BuiltinObject.mesh`:

- units: metres; largest extent between 5 and 25 cm (real YCB sizes, scaled down where the
  real object is larger than 25 cm);
- frame: z up (the object stands on its base in the x-y plane before centring), the centre of
  the axis-aligned bounding box at the origin;
- faces wound counter-clockwise seen from outside (outward normals, positive volume);
- no degenerate (zero-area) faces; 1k to 20k faces;
- deterministic: no randomness; the same call gives byte-identical arrays
  (:func:`builtin_sha256` hashes them).

Every object is *watertight* in trimesh's sense (every edge shared by exactly two faces,
consistent winding). Most are one closed shell. Three are composites of separate closed shells
that touch, without a boolean union (no boolean engine is needed): the mug and the pitcher
(body + handle; the handle's end rings lie on the body's surface, inside its facets by at most
the facets' sagitta, about 0.05 mm) and the hammer (handle + head; the handle's top cap is
coplanar with the head's bottom face). Their volumes are the sums of the shells'.
``BuiltinObject.shells`` says how many shells each has. Parity (even-odd) inside tests are
exact for touching shells up to that sagitta; winding-number tests are exact.

Built only with ``trimesh.creation.revolve`` / ``icosphere`` and numpy sweeps written here
(trimesh's ``sweep_polygon`` and capped partial revolves need shapely, which scdata does not
depend on).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import trimesh
from numpy.typing import NDArray
from scipy.interpolate import PchipInterpolator

__all__ = [
    "BuiltinObject",
    "builtin_names",
    "builtin_objects",
    "builtin_sha256",
    "get_builtin",
    "mesh_sha256",
]

Array = NDArray[np.float64]

# Revolution sections: enough that a can's polygonal volume is within 0.2% of the circle's.
_SECTIONS = 64


@dataclass(frozen=True)
class BuiltinObject:
    """One built-in object.

    ``name`` is snake_case and unique; ``category`` one of ``box``, ``can``, ``bottle``,
    ``mug``, ``bowl``, ``pitcher``, ``cup``, ``fruit``, ``tool``. ``ycb_analogue`` names the
    YCB object whose proportions it imitates. ``watertight_expected`` is what
    ``mesh().is_watertight`` is promised to be; ``shells`` the number of closed shells
    (connected components) of the mesh.
    """

    name: str
    description: str
    category: str
    ycb_analogue: str
    watertight_expected: bool
    shells: int
    builder: Callable[[], trimesh.Trimesh] = field(repr=False, compare=False)

    def mesh(self) -> trimesh.Trimesh:
        """A freshly built mesh (metres, z up, bounding-box centre at the origin)."""
        mesh = self.builder()
        mesh.apply_translation(-mesh.bounds.mean(axis=0))
        mesh.metadata["name"] = self.name
        return mesh


# --------------------------------------------------------------------------------------------
# Geometry helpers


def _smoothstep(e0: float, e1: float, x: Array) -> Array:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _arc(cr: float, cz: float, radius: float, a0: float, a1: float, n: int) -> Array:
    """Points (r, z) on a circular arc from angle a0 to a1 (radians, inclusive)."""
    a = np.linspace(a0, a1, n + 1)
    return np.column_stack((cr + radius * np.cos(a), cz + radius * np.sin(a)))


def _clean_profile(parts: Sequence[Array | Sequence[Sequence[float]]]) -> Array:
    """Stack profile pieces and drop consecutive duplicate points."""
    pts = np.vstack([np.asarray(p, dtype=np.float64).reshape(-1, 2) for p in parts])
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-7
    return pts[keep]


def _finish(vertices: Array, faces: NDArray[np.int64], process: bool = True) -> trimesh.Trimesh:
    """A mesh with degenerate faces and unreferenced vertices removed."""
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=process)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    return mesh


def _orient_outward(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Flip a closed, consistently wound shell whose signed volume is negative."""
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _revolve(profile: Array, sections: int = _SECTIONS) -> trimesh.Trimesh:
    """Revolve a counter-clockwise (r, z) profile from the axis back to the axis about z.

    The profile's first and last points have r = 0, so the surface is closed; trimesh merges
    the duplicated on-axis vertices, giving a watertight shell.
    """
    if abs(profile[0, 0]) > 1e-12 or abs(profile[-1, 0]) > 1e-12:
        raise ValueError("revolve profile must start and end on the axis (r = 0)")
    mesh = trimesh.creation.revolve(profile, sections=sections)
    return _orient_outward(_finish(mesh.vertices, mesh.faces))


def _concatenate(meshes: Sequence[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Stack closed shells without merging vertices (touching shells stay separate)."""
    verts: list[Array] = []
    faces: list[NDArray[np.int64]] = []
    offset = 0
    for m in meshes:
        verts.append(np.asarray(m.vertices, dtype=np.float64))
        faces.append(np.asarray(m.faces, dtype=np.int64) + offset)
        offset += len(m.vertices)
    return trimesh.Trimesh(vertices=np.vstack(verts), faces=np.vstack(faces), process=False)


def _rounded_box(
    extents: Sequence[float], radius: float, k: int = 4, m: int = 6
) -> trimesh.Trimesh:
    """Closed rounded box (edges and corners of radius ``radius``), centred at the origin.

    Built by hand (trimesh has no rounded box): a structured grid on each face of the box,
    with grid lines in each rounding band placed so the arcs come out uniform in angle, then
    every vertex moved to ``q + radius * (p - q) / |p - q|`` with ``q`` its nearest point on the
    inner box. Flat regions stay exactly flat. ``k`` arc steps per 45 degrees, ``m`` steps
    across each flat region.
    """
    h = np.asarray(extents, dtype=np.float64) / 2.0
    if np.any(h <= radius):
        raise ValueError(f"rounding radius {radius} too large for box extents {extents}")
    band = radius * np.tan(np.linspace(0.0, np.pi / 4.0, k + 1))  # 0 .. radius
    coords = []
    for hi in h:
        inner = hi - radius
        c = np.concatenate(
            (-inner - band[::-1], np.linspace(-inner, inner, m + 1)[1:-1], inner + band)
        )
        coords.append(c)
    verts: list[Array] = []
    faces: list[NDArray[np.int64]] = []
    offset = 0
    for axis in range(3):
        a1, a2 = (axis + 1) % 3, (axis + 2) % 3
        u, v = coords[a1], coords[a2]
        for sign in (-1.0, 1.0):
            uu, vv = np.meshgrid(u, v, indexing="ij")
            p = np.zeros((uu.size, 3))
            p[:, axis] = sign * h[axis]
            p[:, a1] = uu.ravel()
            p[:, a2] = vv.ravel()
            nu, nv = len(u), len(v)
            idx = np.arange(nu * nv).reshape(nu, nv)
            q00, q10 = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
            q11, q01 = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
            f = np.vstack((np.column_stack((q00, q10, q11)), np.column_stack((q00, q11, q01))))
            # (a1, a2, axis) is right-handed, so (q00, q10, q11) faces +axis; flip for -axis.
            if sign < 0:
                f = f[:, ::-1]
            verts.append(p)
            faces.append(f + offset)
            offset += len(p)
    mesh = trimesh.Trimesh(vertices=np.vstack(verts), faces=np.vstack(faces), process=True)
    p = np.asarray(mesh.vertices, dtype=np.float64)
    q = np.clip(p, -(h - radius), h - radius)
    d = p - q
    p = q + radius * d / np.linalg.norm(d, axis=1, keepdims=True)
    return _orient_outward(_finish(p, np.asarray(mesh.faces), process=False))


def _resample_by_length(points: Array, n: int) -> Array:
    """``n`` points evenly spaced by arc length along a dense polyline."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate(([0.0], np.cumsum(seg)))
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(t, s, points[:, i]) for i in range(points.shape[1])])


def _sweep_tube(
    path: Array,
    plane_normal: Sequence[float],
    half_u: Array,
    half_v: Array,
    around: int,
    shape: Callable[[Array], Array] | None = None,
    tip_start: float = 0.0,
    tip_end: float = 0.0,
    end_map: Callable[[Array], Array] | None = None,
) -> trimesh.Trimesh:
    """A closed tube swept along a planar path, capped at both ends.

    Hand-written because trimesh's ``sweep_polygon`` needs shapely. The cross-section of ring
    i is an ellipse of semi-axes ``half_u[i]`` along ``plane_normal`` (the normal of the path's
    plane, constant) and ``half_v[i]`` along ``tangent x plane_normal``, scaled by
    ``shape(phi)`` when given. Caps are fans to a centre point pushed ``tip_start`` /
    ``tip_end`` beyond the path's ends (0: flat caps). ``end_map`` moves the vertices of the
    two end rings and cap centres (used to lay a handle's ends onto a body's surface).
    """
    n = len(path)
    un = np.asarray(plane_normal, dtype=np.float64)
    un = un / np.linalg.norm(un)
    tangent = np.gradient(path, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    vdir = np.cross(tangent, un)
    vdir /= np.linalg.norm(vdir, axis=1, keepdims=True)
    phi = np.linspace(0.0, 2.0 * np.pi, around, endpoint=False)
    scale = shape(phi) if shape is not None else np.ones_like(phi)
    cu = np.cos(phi) * scale
    cv = np.sin(phi) * scale
    rings = (
        path[:, None, :]
        + (half_u[:, None] * cu[None, :])[:, :, None] * un[None, None, :]
        + (half_v[:, None] * cv[None, :])[:, :, None] * vdir[:, None, :]
    )
    c0 = path[0] - tip_start * tangent[0]
    c1 = path[-1] + tip_end * tangent[-1]
    if end_map is not None:
        rings[0] = end_map(rings[0])
        rings[-1] = end_map(rings[-1])
        c0, c1 = end_map(np.vstack((c0, c1)))
    vertices = np.vstack((rings.reshape(-1, 3), c0, c1))
    i0, i1 = n * around, n * around + 1
    idx = np.arange(n * around).reshape(n, around)
    a = idx[:-1, :].ravel()
    b = idx[1:, :].ravel()
    c = np.roll(idx[1:, :], -1, axis=1).ravel()
    d = np.roll(idx[:-1, :], -1, axis=1).ravel()
    sides = np.vstack((np.column_stack((a, b, c)), np.column_stack((a, c, d))))
    r0, rl = idx[0], idx[-1]
    cap0 = np.column_stack((np.full(around, i0), r0, np.roll(r0, -1)))
    cap1 = np.column_stack((np.full(around, i1), np.roll(rl, -1), rl))
    faces = np.vstack((sides, cap0, cap1)).astype(np.int64)
    return _orient_outward(_finish(vertices, faces, process=False))


def _onto_body(radius_at: Callable[[Array], Array], sections: int) -> Callable[[Array], Array]:
    """Map points radially in x onto a revolved body's surface (inscribed radius).

    The facets of a body revolved with ``sections`` sections lie between radius
    ``r cos(pi / sections)`` and ``r``; putting a handle's end rings on the inscribed radius
    leaves no gap and an overlap of at most the facets' sagitta.
    """

    def f(points: Array) -> Array:
        out = np.array(points, dtype=np.float64)
        r = radius_at(out[:, 2]) * np.cos(np.pi / sections)
        out[:, 0] = np.sqrt(np.maximum(r**2 - out[:, 1] ** 2, 0.0))
        return out

    return f


def _handle(
    radius_at: Callable[[Array], Array],
    z_top: float,
    z_bot: float,
    reach: float,
    half_width: float,
    half_thickness: float,
    sections: int,
    n: int = 56,
    around: int = 20,
) -> trimesh.Trimesh:
    """A D-shaped handle on the +x side of a body revolved about z.

    The path leaves the body horizontally at ``z_top``, runs out ``reach`` beyond the body's
    surface along a superellipse (exponent 4) and comes back horizontally at ``z_bot``; its end
    rings are laid onto the body's surface (:func:`_onto_body`).
    """
    t = np.linspace(np.pi / 2.0, -np.pi / 2.0, 4001)
    zc, b = 0.5 * (z_top + z_bot), 0.5 * (z_top - z_bot)
    z = zc + b * np.sin(t)
    x = radius_at(z) + reach * np.sqrt(np.clip(np.cos(t), 0.0, None))
    path = _resample_by_length(np.column_stack((x, np.zeros_like(x), z)), n)
    return _sweep_tube(
        path,
        plane_normal=(0.0, 1.0, 0.0),
        half_u=np.full(n, half_width),
        half_v=np.full(n, half_thickness),
        around=around,
        end_map=_onto_body(radius_at, sections),
    )


# --------------------------------------------------------------------------------------------
# Objects


def _box(extents: tuple[float, float, float], radius: float) -> Callable[[], trimesh.Trimesh]:
    def build() -> trimesh.Trimesh:
        return _rounded_box(extents, radius)

    return build


def _can_profile(radius: float, height: float, rim: float, recess: float) -> Array:
    """A can: flat wall, rolled seams of size ``rim`` at both ends, lids recessed by ``recess``."""
    r, h = radius, height
    return _clean_profile(
        [
            [(0.0, recess), (r - 2.0 * rim, recess), (r - 1.2 * rim, 0.0)],
            _arc(r - 0.5 * rim, 0.5 * rim, 0.5 * rim, -np.pi / 2.0, 0.0, 4),
            # two shallow beads on the wall, as on food cans
            [(r, 0.30 * h - rim), (r - 0.25 * rim, 0.30 * h), (r, 0.30 * h + rim)],
            [(r, 0.70 * h - rim), (r - 0.25 * rim, 0.70 * h), (r, 0.70 * h + rim)],
            _arc(r - 0.5 * rim, h - 0.5 * rim, 0.5 * rim, 0.0, np.pi / 2.0, 4),
            [(r - 1.2 * rim, h), (r - 2.0 * rim, h - recess), (0.0, h - recess)],
        ]
    )


def _can(radius: float, height: float, rim: float, recess: float) -> Callable[[], trimesh.Trimesh]:
    def build() -> trimesh.Trimesh:
        return _revolve(_can_profile(radius, height, rim, recess), sections=96)

    return build


def _wine_bottle() -> trimesh.Trimesh:
    r, h = 0.037, 0.24
    shoulder_z = np.linspace(0.150, 0.196, 24)
    shoulder = PchipInterpolator(
        [0.140, 0.150, 0.172, 0.190, 0.196, 0.206], [r, r, 0.027, 0.0155, 0.0138, 0.0135]
    )
    profile = _clean_profile(
        [
            [(0.0, 0.014)],
            # the punt: a dome pushed up into the bottom
            np.column_stack(
                (
                    np.linspace(0.0, 0.029, 10)[1:],
                    0.014 * np.cos(np.linspace(0.0, np.pi / 2, 10)[1:]),
                )
            ),
            _arc(r - 0.006, 0.006, 0.006, -np.pi / 2.0, 0.0, 6),
            np.column_stack((shoulder(shoulder_z), shoulder_z)),
            [(0.0135, 0.229), (0.0158, 0.2305), (0.0158, 0.2385), (0.0148, h), (0.0, h)],
        ]
    )
    return _revolve(profile, sections=_SECTIONS)


def _mustard_bottle() -> trimesh.Trimesh:
    r, h = 0.048, 0.19
    body_z = np.linspace(0.012, 0.150, 32)
    body = PchipInterpolator(
        [0.0, 0.012, 0.06, 0.110, 0.130, 0.145, 0.150],
        [r - 0.004, r, r, r - 0.002, 0.036, 0.020, 0.0175],
    )
    profile = _clean_profile(
        [
            [(0.0, 0.0), (r - 0.010, 0.0)],
            _arc(r - 0.010, 0.010, 0.010, -np.pi / 2.0, -0.25, 5),
            np.column_stack((body(body_z), body_z)),
            # screw cap, then the nozzle cone and its tip
            [
                (0.0180, 0.152),
                (0.0180, 0.171),
                (0.0120, 0.173),
                (0.0045, 0.1885),
                (0.0030, h),
                (0.0, h),
            ],
        ]
    )
    mesh = _revolve(profile, sections=_SECTIONS)
    # Flatten the body (not the cap) to the oval section of the real bottle.
    v = np.array(mesh.vertices)
    v[:, 1] *= 0.62 + 0.38 * _smoothstep(0.110, 0.150, v[:, 2])
    mesh.vertices = v
    return mesh


def _mug() -> trimesh.Trimesh:
    r, h, t, tb = 0.040, 0.082, 0.004, 0.007
    profile = _clean_profile(
        [
            [(0.0, 0.0)],
            _arc(r - 0.004, 0.004, 0.004, -np.pi / 2.0, 0.0, 5),
            _arc(r - t / 2.0, h - t / 2.0, t / 2.0, 0.0, np.pi, 8),
            _arc(r - t - 0.005, tb + 0.005, 0.005, 0.0, -np.pi / 2.0, 6),
            [(0.0, tb)],
        ]
    )
    body = _revolve(profile, sections=_SECTIONS)

    def radius_at(z: Array) -> Array:
        return np.full_like(z, r)

    handle = _handle(radius_at, 0.066, 0.018, 0.030, 0.0065, 0.0045, _SECTIONS)
    return _concatenate([body, handle])


def _bowl() -> trimesh.Trimesh:
    ro, h, t = 0.080, 0.052, 0.004
    s0 = 0.55  # where the outer wall meets the flat base, as an ellipse angle
    zb = h * (1.0 - np.cos(s0))
    s_out = np.linspace(s0, np.pi / 2.0, 24)
    s_in = np.linspace(np.pi / 2.0, 0.0, 28)
    foot = 0.004
    rf = ro * np.sin(s0)
    profile = _clean_profile(
        [
            [(0.0, zb - foot), (rf - 0.004, zb - foot), (rf - 0.001, zb - foot + 0.001)],
            [(rf, zb)],
            np.column_stack((ro * np.sin(s_out), h - h * np.cos(s_out)))[1:],
            _arc(ro - t / 2.0, h, t / 2.0, 0.0, np.pi, 8),
            np.column_stack(((ro - t) * np.sin(s_in), h - (h - zb - t) * np.cos(s_in))),
        ]
    )
    return _revolve(profile, sections=96)


def _pitcher() -> trimesh.Trimesh:
    h, t, tb, sections = 0.205, 0.004, 0.006, 96
    outer = PchipInterpolator(
        [0.0, 0.04, 0.08, 0.13, 0.17, 0.205], [0.052, 0.059, 0.060, 0.054, 0.047, 0.049]
    )
    z_out = np.linspace(0.004, h - t / 2.0, 30)
    z_in = z_out[::-1]
    z_in = z_in[z_in > tb + 0.004]
    profile = _clean_profile(
        [
            [(0.0, 0.0), (float(outer(0.0)) - 0.004, 0.0)],
            np.column_stack((outer(z_out), z_out)),
            _arc(float(outer(h - t / 2.0)) - t / 2.0, h - t / 2.0, t / 2.0, 0.0, np.pi, 8),
            np.column_stack((outer(z_in) - t, z_in)),
            [(float(outer(tb + 0.004)) - t - 0.004, tb), (0.0, tb)],
        ]
    )
    body = _revolve(profile, sections=sections)
    # Pull the rim out into a spout on the -x side (opposite the handle).
    v = np.array(body.vertices)
    theta = np.arctan2(v[:, 1], v[:, 0])
    lobe = np.maximum(-np.cos(theta), 0.0) ** 6
    w = np.clip((v[:, 2] - 0.13) / (h - 0.13), 0.0, None) ** 2
    v[:, :2] *= (1.0 + 0.35 * w * lobe)[:, None]
    body.vertices = v

    r_out = np.asarray(outer(z_out), dtype=np.float64)

    def radius_at(z: Array) -> Array:
        # the revolved surface follows the sampled profile linearly between samples
        return np.interp(z, z_out, r_out)

    handle = _handle(radius_at, 0.168, 0.058, 0.040, 0.009, 0.0055, sections, n=72)
    return _concatenate([body, handle])


def _cup() -> trimesh.Trimesh:
    rb, rt, h, t, tb = 0.028, 0.039, 0.095, 0.0022, 0.003
    lip = 0.0018  # radius of the rolled bead at the rim, a little more than half the wall

    def r_mid(z: float) -> float:  # the wall's mid-surface radius
        return rb - t / 2.0 + (rt - rb) * z / h

    cz = h - lip
    # The bead meets the outer wall (r = mid + t/2) at angle a_out below the horizontal and the
    # inner wall (r = mid - t/2) at pi - a_out; the arc runs counter-clockwise over the top.
    a_out = -np.arccos(t / 2.0 / lip)
    profile = _clean_profile(
        [
            [(0.0, 0.0), (rb - 0.002, 0.0), (rb, 0.002)],
            _arc(r_mid(cz), cz, lip, a_out, np.pi - a_out, 14),
            [(r_mid(tb + 0.002) - t / 2.0, tb + 0.002), (rb - t - 0.002, tb), (0.0, tb)],
        ]
    )
    return _revolve(profile, sections=_SECTIONS)


def _orange() -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=0.0365)
    mesh.apply_scale((1.0, 1.0, 0.92))
    return _orient_outward(_finish(np.asarray(mesh.vertices), np.asarray(mesh.faces)))


def _banana() -> trimesh.Trimesh:
    rc, span, n = 0.125, 1.45, 90
    a = np.linspace(-span / 2.0, span / 2.0, 2001)
    dense = np.column_stack((rc * np.sin(a), rc * (1.0 - np.cos(a)), np.zeros_like(a)))
    path = _resample_by_length(dense, n)
    s = np.linspace(0.0, 1.0, n)
    r0, r_stem, r_tip = 0.0175, 0.0045, 0.0035
    radius = np.where(
        s < 0.5,
        r_stem + (r0 - r_stem) * _smoothstep(0.05, 0.38, s),
        r_tip + (r0 - r_tip) * (1.0 - _smoothstep(0.70, 1.0, s)),
    )
    return _sweep_tube(
        path,
        plane_normal=(0.0, 0.0, 1.0),
        half_u=radius * 0.95,
        half_v=radius,
        around=30,
        shape=lambda phi: 1.0 + 0.06 * np.cos(5.0 * phi),  # the ridged, pentagonal section
        tip_start=0.0,
        tip_end=0.004,
    )


def _hammer() -> trimesh.Trimesh:
    lh, n = 0.205, 60
    head_ext = (0.115, 0.026, 0.030)
    z = np.linspace(0.0, lh, n)
    grip = 1.0 + 0.12 * (1.0 - _smoothstep(0.0, 0.12, z))  # a wider grip at the bottom
    chamfer = 0.85 + 0.15 * _smoothstep(0.0, 0.003, z)
    path = np.column_stack((np.zeros(n), np.zeros(n), z))
    handle = _sweep_tube(
        path,
        plane_normal=(1.0, 0.0, 0.0),
        half_u=0.0115 * grip * chamfer,
        half_v=0.0080 * grip * chamfer,
        around=28,
    )
    # The head's bottom face is flat within |y| < 0.010 (> the handle's 0.0080 * 1.0): the
    # handle's top cap lies in that face.
    head = _rounded_box(head_ext, 0.003)
    head.apply_translation((0.0, 0.0, lh + head_ext[2] / 2.0))
    return _concatenate([handle, head])


def _obj(
    name: str,
    description: str,
    category: str,
    ycb: str,
    builder: Callable[[], trimesh.Trimesh],
    shells: int = 1,
) -> BuiltinObject:
    return BuiltinObject(
        name=name,
        description=description,
        category=category,
        ycb_analogue=ycb,
        watertight_expected=True,
        shells=shells,
        builder=builder,
    )


_OBJECTS: tuple[BuiltinObject, ...] = (
    _obj(
        "cracker_box",
        "Tall cereal-style box, 6 x 15.8 x 21 cm, 3 mm rounded edges.",
        "box",
        "003_cracker_box",
        _box((0.060, 0.158, 0.210), 0.003),
    ),
    _obj(
        "sugar_box",
        "Narrow tall box, 3.8 x 9 x 17.5 cm, 3 mm rounded edges.",
        "box",
        "004_sugar_box",
        _box((0.038, 0.090, 0.175), 0.003),
    ),
    _obj(
        "gelatin_box",
        "Small flat box lying on its face, 8.9 x 7.3 x 2.8 cm, 2 mm rounded edges.",
        "box",
        "009_gelatin_box",
        _box((0.089, 0.073, 0.028), 0.002),
    ),
    _obj(
        "soup_can",
        "Food can, diameter 6.6 cm, height 10.1 cm, rolled seams, two wall beads.",
        "can",
        "005_tomato_soup_can",
        _can(0.033, 0.101, 0.002, 0.0008),
    ),
    _obj(
        "tall_can",
        "Tall tube can like a chips can, diameter 7.5 cm, height 23.5 cm.",
        "can",
        "001_chips_can",
        _can(0.0375, 0.235, 0.002, 0.0008),
    ),
    _obj(
        "tuna_can",
        "Flat can, diameter 8.5 cm, height 3.3 cm.",
        "can",
        "007_tuna_fish_can",
        _can(0.0425, 0.033, 0.0015, 0.0003),
    ),
    _obj(
        "mustard_bottle",
        "Squeeze bottle, oval body 9.6 x 6 cm, screw cap and nozzle, height 19 cm (solid).",
        "bottle",
        "006_mustard_bottle",
        _mustard_bottle,
    ),
    _obj(
        "wine_bottle",
        "Wine-style bottle scaled to 24 cm: body diameter 7.4 cm, punt, shoulder, neck, lip "
        "(solid).",
        "bottle",
        "(wine bottle; not in YCB)",
        _wine_bottle,
    ),
    _obj(
        "mug",
        "Mug, diameter 8 cm, height 8.2 cm, 4 mm wall, D-shaped handle (body and handle are "
        "two touching closed shells).",
        "mug",
        "025_mug",
        _mug,
        shells=2,
    ),
    _obj(
        "bowl",
        "Bowl, diameter 16 cm, height 5 cm, 4 mm wall, foot ring.",
        "bowl",
        "024_bowl",
        _bowl,
    ),
    _obj(
        "pitcher",
        "Pitcher, height 20.5 cm, bellied body, spout on -x, handle on +x (body and handle are "
        "two touching closed shells).",
        "pitcher",
        "019_pitcher_base",
        _pitcher,
        shells=2,
    ),
    _obj(
        "cup",
        "Tapered drinking cup, diameter 5.6 cm at the base and 7.8 cm at the top, height 9.5 cm, "
        "rolled lip, 2.2 mm wall.",
        "cup",
        "065_cups",
        _cup,
    ),
    _obj(
        "orange",
        "Slightly squashed sphere, diameter 7.3 cm, height 6.7 cm.",
        "fruit",
        "017_orange",
        _orange,
    ),
    _obj(
        "banana",
        "Curved tapered sweep with a ridged section, about 18 cm long, stem at one end.",
        "fruit",
        "011_banana",
        _banana,
    ),
    _obj(
        "hammer",
        "Hammer scaled to 23.5 cm: oval handle with a grip and a rounded-box head (two touching "
        "closed shells).",
        "tool",
        "048_hammer",
        _hammer,
        shells=2,
    ),
)


def builtin_objects() -> list[BuiltinObject]:
    """All built-in objects, in a fixed order."""
    return list(_OBJECTS)


def builtin_names() -> list[str]:
    """Names of the built-in objects, in the order of :func:`builtin_objects`."""
    return [o.name for o in _OBJECTS]


def get_builtin(name: str) -> BuiltinObject:
    """The built-in object called ``name``; ``KeyError`` listing the known names otherwise."""
    for o in _OBJECTS:
        if o.name == name:
            return o
    raise KeyError(f"unknown built-in object {name!r}; known: {', '.join(builtin_names())}")


def mesh_sha256(mesh: trimesh.Trimesh) -> str:
    """Content hash of a mesh's arrays.

    sha256 over: the vertices rounded to 1e-9 m as little-endian float64 (C order, -0.0
    written as 0.0), then the faces as little-endian int64. Independent of trimesh caches,
    normals and metadata.
    """
    v = np.round(np.asarray(mesh.vertices, dtype=np.float64), 9) + 0.0  # +0.0: -0.0 -> 0.0
    f = np.asarray(mesh.faces, dtype=np.int64)
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(v, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(f, dtype="<i8").tobytes())
    return h.hexdigest()


def builtin_sha256(obj: BuiltinObject | str) -> str:
    """:func:`mesh_sha256` of a built-in object's generated mesh (object or name)."""
    o = get_builtin(obj) if isinstance(obj, str) else obj
    return mesh_sha256(o.mesh())

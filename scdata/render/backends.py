"""Depth renderers behind one interface.

Every backend renders a *z-depth* image in the camera frame (OpenCV: z forward, metres) of one
mesh placed by ``camera_from_object``, sampled at pixel centres (see
:class:`scdata.camera.Intrinsics`); 0 marks pixels with no hit. Backends:

``osmesa``  pyrender off-screen on Mesa's OSMesa (software; needs ``libOSMesa.so``, Debian
            ``libosmesa6``). Fastest on CPU-only machines.
``egl``     pyrender off-screen on EGL (a GPU driver, or Mesa's llvmpipe without one).
``raycast`` Open3D's ``RaycastingScene`` (Embree): needs no GL at all; always available.

The GL platform is chosen in code when a pyrender backend is first created, by setting
``PYOPENGL_PLATFORM`` for this process just before pyrender is imported (never at
``import scdata``). PyOpenGL binds one platform per process: a process that created an
``osmesa`` renderer cannot create an ``egl`` one afterwards (and vice versa); use one backend
per worker process. One renderer (one GL context) serves all views of all objects of a worker.
"""

from __future__ import annotations

import ctypes.util
import os
import sys
from typing import Any, Protocol

import numpy as np
import trimesh
from numpy.typing import NDArray

from scdata.camera import OPENCV_TO_OPENGL, Intrinsics

BACKENDS = ("osmesa", "egl", "raycast")


class RendererUnavailable(RuntimeError):
    """The requested backend cannot run on this machine; the message says why."""


class DepthRenderer(Protocol):
    """What every backend provides."""

    name: str
    intrinsics: Intrinsics

    def set_mesh(self, mesh: trimesh.Trimesh) -> None:
        """Replace the scene's mesh (object frame, metres)."""

    def render_depth(self, camera_from_object: NDArray[np.float64]) -> NDArray[np.float32]:
        """z-depth image (height, width) float32 in metres, 0 where no surface is hit."""

    def close(self) -> None: ...


# --------------------------------------------------------------------------------------------
# Open3D ray casting
# --------------------------------------------------------------------------------------------
class RaycastRenderer:
    """Open3D ``RaycastingScene``: one ray per pixel centre, exact z-depth, no GL."""

    name = "raycast"

    def __init__(self, intrinsics: Intrinsics, nthreads: int = 0):
        import open3d as o3d

        self._o3d: Any = o3d
        self.intrinsics = intrinsics
        self._rays_cam = intrinsics.pixel_rays().reshape(-1, 3)  # z = 1, so t_hit is z-depth
        self._scene: Any = None
        self._nthreads = nthreads

    def set_mesh(self, mesh: trimesh.Trimesh) -> None:
        o3d = self._o3d
        scene = o3d.t.geometry.RaycastingScene(nthreads=self._nthreads)
        scene.add_triangles(
            o3d.core.Tensor(np.ascontiguousarray(mesh.vertices, dtype=np.float32)),
            o3d.core.Tensor(np.ascontiguousarray(mesh.faces, dtype=np.uint32)),
        )
        self._scene = scene

    def render_depth(self, camera_from_object: NDArray[np.float64]) -> NDArray[np.float32]:
        if self._scene is None:
            raise RuntimeError("RaycastRenderer: set_mesh() first")
        K = self.intrinsics
        obj_from_cam = np.linalg.inv(camera_from_object)
        dirs = self._rays_cam @ obj_from_cam[:3, :3].T
        rays = np.empty((len(dirs), 6), dtype=np.float32)
        rays[:, :3] = obj_from_cam[:3, 3]
        rays[:, 3:] = dirs
        t = self._scene.cast_rays(self._o3d.core.Tensor(rays), nthreads=self._nthreads)[
            "t_hit"
        ].numpy()
        depth = t.reshape(K.height, K.width).astype(np.float32)
        depth[~np.isfinite(depth) | (depth < K.znear) | (depth > K.zfar)] = 0.0
        return depth

    def close(self) -> None:
        self._scene = None


# --------------------------------------------------------------------------------------------
# pyrender (OSMesa / EGL)
# --------------------------------------------------------------------------------------------
def _gl_platform_in_use() -> str | None:
    if "OpenGL" in sys.modules or "pyrender" in sys.modules:
        return os.environ.get("PYOPENGL_PLATFORM")
    return None


def osmesa_available() -> tuple[bool, str]:
    """Whether libOSMesa can be found, and a reason when not."""
    if ctypes.util.find_library("OSMesa") is None:
        return False, "libOSMesa not found (Debian/Ubuntu: apt-get install libosmesa6)"
    return True, ""


def egl_available() -> tuple[bool, str]:
    if ctypes.util.find_library("EGL") is None:
        return False, "libEGL not found (Debian/Ubuntu: apt-get install libegl1 libgl1-mesa-dri)"
    return True, ""


class PyrenderRenderer:
    """pyrender off-screen depth rendering on ``osmesa`` or ``egl``.

    Accuracy note (found while testing against the ray caster): pyrender's EGL path draws into a
    4x multisampled framebuffer and resolves depth with ``glBlitFramebuffer``, which keeps one
    sub-sample per pixel: depth is then taken off the pixel centre (median 3.5e-4 m, silhouettes
    off by a pixel, on Mesa's llvmpipe). We render with pyrender's ``SEG`` flag, which disables
    ``GL_MULTISAMPLE`` so every sample holds the pixel-centre depth: EGL then agrees with the
    ray caster to ~1e-6 m, as OSMesa (which has no multisampled framebuffer) does.
    """

    def __init__(self, intrinsics: Intrinsics, platform: str = "osmesa"):
        if platform not in ("osmesa", "egl"):
            raise ValueError(
                f"PyrenderRenderer: platform must be 'osmesa' or 'egl', got {platform!r}"
            )
        ok, why = osmesa_available() if platform == "osmesa" else egl_available()
        if not ok:
            raise RendererUnavailable(f"{platform}: {why}")
        current = _gl_platform_in_use()
        if current is not None and current != platform:
            raise RendererUnavailable(
                f"{platform}: this process already bound PyOpenGL to {current!r}; "
                "use one GL backend per process"
            )
        # PyOpenGL reads PYOPENGL_PLATFORM once, when first imported: set it for this process
        # right before pyrender (and so OpenGL) is imported. Nothing is set at `import scdata`.
        os.environ["PYOPENGL_PLATFORM"] = platform
        try:
            import pyrender
        except Exception as e:
            raise RendererUnavailable(
                f"{platform}: cannot import pyrender ({type(e).__name__}: {e})"
            ) from None
        self._pyrender = pyrender
        self.name = platform
        self.intrinsics = intrinsics
        K = intrinsics
        self._scene = pyrender.Scene(bg_color=(0, 0, 0, 0))
        self._camera = pyrender.IntrinsicsCamera(K.fx, K.fy, K.cx, K.cy, znear=K.znear, zfar=K.zfar)
        self._cam_node = self._scene.add(self._camera, pose=np.eye(4))
        self._mesh_node: Any = None
        try:
            self._renderer = pyrender.OffscreenRenderer(K.width, K.height)
        except Exception as e:
            raise RendererUnavailable(
                f"{platform}: cannot create a GL context ({type(e).__name__}: {e})"
            ) from None
        self._flags = pyrender.RenderFlags.DEPTH_ONLY | pyrender.RenderFlags.SEG

    def set_mesh(self, mesh: trimesh.Trimesh) -> None:
        if self._mesh_node is not None:
            self._scene.remove_node(self._mesh_node)
        m = self._pyrender.Mesh.from_trimesh(mesh, smooth=False)
        self._mesh_node = self._scene.add(m, pose=np.eye(4))

    def render_depth(self, camera_from_object: NDArray[np.float64]) -> NDArray[np.float32]:
        if self._mesh_node is None:
            raise RuntimeError("PyrenderRenderer: set_mesh() first")
        # Object stays at the scene origin; the camera moves: pose = object_from_camera, in
        # OpenGL's camera axes (x right, y up, looking along -z).
        pose = np.linalg.inv(camera_from_object)
        pose[:3, :3] = pose[:3, :3] @ OPENCV_TO_OPENGL
        self._scene.set_pose(self._cam_node, pose)
        depth = self._renderer.render(
            self._scene, flags=self._flags, seg_node_map={self._mesh_node: (255, 255, 255)}
        )
        return np.asarray(depth, dtype=np.float32)

    def close(self) -> None:
        r = getattr(self, "_renderer", None)
        if r is not None:
            r.delete()
            self._renderer = None


def nvidia_gpu_present() -> bool:
    """Whether this machine has an NVIDIA GPU with its driver loaded (whose EGL renders on the
    GPU): the driver's ``/proc/driver/nvidia/version`` or a ``/dev/nvidiaN`` device."""
    if os.path.exists("/proc/driver/nvidia/version"):
        return True
    try:
        return any(n.startswith("nvidia") and n[6:].isdigit() for n in os.listdir("/dev"))
    except OSError:
        return False


def auto_order() -> tuple[str, ...]:
    """The GL backends ``auto`` tries, in order: ``egl`` first on an NVIDIA GPU (the GPU
    renders), else ``osmesa`` first (on a CPU, Mesa's OSMesa is the fastest; EGL would run on
    llvmpipe). ``raycast`` always comes last."""
    return ("egl", "osmesa") if nvidia_gpu_present() else ("osmesa", "egl")


def create_renderer(backend: str, intrinsics: Intrinsics) -> DepthRenderer:
    """Create a renderer. ``backend`` is one of :data:`BACKENDS` or ``"auto"``.

    ``auto`` tries the GL backends in :func:`auto_order` (``egl`` first where an NVIDIA GPU is
    present, else ``osmesa`` first), then ``raycast`` (which always works), and keeps the first
    that renders a test frame; ``renderer.name`` says which was chosen.
    """
    if backend == "raycast":
        return RaycastRenderer(intrinsics)
    if backend in ("osmesa", "egl"):
        return PyrenderRenderer(intrinsics, backend)
    if backend != "auto":
        raise ValueError(f"unknown renderer {backend!r}; choose one of auto, {', '.join(BACKENDS)}")
    errors = []
    for name in auto_order():
        try:
            r = PyrenderRenderer(intrinsics, name)
            r.set_mesh(trimesh.creation.box((0.1, 0.1, 0.1)))
            T = np.eye(4)
            T[2, 3] = 1.0
            if not (r.render_depth(T) > 0).any():
                raise RendererUnavailable(f"{name}: test frame came back empty")
            return r
        except RendererUnavailable as e:
            errors.append(str(e))
        except Exception as e:  # a broken GL stack can fail in many ways
            errors.append(f"{name}: {type(e).__name__}: {e}")
    r2 = RaycastRenderer(intrinsics)
    r2.fallback_reasons = errors  # type: ignore[attr-defined]
    return r2


def describe_choice(renderer: DepthRenderer) -> str:
    """One line saying which backend runs and, for a fallback, why the others did not."""
    reasons = getattr(renderer, "fallback_reasons", None)
    if reasons:
        return f"renderer: {renderer.name} (fallback; " + "; ".join(reasons) + ")"
    return f"renderer: {renderer.name}"

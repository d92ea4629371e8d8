"""Rendering: backends, depth -> points, noise, ground truth, and the per-object pipeline.

Heavy dependencies (pyrender, Open3D, libigl) load only when a backend or the pipeline is used.
"""

from __future__ import annotations

from typing import Any

from scdata.views import protocol_views

__all__ = [
    "ObjectSource",
    "RenderConfig",
    "builtin_sources",
    "create_renderer",
    "protocol_views",
    "render_object",
    "render_objects",
    "sources_from_paths",
]


def __getattr__(name: str) -> Any:
    if name in (
        "RenderConfig",
        "ObjectSource",
        "render_object",
        "render_objects",
        "builtin_sources",
        "sources_from_paths",
    ):
        from scdata.render import pipeline

        return getattr(pipeline, name)
    if name == "create_renderer":
        from scdata.render.backends import create_renderer

        return create_renderer
    raise AttributeError(f"module 'scdata.render' has no attribute {name!r}")

"""The shard preview PNG."""

from __future__ import annotations

from pathlib import Path

import trimesh

from scdata.render.pipeline import RenderConfig, render_objects, sources_from_paths
from scdata.report.shard_preview import preview_shard


def test_preview_png(tmp_path: Path) -> None:
    trimesh.creation.box((0.1, 0.06, 0.04)).export(tmp_path / "box.ply")
    cfg = RenderConfig(renderer="raycast", views="every:100", occupancy_resolution=32)
    s = render_objects(
        sources_from_paths([tmp_path / "box.ply"]), tmp_path / "out", cfg, progress=False
    )
    png = preview_shard(s.done[0].path or "", tmp_path / "p" / "box.png", n_views=3)
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert not list((tmp_path / "p").glob("*.tmp*"))

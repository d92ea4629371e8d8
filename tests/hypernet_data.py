"""Small rendered splits for the hypernetwork's tests: 2 training objects, 1 val, 1 holdout."""

from __future__ import annotations

from pathlib import Path

#: soup_can + cracker_box train; make_splits needs a non-empty val and holdout_models split, so a
#: third object is the validation object and a fourth the holdout.
OBJECTS = ("soup_can", "cracker_box", "mug", "banana")


def render_splits(
    tmp: Path,
    views: str,
    *,
    train_view_fraction: float = 0.8,
    occupancy_resolution: int = 48,
) -> Path:
    """Render :data:`OBJECTS` (raycast) at ``views`` into ``tmp/shards``, split by a list file
    into ``tmp/splits`` and return that folder."""
    from scdata.render.pipeline import RenderConfig, builtin_sources, render_objects
    from scdata.splits import make_splits
    from scdata.splits.assign import SplitConfig

    cfg = RenderConfig(renderer="raycast", views=views, occupancy_resolution=occupancy_resolution)
    render_objects(builtin_sources(list(OBJECTS)), tmp / "shards", cfg, progress=False)
    lists = tmp / "lists.yaml"
    train, val, holdout = OBJECTS[:2], OBJECTS[2], OBJECTS[3]
    lists.write_text(
        f"train_model_names: [{', '.join(train)}]\n"
        f"valid_model_names: [{val}]\nholdout_model_names: [{holdout}]\n"
    )
    split_cfg = SplitConfig(train_view_fraction=train_view_fraction)
    make_splits(tmp / "shards", tmp / "splits", split_cfg, lists)
    return tmp / "splits"

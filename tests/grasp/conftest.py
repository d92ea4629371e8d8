"""A small rendered split of built-in objects that fit the gripper, shared by the grasp tests."""

from __future__ import annotations

from pathlib import Path

import pytest

#: Built-in objects with a side under the 85 mm opening: train, train, validation, holdout.
OBJECTS = ("soup_can", "cracker_box", "sugar_box", "orange")


@pytest.fixture(scope="session")
def grasp_split_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from scdata.render.pipeline import RenderConfig, builtin_sources, render_objects
    from scdata.splits import make_splits
    from scdata.splits.assign import SplitConfig

    tmp = tmp_path_factory.mktemp("grasp_split")
    cfg = RenderConfig(renderer="raycast", views="every:242", occupancy_resolution=32)
    render_objects(builtin_sources(list(OBJECTS)), tmp / "shards", cfg, progress=False)
    lists = tmp / "lists.yaml"
    lists.write_text(
        f"train_model_names: [{OBJECTS[0]}, {OBJECTS[1]}]\n"
        f"valid_model_names: [{OBJECTS[2]}]\nholdout_model_names: [{OBJECTS[3]}]\n"
    )
    make_splits(tmp / "shards", tmp / "splits", SplitConfig(train_view_fraction=0.5), lists)
    return tmp / "splits"


@pytest.fixture(scope="session")
def grasp_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("coacd")

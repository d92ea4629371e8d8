"""The built-in recipes: builtin-demo is the demo's data (same settings; a subset built both
ways is equal array for array), usn-ycb reproduces USN's split as published and as corrected,
ycb-protocol pins the protocol's views and conventions; ``scdata build --list``."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import pytest

from scdata.recipes import build, builtin_recipe_names, load_recipe, parse_recipe
from scdata.recipes.build import write_recipe_split
from scdata.shard import write_shard
from tests.recipes.conftest import assert_same_arrays
from tests.splits.conftest import make_content

SPLIT_FILES = ("train_views", "holdout_views", "holdout_models", "val")
TESTS = Path(__file__).resolve().parents[1]


def test_builtin_names() -> None:
    assert builtin_recipe_names() == ["builtin-demo", "usn-ycb", "ycb-protocol"]


def test_builtin_demo_pins_the_demo_settings() -> None:
    """`scdata demo` renders builtin_sources(None) with RenderConfig(renderer, views=
    DEFAULT_VIEWS, seed) and splits with SplitConfig(seed=seed) (scdata/runs/demo.py)."""
    from scdata.objects import builtin_names
    from scdata.render.pipeline import RenderConfig
    from scdata.runs.demo import DEFAULT_VIEWS
    from scdata.splits.assign import SplitConfig

    r = load_recipe("builtin-demo")
    assert [o.name for o in r.objects] == builtin_names()
    assert all(o.builtin == o.name and o.source == "builtin" for o in r.objects)
    demo = RenderConfig(renderer="auto", views=DEFAULT_VIEWS, seed=0)
    got = r.render_config()
    assert got.renderer == demo.renderer and got.content_hash() == demo.content_hash()
    (spec,) = r.splits
    assert spec.list is None and asdict(SplitConfig(**spec.config)) == asdict(SplitConfig(seed=0))


def test_builtin_demo_subset_equals_demo_data(tmp_path: Path) -> None:
    """The same objects / views built as the demo builds them and by the recipe machinery:
    every split dataset equal (attributes, such as the recipe hash, may differ)."""
    from scdata.render.pipeline import RenderConfig, builtin_sources, render_objects
    from scdata.splits.assign import SplitConfig
    from scdata.splits.writer import make_splits

    doc = load_recipe("builtin-demo").data
    names = ["mug", "cup", "orange"]
    doc = {
        **doc,
        "objects": [o for o in doc["objects"] if o["name"] in names],
        # a coarser solid than the default 256^3 keeps the test fast (both sides the same)
        "render": {**doc["render"], "views": "every:200", "occupancy_resolution": 64},
        "splits": {"default": {"seed": 0, "n_val_objects": 1}},
    }
    r = parse_recipe(doc, "builtin-demo-subset")
    build(r, tmp_path / "built", progress=False)
    demo = tmp_path / "demo"
    cfg = RenderConfig(renderer="auto", views="every:200", seed=0, occupancy_resolution=64)
    render_objects(
        builtin_sources([o["name"] for o in doc["objects"]]), demo / "shards", cfg, progress=False
    )
    make_splits(demo / "shards", demo / "splits", SplitConfig(seed=0, n_val_objects=1))
    n = 0
    for s in SPLIT_FILES:
        n += assert_same_arrays(
            tmp_path / "built/splits/default" / f"{s}.h5", demo / "splits" / f"{s}.h5"
        )
    assert n > 100


def test_build_list_cli(capsys: pytest.CaptureFixture[str]) -> None:
    from scdata.cli.main import main

    assert main(["build", "--list"]) == 0
    out = capsys.readouterr().out
    for name in builtin_recipe_names():
        assert f"{name}:" in out
    assert "15 objects x 61 views = 915 views" in out
    assert "14 objects x 726 views = 10164 views" in out
    assert "needs: no network" in out and "ycb-benchmarks.s3.amazonaws.com" in out
    assert "unpinned: 14 source(s)" in out
    assert main(["build"]) == 2


def test_shipped_usn_list_is_the_published_one() -> None:
    from scdata.recipes.recipe import builtin_data_file

    shipped = builtin_data_file("usn_default_train_test_split.yaml").read_bytes()
    assert shipped == (TESTS / "data/published/default_train_test_split.yaml").read_bytes()


def test_ycb_protocol_recipe() -> None:
    r = load_recipe("ycb-protocol")
    cfg = r.render_config()
    assert cfg.views == "protocol" and tuple(cfg.conventions) == ("varley", "hyperpcr")
    assert len(r.objects) == 14 and all(o.name[:3].isdigit() for o in r.objects)
    assert all(
        o.sha256 == "unpinned" and o.url and o.url.startswith("{ycb}/data/google/")
        for o in r.objects
    )
    assert r.url_of(r.objects[0]).startswith("https://ycb-benchmarks.s3.amazonaws.com/data/google/")


def test_usn_ycb_splits_as_published_and_corrected(tmp_path: Path) -> None:
    r = load_recipe("usn-ycb")
    shards = tmp_path / "shards"
    for i, o in enumerate(r.objects):
        write_shard(shards / f"{o.name}.h5", make_content(o.name, 10, seed=i))
    specs = {s.name: s for s in r.splits}
    pub = write_recipe_split(r, specs["as_published"], shards, tmp_path / "pub")
    kinds = {d.kind: d for d in pub}
    assert set(kinds) == {"leak", "inverted_ratio", "no_validation"}
    assert kinds["leak"].names == ("soft_scrub_2lb_4oz",)
    assert "20/80" in kinds["inverted_ratio"].message
    m = json.loads((tmp_path / "pub/manifest.json").read_text())
    assert m["as_published"] and m["recipe_sha256"] == r.sha256
    assert set(m["list_meta"]["not_built"]) == {n for n, _ in r.unavailable}
    assert m["shards"]["soft_scrub_2lb_4oz"]["role"] == "train+holdout"
    assert m["splits"]["val"]["n_samples"] == 0
    assert sorted(m["splits"]["holdout_models"]["objects"]) == [
        "block_of_wood_6in",
        "melissa_doug_farm_fresh_fruit_banana",
        "play_go_rainbow_stakin_cups_2_orange",
        "soft_scrub_2lb_4oz",
    ]

    fixed = write_recipe_split(r, specs["corrected"], shards, tmp_path / "fixed")
    assert fixed == []
    m = json.loads((tmp_path / "fixed/manifest.json").read_text())
    assert m["shards"]["soft_scrub_2lb_4oz"]["role"] == "holdout"
    assert m["splits"]["val"]["n_objects"] == 2
    assert any("soft_scrub_2lb_4oz" in c for c in m["list_meta"]["corrections"])
    tv, hv = m["splits"]["train_views"]["n_samples"], m["splits"]["holdout_views"]["n_samples"]
    assert tv == 4 * hv  # 80/20 (10 views per object: 8 / 2)

"""List formats: USN YAML, four-key JSON, original file paths; round trip of our own output."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from scdata.splits.assign import ObjectInfo, SplitConfig, SplitError, assign
from scdata.splits.lists import (
    assignment_to_json,
    assignment_to_yaml_dict,
    normalize_entry,
    parse_json_lists,
    parse_yaml_lists,
    read_list_file,
)


def objs(n: int = 8) -> list[ObjectInfo]:
    return [
        ObjectInfo(f"o{i}", tuple(f"{j}_1_2" for j in range(10)), f"h{i}", "ycb" if i < 3 else "gd")
        for i in range(n)
    ]


def test_usn_yaml_groups(tmp_path: Path) -> None:
    doc = {
        "grasp_database_objects": {
            "train_model_names": ["o3", "o4", "o5"],
            "holdout_model_names": ["o6"],
        },
        "ycb_objects": {"train_model_names": ["o0", "o1"], "holdout_model_names": ["o2"]},
    }
    p = tmp_path / "default_train_test_split.yaml"
    p.write_text(yaml.safe_dump(doc))
    lists = read_list_file(p)
    assert sorted(lists.objects["train_views"]) == ["o0", "o1", "o3", "o4", "o5"]
    assert sorted(lists.objects["holdout_models"]) == ["o2", "o6"]
    a = assign(objs(), SplitConfig(n_val_objects=1), lists)
    assert a.roles["o7"] == "excluded"
    assert sum(r == "val" for r in a.roles.values()) == 1


def test_yaml_errors(tmp_path: Path) -> None:
    with pytest.raises(SplitError, match="unknown key"):
        parse_yaml_lists({"weird": [1]}, "x.yaml")
    with pytest.raises(SplitError, match="more than once"):
        parse_yaml_lists({"train_model_names": ["a", "a"]}, "x.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [unclosed")
    with pytest.raises(SplitError, match=r"bad\.yaml: cannot parse"):
        read_list_file(bad)
    with pytest.raises(SplitError, match="no such list file"):
        read_list_file(tmp_path / "missing.json")


def test_json_sample_ids_names_and_paths() -> None:
    d = {
        "train_models_train_views": ["o0/0_1_2", "/data/ycb/o0/pointclouds/_1_1_2_pc.pcd"],
        "train_models_holdout_views": ["o0/2_1_2"],
        "holdout_models_holdout_views": ["o1"],
        "valid_models_valid_views": ["o2"],
    }
    lists = parse_json_lists(d, "s.json")
    assert lists.samples["train_views"] == ["o0/0_1_2", "o0/1_1_2"]
    assert lists.objects["holdout_models"] == ["o1"]
    a = assign(objs(3), lists=lists)
    assert a.samples["train_views"] == ["o0/0_1_2", "o0/1_1_2"]
    assert len(a.samples["holdout_models"]) == 10
    assert a.excluded["o0/3_1_2"] == "not_in_list_file"
    with pytest.raises(SplitError, match="unknown key"):
        parse_json_lists({"train": []}, "s.json")


def test_normalize_entry() -> None:
    assert normalize_entry("a/b/mug/pointclouds/_3_0_10_pc.npy") == "mug/3_0_10"
    assert normalize_entry("mug/3_0_10") == "mug/3_0_10"
    assert normalize_entry("mug") == "mug"


def test_round_trip_json_and_yaml(tmp_path: Path) -> None:
    o = objs()
    a = assign(o, SplitConfig(seed=5, n_val_objects=2))
    j = tmp_path / "split.json"
    j.write_text(json.dumps(assignment_to_json(a)))
    b = assign(o, lists=read_list_file(j))
    assert b.samples == a.samples
    y = tmp_path / "split.yaml"
    ydoc = assignment_to_yaml_dict(a, {x.name: x.source for x in o})
    assert set(ydoc) == {"ycb_objects", "gd_objects"}
    y.write_text(yaml.safe_dump(ydoc))
    c = assign(o, SplitConfig(seed=5), read_list_file(y))
    # the YAML carries objects; with the same seed the views come out the same
    assert c.samples == a.samples

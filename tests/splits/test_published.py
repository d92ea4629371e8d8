"""Published split lists read as they are: USN's real YAML (tests/data/published, byte for byte
as published), USN's built YAML (!!python/tuple), the seed's pairs JSON, Varley's text files;
``--as-published`` keeps defects and records them; without it they are errors naming the flag."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import pytest
import yaml

from scdata.splits.assign import ObjectInfo, SplitConfig, SplitError, assign
from scdata.splits.defects import defects_of, header_lines
from scdata.splits.inspect import format_info, info
from scdata.splits.lists import published_yaml_loader, read_list_file
from scdata.splits.writer import make_splits
from tests.splits.conftest import ShardFactory

DATA = Path(__file__).resolve().parents[1] / "data" / "published"
USN = DATA / "default_train_test_split.yaml"
LEAKED = ["avocado_poisson_000", "soft_scrub_2lb_4oz"]


def usn_names() -> list[str]:
    doc = yaml.safe_load(USN.read_text())
    names = {n for g in doc.values() for v in g.values() for n in v}
    return sorted(names)


def objs(names: list[str], n_views: int = 10) -> list[ObjectInfo]:
    return [ObjectInfo(n, tuple(f"{j}_0_0" for j in range(n_views)), f"h{n}") for n in names]


def test_real_usn_list_refused_by_default_naming_the_flag() -> None:
    with pytest.raises(SplitError, match=r"avocado_poisson_000.*--as-published"):
        read_list_file(USN)


def test_real_usn_list_as_published() -> None:
    lists = read_list_file(USN, as_published=True)
    # 427 + 14 training entries as published: 426 + 14 names, avocado listed twice
    assert lists.duplicates == {"train_views": {"avocado_poisson_000": 2}}
    assert len(lists.objects["train_views"]) == 426 + 14
    assert len(lists.objects["holdout_models"]) == 165 + 5
    names = usn_names()
    a = assign(objs(names), SplitConfig(as_published=True), lists)
    kinds = {d.kind: d for d in a.defects}
    assert set(kinds) == {"duplicate", "leak", "no_validation"}
    assert kinds["leak"].names == tuple(LEAKED)
    assert "leaks 2 object(s) between train and holdout_models" in kinds["leak"].message
    assert "avocado_poisson_000" in kinds["duplicate"].message
    for n in LEAKED:
        assert a.roles[n] == "train+holdout"
        hm = [s for s in a.samples["holdout_models"] if s.startswith(n + "/")]
        tr = [
            s
            for s in a.samples["train_views"] + a.samples["holdout_views"]
            if s.startswith(n + "/")
        ]
        assert len(hm) == 10 and len(tr) == 10  # all views on both sides: the list as published
    assert a.samples["val"] == []  # the list names no validation objects
    # and without the flag the assignment itself refuses the leak, naming the flag
    with pytest.raises(SplitError, match=r"soft_scrub_2lb_4oz.*--as-published"):
        lists2 = read_list_file(USN, as_published=True)
        lists2.duplicates = {}
        lists2.as_published = False
        assign(objs(names), SplitConfig(), lists2)


def test_inverted_ratio_recorded_when_kept() -> None:
    lists = read_list_file(USN, as_published=True)
    a = assign(objs(usn_names()), SplitConfig(as_published=True, train_view_fraction=0.2), lists)
    inv = [d for d in a.defects if d.kind == "inverted_ratio"]
    assert len(inv) == 1 and "20/80" in inv[0].message


def _built_yaml(tmp_path: Path) -> Path:
    """A USN built split as USN's build_dataset.py writes it (yaml.dump of tuples, flow style)."""
    root = "/home/u/training_data"

    def pair(db: str, obj: str, v: str) -> tuple[str, str]:
        return (
            f"{root}/{db}/{obj}/pointclouds/_{v}_x.pcd",
            f"{root}/{db}/{obj}/pointclouds/_{v}_y.pcd",
        )

    tr = [pair("grasp_database", "a_poisson_000", f"{j}_0_0") for j in range(2)]
    ho = [pair("grasp_database", "a_poisson_000", f"{j}_0_0") for j in range(2, 10)]
    hm = [pair("ycb", "b", f"{j}_0_0") for j in range(10)]
    tr += [pair("ycb", "b", "0_0_0")]  # b in train too: a leak
    tr += [tr[0]]  # a view listed twice
    ho += [tr[1]]  # a view in train_views and holdout_views
    doc = {
        "train_model_names": ["a_poisson_000", "b", "a_poisson_000"],
        "holdout_model_names": ["b"],
        "patch_size": 40,
        "train_models_train_views": tr,
        "train_models_holdout_views": ho,
        "holdout_models_holdout_views": hm,
    }
    p = tmp_path / "train_test_dataset.yaml"
    p.write_text(yaml.dump(doc, default_flow_style=True))
    assert "!!python/tuple" in p.read_text()
    return p


def test_usn_built_yaml(tmp_path: Path) -> None:
    p = _built_yaml(tmp_path)
    with pytest.raises(SplitError, match="--as-published"):
        read_list_file(p)
    lists = read_list_file(p, as_published=True)
    assert lists.meta["patch_size"] == 40
    assert lists.samples["train_views"][:2] == ["a_poisson_000/0_0_0", "a_poisson_000/1_0_0"]
    assert lists.duplicates["train_views"] == {"a_poisson_000": 2, "a_poisson_000/0_0_0": 2}
    a = assign(objs(["a_poisson_000", "b"]), SplitConfig(as_published=True), lists)
    kinds = {d.kind for d in a.defects}
    assert kinds == {"duplicate", "leak", "shared_samples", "inverted_ratio", "no_validation"}
    assert a.samples["holdout_models"] == [f"b/{j}_0_0" for j in range(10)]
    assert "b/0_0_0" in a.samples["train_views"]


def test_built_yaml_loader_is_safe(tmp_path: Path) -> None:
    # the one extra tag is !!python/tuple; object construction stays refused
    bad = tmp_path / "evil.yaml"
    bad.write_text("train_models_train_views: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(SplitError, match="cannot parse"):
        read_list_file(bad)
    assert yaml.load("[!!python/tuple [1, 2]]", Loader=published_yaml_loader()) == [(1, 2)]
    with pytest.raises(yaml.YAMLError):
        yaml.load("!!python/name:os.system", Loader=published_yaml_loader())
    with pytest.raises(yaml.YAMLError):  # the safe loader itself was not changed
        yaml.safe_load("[!!python/tuple [1, 2]]")


def test_seed_pairs_json() -> None:
    doc = {
        "train_models_train_views": [
            [
                "training_data/grasp_database/avocado_poisson_000/pointclouds/_0_0_0_",
                "training_data/grasp_database/avocado_poisson_000/pointclouds/_0_0_0_",
            ]
        ],
        "train_models_holdout_views": [["x/avocado_poisson_000/pointclouds/_1_0_0_", "y"]],
        "holdout_models_holdout_views": ["b"],
        "valid_models_valid_views": ["c"],
    }
    from scdata.splits.lists import parse_json_lists

    lists = parse_json_lists(doc, "seed.json")
    assert lists.samples["train_views"] == ["avocado_poisson_000/0_0_0"]
    assert lists.samples["holdout_views"] == ["avocado_poisson_000/1_0_0"]
    with pytest.raises(SplitError, match=r"seed\.json: train_models_train_views\[0\]"):
        parse_json_lists({"train_models_train_views": [["a", "b", "c"]]}, "seed.json")


def test_varley_text_files(tmp_path: Path) -> None:
    d = tmp_path / "lists"
    d.mkdir()
    (d / "train_models_train_views.txt").write_text(
        "# Varley-style list\n/data/o0/pointclouds/_0_0_0_pc.pcd\n/data/o0/pointclouds/_1_0_0_pc.pcd\n\n"
    )
    (d / "train_models_holdout_views.txt").write_text("o0/2_0_0\n")
    (d / "holdout_models_holdout_views.txt").write_text("o1\n")
    (d / "valid_models_valid_views.txt").write_text("o2\n")
    lists = read_list_file(d)
    assert lists.samples["train_views"] == ["o0/0_0_0", "o0/1_0_0"]
    a = assign(objs(["o0", "o1", "o2"], 3), lists=lists)
    assert a.samples["holdout_views"] == ["o0/2_0_0"]
    with pytest.raises(SplitError, match="no split list files"):
        read_list_file(tmp_path)


def test_as_published_split_folder_records_defects(
    make_shards: ShardFactory, tmp_path: Path
) -> None:
    shards = make_shards(names=["a", "b", "c", "d"], views=(6, 6))
    lst = tmp_path / "usn.yaml"
    lst.write_text(
        "ycb_objects:\n  train_model_names: [a, b, a, c]\n  holdout_model_names: [d, c]\n"
    )
    with pytest.raises(SplitError, match="--as-published"):
        make_splits(shards, tmp_path / "s0", SplitConfig(), lst)
    out = tmp_path / "s1"
    make_splits(shards, out, SplitConfig(as_published=True), lst)
    m = json.loads((out / "manifest.json").read_text())
    assert m["as_published"] is True
    kinds = [d["kind"] for d in m["defects"]]
    assert kinds == ["duplicate", "leak", "no_validation"]
    assert m["shards"]["c"]["role"] == "train+holdout"
    for f in ("train_views", "holdout_models", "val"):
        assert [d.kind for d in defects_of(out / f"{f}.h5")] == kinds
    with h5py.File(out / "val.h5", "r") as f:
        assert int(f.attrs["n_samples"]) == 0
    assert [d.kind for d in defects_of(out)] == kinds
    text = format_info(info(out))
    assert "leaks 1 object(s) between train and holdout_models: c" in text
    assert "--as-published" in text
    assert "leaks 1 object(s)" in format_info(info(out / "holdout_models.h5"))
    assert header_lines(defects_of(out))[0].startswith("WARNING")
    from scdata.splits.inspect import verify

    assert verify(out) == []


def test_split_cli_as_published(
    make_shards: ShardFactory, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from scdata.cli.main import main

    shards = make_shards(names=["a", "b", "c"], views=(6, 6))
    lst = tmp_path / "usn.yaml"
    lst.write_text("ycb_objects:\n  train_model_names: [a, b]\n  holdout_model_names: [c, b]\n")
    assert main(["split", str(shards), "--out", str(tmp_path / "x"), "--list", str(lst)]) == 1
    assert "--as-published" in capsys.readouterr().err
    out = tmp_path / "y"
    assert (
        main(["split", str(shards), "--out", str(out), "--list", str(lst), "--as-published"]) == 0
    )
    assert "leaks 1 object(s) between train and holdout_models: b" in capsys.readouterr().out
    assert main(["info", str(out)]) == 0
    assert "leaks 1 object(s)" in capsys.readouterr().out


def test_score_summary_states_the_defects(make_shards: ShardFactory, tmp_path: Path) -> None:
    """A score summary built on a split kept as published says so on top (summary.md) and
    records the defects (summary.json's run.split_defects); a clean split's says nothing."""
    from scdata.completion import Completion
    from scdata.metrics.schema import ScoreConfig
    from scdata.runs.score import score_split
    from scdata.splits.reader import open_split

    shards = make_shards(names=["a", "b", "c", "d"], views=(4, 4))
    lst = tmp_path / "usn.yaml"
    lst.write_text("ycb_objects:\n  train_model_names: [a, b, c]\n  holdout_model_names: [d, c]\n")
    pub, clean = tmp_path / "pub", tmp_path / "clean"
    make_splits(shards, pub, SplitConfig(as_published=True), lst)
    make_splits(shards, clean, SplitConfig(n_val_objects=1))
    for folder, expect in ((pub, True), (clean, False)):
        path = folder / "holdout_models.h5"
        with open_split(path) as sp:
            comps = {
                s.sample_id: Completion.from_points(s.sample_id, s.gt_points_camera) for s in sp
            }
        out = tmp_path / f"scores_{folder.name}"
        score_split(path, comps, out, ScoreConfig(fps_points=None), progress=False, n_boot=20)
        md = (out / "summary.md").read_text()
        run = json.loads((out / "summary.json").read_text())["run"]
        if expect:
            assert md.splitlines()[2].startswith("WARNING: published split kept as published")
            assert "leaks 1 object(s) between train and holdout_models: c" in md
            assert [d["kind"] for d in run["split_defects"]] == ["leak", "no_validation"]
        else:
            assert "WARNING" not in md and run["split_defects"] == []

"""info and verify: summaries, and each kind of damage found and named."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from scdata.splits import SplitConfig, format_info, info, make_splits, verify


@pytest.fixture
def split_dir(make_shards, tmp_path: Path) -> Path:  # type: ignore[no-untyped-def]
    shards = make_shards(7, (12, 20), folder="shards", fail_every=4)
    make_splits(
        shards, tmp_path / "splits", SplitConfig(seed=1, n_val_objects=1, apply_varley_filter=True)
    )
    return tmp_path / "splits"


def test_info_split_dir_and_files(split_dir: Path) -> None:
    d = info(split_dir)
    m = json.loads((split_dir / "manifest.json").read_text())
    assert d["kind"] == "split_dir"
    for s, meta in m["splits"].items():
        assert d["splits"][s]["n_samples"] == meta["n_samples"]
        assert d["splits"][s]["flags"]["varley_pass"] == meta["n_samples"]  # filter applied
    assert d["excluded"] == {"varley_filter": len(m["excluded"])} and m["excluded"]
    text = format_info(d)
    assert "train_views" in text and "varley filter applied" in text
    f = info(split_dir / "val.h5")
    assert f["kind"] == "split_file" and f["schema_version"] == 1
    sh = info(split_dir.parent / "shards")
    assert sh["kind"] == "shard_dir" and sh["n_objects"] == 7
    assert sh["n_views"] == sum(m["shards"][n]["n_views"] for n in m["shards"])
    assert "shards" in format_info(sh)
    json.dumps(d)


def test_verify_clean(split_dir: Path) -> None:
    assert verify(split_dir) == []
    assert verify(split_dir / "train_views.h5") == []
    assert verify(split_dir.parent / "shards") == []


def test_verify_truncated(split_dir: Path, tmp_path: Path) -> None:
    d = tmp_path / "copy"
    shutil.copytree(split_dir, d)
    f = d / "holdout_views.h5"
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])
    probs = verify(d)
    assert probs and all("holdout_views.h5" in str(p) for p in probs)
    assert any("sha256" in p.message for p in probs)


def test_verify_modified_dataset(split_dir: Path, tmp_path: Path) -> None:
    d = tmp_path / "copy"
    shutil.copytree(split_dir, d)
    with h5py.File(d / "train_views.h5", "r+") as f:
        f["samples/camera_from_object"][0, 0, 3] += 1.0
    probs = verify(d)
    msgs = [str(p) for p in probs]
    assert any("train_views.h5" in m and "content hash" in m for m in msgs)
    with h5py.File(d / "val.h5", "r+") as f:
        del f["samples/offsets"]
    assert any("val.h5:/samples/offsets" in str(p) for p in verify(d))


def _scribble(f: Path, dataset: str) -> None:
    with h5py.File(f, "r") as h:
        off = h[dataset].id.get_chunk_info(0).byte_offset
    raw = bytearray(f.read_bytes())
    raw[off + 8 : off + 72] = bytes(np.random.default_rng(0).integers(0, 256, 64, dtype=np.uint8))
    f.write_bytes(bytes(raw))


@pytest.mark.parametrize("dataset", ["partial/points", "grids/varley/gt_filled"])
def test_verify_corrupt_chunk(split_dir: Path, tmp_path: Path, dataset: str) -> None:
    d = tmp_path / "copy"
    shutil.copytree(split_dir, d)
    _scribble(d / "train_views.h5", dataset)
    probs = [str(p) for p in verify(d / "train_views.h5")]
    assert any(f"train_views.h5:/{dataset}" in m for m in probs), probs
    assert any("sha256" in str(p) for p in verify(d))


def test_verify_missing_and_shard_damage(split_dir: Path, tmp_path: Path) -> None:
    d = tmp_path / "copy"
    shutil.copytree(split_dir, d)
    (d / "val.h5").unlink()
    assert any("val.h5" in str(p) and "missing" in str(p) for p in verify(d))
    sh = tmp_path / "shards_copy"
    shutil.copytree(split_dir.parent / "shards", sh)
    victim = sorted(sh.glob("*.h5"))[0]
    with h5py.File(victim, "r+") as h:
        del h["partial/offsets"]
    assert any(victim.name in str(p) and "/partial/offsets" in str(p) for p in verify(sh))
    assert verify(tmp_path / "nope")[0].message == "no such file or folder"

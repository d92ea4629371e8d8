"""Split files written from synthetic shards, read back and compared to the shards directly."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from scdata.camera import transform_points
from scdata.shard import Shard, ShardError
from scdata.splits import SplitConfig, SplitFileError, fixed_size, make_splits, open_split
from scdata.splits.assign import SPLITS


@pytest.fixture
def split_dir(make_shards, tmp_path: Path) -> Path:  # type: ignore[no-untyped-def]
    shards = make_shards(8, (12, 30), folder="shards")
    make_splits(shards, tmp_path / "splits", SplitConfig(seed=7, n_val_objects=2))
    return tmp_path / "splits"


def test_files_and_manifest(split_dir: Path) -> None:
    m = json.loads((split_dir / "manifest.json").read_text())
    for s in SPLITS:
        assert (split_dir / f"{s}.h5").is_file()
        assert m["splits"][s]["n_samples"] > 0
    assert m["config"]["seed"] == 7 and m["seeds"] == {"seed": 7}
    assert "h5py" in m["versions"]
    assert (split_dir / "split.json").is_file() and (split_dir / "split.yaml").is_file()
    assert not list(split_dir.glob("*.tmp-*"))
    roles = {n: e["role"] for n, e in m["shards"].items()}
    assert sorted(roles.values()).count("val") == 2


def test_samples_match_shards(split_dir: Path) -> None:
    shards = split_dir.parent / "shards"
    total = 0
    for s in SPLITS:
        with open_split(split_dir / f"{s}.h5") as sp:
            total += len(sp)
            for smp in sp:
                with Shard(shards / f"{smp.object_name}.h5") as sh:
                    v = sh.view_position(smp.view_id)
                    np.testing.assert_array_equal(smp.partial_points, sh.partial_points(v))
                    np.testing.assert_array_equal(smp.camera_from_object, sh.camera_from_object(v))
                    np.testing.assert_array_equal(smp.gt_points_object, sh.surface_points())
                    for c in ("varley", "hyperpcr"):
                        for k in ("partial_surface", "gt_surface", "gt_filled"):
                            np.testing.assert_array_equal(smp.grid(c, k), sh.grid(c, k, v))
                        assert smp.grid_spec(c) == sh.grid_spec(c, v)
                    assert smp.view_index == tuple(int(x) for x in sh.view_index()[v])
                    assert smp.flags["varley_pass"] == bool(sh.flags()["varley_pass"][v])
                    assert smp.intrinsics == sh.intrinsics
                    expect = transform_points(sh.camera_from_object(v), sh.surface_points())
                    np.testing.assert_allclose(smp.gt_points_camera, expect, atol=1e-6)
    m = json.loads((split_dir / "manifest.json").read_text())
    assert total == sum(e["n_views"] for e in m["shards"].values())


def test_random_access_by_index_and_id(split_dir: Path) -> None:
    with open_split(split_dir / "train_views.h5") as sp:
        ids = sp.sample_ids()
        assert len(ids) == len(sp) == len(set(ids))
        rng = np.random.default_rng(0)
        for i in rng.integers(0, len(sp), 20):
            a = sp[int(i)]
            b = sp[a.sample_id]
            assert a.index == b.index == int(i) and a.sample_id == ids[int(i)]
            np.testing.assert_array_equal(a.partial_points, b.partial_points)
        assert sp[-1].sample_id == ids[-1]
        with pytest.raises(IndexError):
            sp[len(sp)]
        with pytest.raises(KeyError, match="no sample"):
            sp["nope/0_0_0"]
        chunks = list(sp.iter_chunks(7))
        assert [s.sample_id for c in chunks for s in c] == ids
        assert all(len(c) == 7 for c in chunks[:-1])


def test_fixed_size_points(split_dir: Path) -> None:
    with open_split(split_dir / "val.h5", n_points=40, seed=3, grids=None) as sp:
        for smp in sp:
            assert smp.partial_points.shape == (40, 3)
            assert not smp.packed_grids
        a, b = sp[0], sp[0]
        np.testing.assert_array_equal(a.partial_points, b.partial_points)
    with open_split(split_dir / "val.h5") as raw:
        full = raw[0].partial_points
    # every fixed-size row is one of the original points; all originals kept when padding
    rows = {tuple(r) for r in full}
    assert all(tuple(r) in rows for r in a.partial_points)
    if len(full) <= 40:
        assert {tuple(r) for r in a.partial_points} == rows
    rng = np.random.default_rng(0)
    pts = np.arange(30, dtype=np.float32).reshape(10, 3)
    sub = fixed_size(pts, 4, rng)
    assert len({tuple(r) for r in sub}) == 4
    pad = fixed_size(pts, 25, rng)
    assert {tuple(r) for r in pad} == {tuple(r) for r in pts}
    with pytest.raises(ValueError, match="empty"):
        fixed_size(pts[:0], 4, rng, "x")


def test_torch_dataset(split_dir: Path) -> None:
    torch = pytest.importorskip("torch")
    from scdata.splits import SplitDataset

    ds = SplitDataset(split_dir / "holdout_views.h5", n_points=64, grids=[("varley", "gt_filled")])
    item = ds[0]
    assert item["partial"].shape == (64, 3) and item["partial"].dtype == torch.float32
    assert item["grid/varley/gt_filled"].shape == (40, 40, 40)
    loader = torch.utils.data.DataLoader(ds, batch_size=4, num_workers=0)
    batch = next(iter(loader))
    assert batch["partial"].shape == (4, 64, 3)
    import pickle

    ds2 = pickle.loads(pickle.dumps(ds))
    assert ds2[1]["sample_id"] == ds[1]["sample_id"]


def test_bad_inputs(make_shards, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    shards = make_shards(8, (12, 14), folder="bad")
    (shards / "broken.h5").write_bytes(b"not hdf5 at all")
    with pytest.raises(ShardError, match=r"broken\.h5"):
        make_splits(shards, tmp_path / "out")
    assert not (tmp_path / "out" / "manifest.json").exists()
    (shards / "broken.h5").unlink()
    with pytest.raises(SplitFileError, match="no such split file"):
        open_split(tmp_path / "nothing.h5")
    with pytest.raises(SplitFileError, match="is a folder"):
        open_split(shards)
    with pytest.raises(SplitFileError, match="not an scdata split"):
        open_split(next(shards.glob("*.h5")))


def test_duplicate_meshes_refused(make_shards, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from scdata.splits import SplitError

    shards = make_shards(
        names=["a", "b", "c", "d", "e", "f", "g"], views=(12, 12), mesh_sha256="same"
    )
    with pytest.raises(SplitError, match="same mesh"):
        make_splits(shards, tmp_path / "o")
    make_splits(shards, tmp_path / "o", SplitConfig(allow_duplicates=True, n_val_objects=1))
    assert (tmp_path / "o" / "manifest.json").is_file()

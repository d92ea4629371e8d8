"""The torch dataset: lazy per-process HDF5 handles (never inherited under fork), a fresh
input draw per epoch keyed by (seed, epoch, index), and ``collate`` for variable-size clouds."""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from scdata.splits.assign import SplitConfig
from scdata.splits.reader import fixed_size, open_split, sample_rng
from scdata.splits.torch_dataset import SplitDataset, collate, epoch_rng
from scdata.splits.writer import make_splits

torch = pytest.importorskip("torch")


@pytest.fixture
def split_file(make_shards, tmp_path: Path) -> Path:  # type: ignore[no-untyped-def]
    shards = make_shards(6, (12, 30), folder="shards")
    make_splits(shards, tmp_path / "splits", SplitConfig(seed=7, n_val_objects=1))
    return tmp_path / "splits" / "train_views.h5"


def test_lazy_handle_and_pickling(split_file: Path) -> None:
    ds = SplitDataset(split_file, n_points=32)
    assert ds._split is None  # nothing open after construction
    _ = ds[0]
    assert ds._split is not None and ds._pid == os.getpid()
    clone = pickle.loads(pickle.dumps(ds))
    assert clone._split is None and len(clone) == len(ds)
    assert torch.equal(clone[3]["partial"], ds[3]["partial"])
    # a handle made in another process is never used: a changed pid reopens
    old = ds._split
    ds._pid = -12345
    _ = ds[1]
    assert ds._split is not old and ds._pid == os.getpid()
    ds.close()


def _child_reads(ds: SplitDataset, q: Any) -> None:
    item = ds[2]
    q.put((ds._pid == os.getpid(), ds._split is not None, item["sample_id"]))


@pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="no fork on this platform")
def test_fork_opens_its_own_handle(split_file: Path) -> None:
    ds = SplitDataset(split_file, n_points=16)
    parent_id = ds[2]["sample_id"]
    parent_handle = ds._split
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_child_reads, args=(ds, q))
    p.start()
    own, opened, sid = q.get(timeout=120)
    p.join(60)
    assert own and opened and sid == parent_id
    assert ds._split is parent_handle  # the parent's handle is untouched


def test_epoch_draws(split_file: Path) -> None:
    ds = SplitDataset(split_file, n_points=8)
    with open_split(split_file, n_points=8) as sp:
        bench_draw = sp[5].partial_points  # epoch 0 = the reader's (and the bench's) draw
    e0 = ds[5]["partial"].numpy()
    np.testing.assert_array_equal(e0, bench_draw)
    ds.set_epoch(1)
    e1 = ds[5]["partial"].numpy()
    assert ds[5]["epoch"] == 1 and not np.array_equal(e0, e1)
    np.testing.assert_array_equal(e1, ds[5]["partial"].numpy())  # same epoch: same draw
    with open_split(split_file) as sp:
        full = sp[5].partial_points
    np.testing.assert_array_equal(e1, fixed_size(full, 8, epoch_rng(0, 1, 5)))
    assert {tuple(r) for r in e1} <= {tuple(r) for r in full}
    # epoch 0 of the epoch RNG is the reader's RNG
    assert epoch_rng(3, 0, 9).random() == sample_rng(3, 9).random()
    assert epoch_rng(3, 1, 9).random() != epoch_rng(3, 2, 9).random()
    with pytest.raises(ValueError):
        ds.set_epoch(-1)
    # worker processes see the epoch set before iterating (workers are made per epoch)
    loader = torch.utils.data.DataLoader(ds, batch_size=4, num_workers=2, collate_fn=collate)
    ds.set_epoch(2)
    b = next(iter(loader))
    assert b["epoch"].tolist() == [2, 2, 2, 2]
    np.testing.assert_array_equal(b["partial"][1].numpy(), fixed_size(
        open_split(split_file)[1].partial_points, 8, epoch_rng(0, 2, 1)))  # fmt: skip


def test_collate_variable_sizes(split_file: Path) -> None:
    ds = SplitDataset(split_file, n_points=None, grids=[("varley", "gt_filled")])
    items = [ds[i] for i in range(5)]
    sizes = [len(it["partial"]) for it in items]
    assert len(set(sizes)) > 1  # the fixture's clouds differ in size
    b = collate(items)
    assert b["partial"].shape == (5, max(sizes), 3)
    assert b["partial_lengths"].tolist() == sizes
    assert b["partial_mask"].sum(1).tolist() == sizes
    for k, it in enumerate(items):
        n = sizes[k]
        assert torch.equal(b["partial"][k, :n], it["partial"])
        assert not b["partial"][k, n:].any()
    assert b["grid/varley/gt_filled"].shape == (5, 40, 40, 40)
    assert b["sample_id"] == [it["sample_id"] for it in items]
    assert b["index"].tolist() == [0, 1, 2, 3, 4]
    with pytest.raises(ValueError, match="empty"):
        collate([])
    loader = torch.utils.data.DataLoader(ds, batch_size=3, collate_fn=collate)
    assert next(iter(loader))["partial"].shape[0] == 3

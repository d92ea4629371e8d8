"""Comparing HDF5 outputs in tests: every dataset (dtype, shape, values) and every attribute."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import h5py
import numpy as np


def h5_tree(path: Path) -> dict[str, Any]:
    """Every dataset's values and every group's / dataset's attributes."""
    out: dict[str, Any] = {}

    def attrs(o: Any) -> dict[str, Any]:
        return {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in o.attrs.items()}

    with h5py.File(path, "r") as f:
        out["/@attrs"] = attrs(f)

        def visit(name: str, o: Any) -> None:
            if isinstance(o, h5py.Dataset):
                out[name] = (o.dtype.str, o.shape, o[()])
            out[name + "@attrs"] = attrs(o)

        f.visititems(visit)
    return out


def assert_same_h5(a: Path, b: Path) -> None:
    ta, tb = h5_tree(a), h5_tree(b)
    assert ta.keys() == tb.keys(), f"{a.name}: {set(ta) ^ set(tb)}"
    for k, va in ta.items():
        vb = tb[k]
        if isinstance(va, tuple):
            assert va[:2] == vb[:2], f"{a.name}:{k}"
            np.testing.assert_array_equal(va[2], vb[2], err_msg=f"{a.name}:{k}")
        else:
            assert va == vb, f"{a.name}:{k}"


def assert_same_shard_dirs(a: Path, b: Path) -> None:
    names = sorted(p.name for p in a.glob("*.h5"))
    assert names and names == sorted(p.name for p in b.glob("*.h5"))
    for n in names:
        assert_same_h5(a / n, b / n)

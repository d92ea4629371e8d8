"""The split / info / verify CLI end to end on synthetic shards."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from scdata.cli.main import main
from tests.splits.conftest import make_content


@pytest.fixture
def shards(tmp_path: Path) -> Path:
    from scdata.shard import write_shard

    d = tmp_path / "shards"
    for i in range(6):
        write_shard(d / f"o{i}.h5", make_content(f"o{i}", 12, seed=i))
    return d


def test_split_verify_info(
    shards: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "splits"
    assert main(["split", str(shards), "--out", str(out), "--seed", "4", "--val-objects", "1"]) == 0
    assert "train_views" in capsys.readouterr().out
    assert main(["verify", str(out)]) == 0
    assert "OK" in capsys.readouterr().out
    assert main(["info", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["kind"] == "split_dir" and d["splits"]["val"]["n_objects"] == 1
    assert main(["info", str(shards)]) == 0
    assert "6 shards" in capsys.readouterr().out
    (out / "val.h5").write_bytes(b"garbage")
    assert main(["verify", str(out)]) == 1
    assert "val.h5" in capsys.readouterr().err


def test_split_errors(shards: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert (
        main(["split", str(shards), "--out", str(tmp_path / "o"), "--train-view-fraction", "1.2"])
        == 1
    )
    assert "train_view_fraction" in capsys.readouterr().err
    lst = tmp_path / "l.yaml"
    lst.write_text("train_model_names: [o0, ghost]\nholdout_model_names: [o1]\n")
    assert main(["split", str(shards), "--out", str(tmp_path / "o"), "--list", str(lst)]) == 1
    assert "ghost" in capsys.readouterr().err
    assert main(["split", str(tmp_path / "none"), "--out", str(tmp_path / "o")]) == 1
    assert not (tmp_path / "o" / "manifest.json").exists()

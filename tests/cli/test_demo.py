"""``scdata demo`` end to end on a tiny subset (6 objects, 3 views): render, split, bench, report."""

from __future__ import annotations

from pathlib import Path

import pytest

from scdata.cli.main import build_parser
from scdata.runs.demo import DEMO_ADAPTERS, _train_hypernet, run_demo
from scdata.splits.assign import SplitConfig


def test_demo_small(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    objs = ["soup_can", "cracker_box", "orange", "mug", "bowl", "banana"]
    res = run_demo(out, views="first:3", limit=3, progress=False, objects=objs,
                   split_config=SplitConfig(seed=0, n_val_objects=1))  # fmt: skip
    assert res.files["report_html"] == out / "report" / "report.html"
    assert "| oracle |" in res.headline and "Completion quality" in res.headline
    md = (out / "report" / "report.md").read_text()
    for name in DEMO_ADAPTERS:
        assert f"| {name} |" in md
    assert "| oracle | 1.000 [1.000, 1.000] |" in md
    assert (out / "report" / "figures" / "gallery_confidence_mirror.png").is_file()
    assert (out / "splits" / "manifest.json").is_file()


def test_demo_cli_defaults() -> None:
    a = build_parser().parse_args(["demo"])
    assert a.views == "every:12" and a.limit == 120 and a.out == "scdata-demo"


def test_demo_with_hypernet(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("torch")
    out = tmp_path / "demo"
    objs = ["soup_can", "cracker_box", "orange", "mug", "bowl", "banana"]
    kw = dict(views="first:3", limit=2, progress=False, objects=objs, adapters=("partial",),
              split_config=SplitConfig(seed=0, n_val_objects=1), hypernet_steps=2)  # fmt: skip
    run_demo(out, **kw)  # type: ignore[arg-type]
    md = (out / "report" / "report.md").read_text()
    assert "| partial |" in md and "| hypernet-tiny |" in md
    assert (out / "hypernet" / "last.pt").is_file()
    capsys.readouterr()
    run_demo(out, **kw)  # type: ignore[arg-type]  # rerun: the trained run is reused
    assert "already has 2 steps" in capsys.readouterr().err
    # a run folder trained with another recipe is refused, not silently reused
    with pytest.raises(ValueError, match="another training config"):
        _train_hypernet(out / "splits", out / "hypernet", 2, 1, False, print)


def test_demo_cli_hypernet_flag() -> None:
    assert build_parser().parse_args(["demo"]).hypernet_steps == 0
    assert build_parser().parse_args(["demo", "--hypernet-steps", "50"]).hypernet_steps == 50

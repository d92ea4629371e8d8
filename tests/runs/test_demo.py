"""``scdata demo`` end to end on a tiny subset (6 objects, 3 views): render, split, bench, report.

The demo renders at a smaller occupancy solid and fewer surface points than the full protocol
(:data:`SMALL_RENDER`: what the tests check does not depend on them), and its run is made once
per test session: ``test_demo_with_hypernet`` starts from a copy of its rendered shards and
splits (render and split from nothing: ``test_demo_small``)."""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from scdata.cli.main import build_parser
from scdata.runs.demo import DEMO_ADAPTERS, _train_hypernet, run_demo
from scdata.splits.assign import SplitConfig
from tests.conftest import shared_build

OBJECTS = ["soup_can", "cracker_box", "orange", "mug", "bowl", "banana"]
#: RenderConfig fields the demo's tests override (the demo's own: 256^3, 16384 points).
SMALL_RENDER: dict[str, Any] = {"occupancy_resolution": 64, "n_surface_points": 4096}


@contextmanager
def _small_render() -> Iterator[None]:
    """``run_demo``'s ``RenderConfig(...)`` made with :data:`SMALL_RENDER` meanwhile."""
    from scdata.render import pipeline

    real = pipeline.RenderConfig

    def small(**kw: Any) -> Any:
        return real(**{**SMALL_RENDER, **kw})

    with pytest.MonkeyPatch.context() as m:
        m.setattr(pipeline, "RenderConfig", small)
        yield


@pytest.fixture
def small_render() -> Iterator[None]:
    with _small_render():
        yield


def _build_demo(out: Path) -> None:
    with _small_render():
        res = run_demo(out / "demo", views="first:3", limit=3, progress=False, objects=OBJECTS,
                       split_config=SplitConfig(seed=0, n_val_objects=1))  # fmt: skip
    record = {"report_html": str(res.files["report_html"]), "headline": res.headline}
    (out / "result.json").write_text(json.dumps(record))


@pytest.fixture(scope="module")
def demo_small(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    """(the demo's folder, what ``run_demo`` returned: report_html, headline); read-only."""
    root = shared_build(tmp_path_factory, "demo_small", _build_demo)
    return root / "demo", json.loads((root / "result.json").read_text())


def test_demo_small(demo_small: tuple[Path, dict[str, Any]]) -> None:
    out, res = demo_small
    assert Path(res["report_html"]) == out / "report" / "report.html"
    assert "| oracle |" in res["headline"] and "Completion quality" in res["headline"]
    md = (out / "report" / "report.md").read_text()
    for name in DEMO_ADAPTERS:
        assert f"| {name} |" in md
    assert "| oracle | 1.000 [1.000, 1.000] |" in md
    assert (out / "report" / "figures" / "gallery_confidence_mirror.png").is_file()
    assert (out / "splits" / "manifest.json").is_file()


def test_demo_cli_defaults() -> None:
    a = build_parser().parse_args(["demo"])
    assert a.views == "every:12" and a.limit == 120 and a.out == "scdata-demo"


def test_demo_with_hypernet(
    demo_small: tuple[Path, dict[str, Any]],
    small_render: None,
    tmp_path: Path,
) -> None:
    pytest.importorskip("torch")
    out = tmp_path / "demo"
    for part in ("shards", "splits"):  # the same render and split: resumed, not redone
        shutil.copytree(demo_small[0] / part, out / part)
    kw = dict(views="first:3", limit=2, progress=False, objects=OBJECTS, adapters=("partial",),
              split_config=SplitConfig(seed=0, n_val_objects=1), hypernet_steps=2)  # fmt: skip
    run_demo(out, **kw)  # type: ignore[arg-type]
    md = (out / "report" / "report.md").read_text()
    assert "| partial |" in md and "| hypernet-tiny |" in md
    assert (out / "hypernet" / "last.pt").is_file()
    # a rerun reuses the trained run (what run_demo calls, without redrawing its report)
    said: list[str] = []
    _train_hypernet(out / "splits", out / "hypernet", 2, 0, False, said.append)
    assert any("already has 2 steps; reusing it" in m for m in said), said
    # a run folder trained with another recipe is refused, not silently reused
    with pytest.raises(ValueError, match="another training config"):
        _train_hypernet(out / "splits", out / "hypernet", 2, 1, False, print)


def test_demo_cli_hypernet_flag() -> None:
    assert build_parser().parse_args(["demo"]).hypernet_steps == 0
    assert build_parser().parse_args(["demo", "--hypernet-steps", "50"]).hypernet_steps == 50

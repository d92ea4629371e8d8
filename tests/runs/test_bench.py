"""The bench loop and the report on small synthetic splits: oracle / partial sanity, failing
adapters recorded per sample, resume, the report's files and its table's rows and columns."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from scdata.adapters.base import InputSpec, ModelInput, PointsOutput
from scdata.adapters.registry import load_adapter
from scdata.report.html import write_report
from scdata.runs.bench import BenchConfig, run_bench, select_indices
from scdata.shard import write_shard
from scdata.splits.assign import SplitConfig
from scdata.splits.writer import make_splits
from tests.conftest import run_cli
from tests.splits.conftest import make_content

SPLITS = ("train_views", "holdout_views", "holdout_models")


@pytest.fixture(scope="module")
def split_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("bench")
    for i in range(6):
        write_shard(root / "shards" / f"obj_{i}.h5", make_content(f"obj_{i}", 10, seed=i))
    make_splits(root / "shards", root / "splits", SplitConfig(seed=0, n_val_objects=1))
    return root / "splits"


class Flaky:
    """Raises for one sample, NaN for another, wrong shape for a third, None for a fourth."""

    name = "flaky"
    input_spec = InputSpec(n_points=64, frame="camera")

    def complete(self, inputs: Sequence[ModelInput]) -> list[object]:
        out: list[object] = []
        for i in inputs:
            k = i.extras["index"] % 5
            if k == 0:
                raise RuntimeError(f"boom on {i.sample_id}")
            out.append(
                PointsOutput(np.full((4, 3), np.nan)) if k == 1
                else PointsOutput(i.points[:, :2]) if k == 2
                else None if k == 3
                else PointsOutput(i.points)
            )  # fmt: skip
        return out


def _cfg(**kw: object) -> BenchConfig:
    base: dict[str, object] = {"progress": False, "gallery": 2, "chunk_size": 8, "batch_size": 4}
    base.update(kw)
    return BenchConfig(**base)  # type: ignore[arg-type]


def test_oracle_partial_and_failures(split_dir: Path, tmp_path: Path) -> None:
    ads = [load_adapter("partial"), load_adapter("oracle"), Flaky()]
    res = run_bench(ads, split_dir, tmp_path / "r", _cfg())  # type: ignore[list-item]
    by = {(r.adapter, r.split): r for r in res.runs}
    for s in SPLITS:
        orc = by["oracle", s].rows
        assert all(r["status"] == "ok" for r in orc)
        assert all(r["jaccard_surface_varley"] == 1.0 for r in orc)
        assert all(r["jaccard_surface_hyperpcr"] == 1.0 for r in orc)
        assert max(r["chamfer_l1"] for r in orc) < 1e-7
        part = by["partial", s].rows
        d1 = np.array([r["d1_l1_mean"] for r in part])
        d2 = np.array([r["d2_l1_mean"] for r in part])
        assert d1.max() < 3e-3 and d2.min() > 5 * d1.max()  # noise only vs missing surface
        fl = by["flaky", s].rows
        bad = [r for r in fl if r["status"] != "ok"]
        assert all(r["status"] == "failed" and r["reason"].startswith("adapter:") for r in bad)
        assert any(r["status"] == "ok" for r in fl)
    reasons = " ".join(r["reason"] for run in res.runs if run.adapter == "flaky" for r in run.rows)
    for word in ("boom", "NaN", "shape", "nothing"):
        assert word in reasons, word
    n_bad = sum(
        1 for run in res.runs if run.adapter == "flaky" for r in run.rows if r["status"] != "ok"
    )
    n_all = sum(len(run.rows) for run in res.runs if run.adapter == "flaky")
    assert 0 < n_bad < n_all
    files = write_report(res)
    for k in ("report_md", "report_html", "scores", "summary", "timings", "failures",
              "gallery_confidence_partial", "gallery_distance_flaky"):  # fmt: skip
        assert files[k].is_file(), k
    assert "gallery_confidence_oracle" not in files  # a reference: no gallery
    assert set(res.gallery_picks) == {"partial", "flaky"}
    assert [p.role for p, _ in res.gallery_picks["partial"]] == [
        "best 1",
        "best 2",
        "median",
        "worst 2",
        "worst 1",
    ]
    md = files["report_md"].read_text()
    table = md[md.index("**Completion quality") :].split("\n\n")[1].splitlines()
    assert table[0].startswith("| model | train_views: jaccard_surface_hyperpcr [95% CI]")
    assert len(table[0].split("|")) - 2 == 1 + 4 * len(SPLITS)  # + n ok / n per split
    assert [ln.split("|")[1].strip() for ln in table[2:]] == ["partial", "oracle", "flaky"]
    assert "| oracle | 1.000 [1.000, 1.000] |" in md
    assert "failed" in md
    html = files["report_html"].read_text()
    assert "data:image/png;base64," in html and "name='viewport'" in html
    assert "id='scv-data'" in html or 'id="scv-data"' in html  # the 3-D viewer's samples
    # offline: nothing is loaded from elsewhere
    for ref in ("src='http", 'src="http', "<link", "@import", "<iframe"):
        assert ref not in html, ref


def test_resume_and_limit(split_dir: Path, tmp_path: Path) -> None:
    cfg = _cfg(limit=5, gallery=0)
    a = run_bench([load_adapter("partial")], split_dir, tmp_path / "r", cfg)
    assert all(len(r.rows) <= 5 for r in a.runs) and all(r.chunks_resumed == 0 for r in a.runs)
    b = run_bench([load_adapter("partial")], split_dir, tmp_path / "r", cfg)
    assert all(r.chunks_resumed == r.chunks_total for r in b.runs)
    for x, y in zip(a.runs, b.runs):
        assert [r["sample_id"] for r in x.rows] == [r["sample_id"] for r in y.rows]
        np.testing.assert_allclose([r["chamfer_l1"] for r in x.rows],
                                   [r["chamfer_l1"] for r in y.rows])  # fmt: skip
    assert select_indices(100, 5, 0, "s") == select_indices(100, 5, 0, "s")
    assert select_indices(100, 5, 0, "s") != select_indices(100, 5, 1, "s")
    assert select_indices(3, 5, 0, "s") == [0, 1, 2]


def test_cli_bench_with_external_adapter(split_dir: Path, tmp_path: Path) -> None:
    # no figures: test_oracle_partial_and_failures draws them
    from scdata.cli.main import main

    out = tmp_path / "cli"
    rc = main(["bench", str(split_dir), "--out", str(out), "--adapter", "partial",
               "--adapter", "oracle", "--adapter", "examples.example_adapter:Factory",
               "--adapter-arg", "n_points=2000", "--limit", "4", "--no-progress",
               "--no-plots"])  # fmt: skip
    assert rc == 0
    md = (out / "report.md").read_text()
    assert "| example-sphere |" in md and "| partial |" in md


def test_cli_bench_no_plots_draws_nothing_and_refuses_a_gallery(
    split_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from scdata.cli.main import main

    out = tmp_path / "np"
    argv = ["bench", str(split_dir), "--out", str(out), "--adapter", "partial", "--limit", "2",
            "--splits", "train_views", "--no-progress", "--no-plots"]  # fmt: skip
    assert main([*argv, "--gallery", "2"]) == 2
    assert "--gallery draws figures: it does nothing with --no-plots" in capsys.readouterr().err
    assert not out.exists()  # refused before anything was written
    assert main(argv) == 0
    md = (out / "report.md").read_text()
    assert "| partial |" in md and "](figures/" not in md
    assert not list(out.rglob("*.png")) and (out / "scores.csv").is_file()
    bench = json.loads((out / "runs" / "bench.json").read_text())
    assert not any(bench["gallery_picks"].values())  # no gallery pass: nothing would show it


def test_cli_bad_adapter_path(tmp_path: Path) -> None:
    r = run_cli(["bench", str(tmp_path), "--out", str(tmp_path / "o"),
                 "--adapter", "nopkg.nomod:Factory"])  # fmt: skip
    assert r.returncode == 2
    assert "cannot import module 'nopkg.nomod'" in r.stderr
    assert "Traceback" not in r.stderr


def test_report_states_defects_and_provenance(
    split_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import scdata.splits.defects as D

    res = run_bench([load_adapter("partial")], split_dir, tmp_path / "r",
                    _cfg(limit=3, gallery=0, splits=("holdout_models",)))  # fmt: skip
    files = write_report(res, figures=False)
    md = files["report_md"].read_text()
    assert "None: the split files record no defect" in md and "| scdata | 0.1.0 |" in md
    assert "holdout_models.h5" in md and "WARNING" not in md
    leak = D.Defect("leak", "2 objects are in training and in holdout_models: a, b", ("a", "b"))
    monkeypatch.setattr(D, "defects_of", lambda p: [leak])
    md = write_report(res, figures=False)["report_md"].read_text()
    assert md.index("WARNING: published split kept as published") < md.index("**Completion")
    assert "| leak | 2 objects are in training and in holdout_models: a, b | a, b |" in md

"""``scdata bench --grasp``: grasp success beside Jaccard in the bench report, from the
completions the bench saved, on the samples it scored."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("mujoco", reason="the grasp metric needs scdata[grasp] (mujoco)")
pytest.importorskip("coacd", reason="the grasp metric needs scdata[grasp] (coacd)")

from scdata.cli.main import main
from scdata.runs.files import read_rows_csv


def test_bench_grasp_table(
    grasp_split_dir: Path, grasp_cache: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "report"
    rc = main(["bench", str(grasp_split_dir), "--adapter", "partial", "--adapter", "oracle",
               "--splits", "train_views", "--limit", "3", "--gallery", "0", "--no-progress",
               "--grasp", "--grasp-top-k", "1", "--grasp-cache", str(grasp_cache), "--out", str(out)])  # fmt: skip
    assert rc == 0
    printed = capsys.readouterr().out
    assert "**Grasp success by split**" in printed and "grasp top-1" in printed
    md = (out / "report.md").read_text()
    assert md.index("Completion quality") < md.index("Grasp success by split")
    rows = {}
    for a in ("partial", "oracle"):
        g = read_rows_csv(out / "grasp" / a / "train_views" / "samples.csv")
        assert len(g) == 3 and all(r["status"] == "ok" for r in g)  # the bench's 3 samples only
        rows[a] = g
        assert (out / "completions" / a / "train_views").is_dir()
        assert (out / "grasp" / a / "train_views" / "grasps.png").is_file()
    bench = read_rows_csv(out / "scores.csv")
    assert {r["sample_id"] for r in bench if r["adapter"] == "oracle"} == {
        r["sample_id"] for r in rows["oracle"]
    }
    assert all(r["jaccard_surface_hyperpcr"] == 1.0 for r in rows["oracle"])
    assert sum(r["top1_success"] for r in rows["oracle"]) >= 2
    section = md[md.index("Grasp success by split") :]
    oracle_row = next(ln for ln in section.splitlines() if ln.startswith("| oracle |"))
    assert len(oracle_row.strip("|").split("|")) == 4  # model + top-1 [CI], top-1 rate, Jaccard
    assert oracle_row.rstrip(" |").endswith("1.000")  # the oracle's Jaccard


def test_bench_grasp_needs_the_extra(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import scdata.grasp as g

    monkeypatch.setattr(g, "missing_packages", lambda: ["coacd"])
    rc = main(
        ["bench", str(tmp_path), "--adapter", "partial", "--grasp", "--out", str(tmp_path / "o")]
    )
    assert rc == 2 and "scdata[grasp]" in capsys.readouterr().err

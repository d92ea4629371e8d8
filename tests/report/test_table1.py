"""The seed's Table 1 re-run (scdata.report.table1): hand-computed cells, an independent naive
implementation of the 50-samples protocol (same seeded draws, plain Python arithmetic), the
protocol's spread against the sampling theory of a subset mean, where the published numbers go,
the CSV's exact columns, and ``bench --table published`` end to end on a small split."""

from __future__ import annotations

import csv
import io
import math
import random
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from scdata.metrics.stats import bootstrap_ci
from scdata.report.table1 import (
    CSV_COLUMNS,
    FEW_SAMPLES,
    PUBLISHED,
    SCORINGS,
    published_model,
    subset_generator,
    subset_protocol,
    table1_csv,
    table1_markdown,
    table1_rows,
)

V, M, H = "jaccard_filled_varley", "jaccard_mesh_usn", "jaccard_surface_hyperpcr"


def _rows(model: str, split: str, vals: Sequence[float], col: str = H, **more: Any) -> list[dict]:
    out = []
    for i, v in enumerate(vals):
        r = {"adapter": model, "split": split, "sample_id": f"s{i:04d}",
             "status": "ok" if math.isfinite(v) else "failed",
             "reason": "" if math.isfinite(v) else "adapter: boom", col: v}  # fmt: skip
        r.update({k: w[i] for k, w in more.items()})
        out.append(r)
    return out


def _naive_percentile(xs: list[float], q: float) -> float:
    """Linear interpolation between order statistics (numpy's default), by hand."""
    s = sorted(xs)
    pos = q / 100 * (len(s) - 1)
    lo = math.floor(pos)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (pos - lo)


def _naive_subsets(vals: list[float], seed: int, split: str) -> tuple[float, float, float]:
    rng = subset_generator(seed, split)
    means = []
    for _ in range(1000):
        idx = rng.choice(len(vals), 50, replace=False)
        assert len(set(int(i) for i in idx)) == 50  # distinct samples
        means.append(sum(vals[int(i)] for i in idx) / 50)
    return means[0], _naive_percentile(means, 2.5), _naive_percentile(means, 97.5)


def test_hand_computed_cells_and_published_placement() -> None:
    rows = _rows("hypernet-tiny", "train_views", [0.5, 0.7, float("nan"), 0.6])
    rows += _rows("varley", "train_views", [0.2, 0.4], col=V)
    rows += _rows("oracle", "train_views", [1.0, 1.0, 1.0], col=H)
    t = table1_rows(rows, n_boot=200, seed=3)
    assert [(r.model, r.scoring) for r in t] == [
        (m, s.name) for m in ("hypernet-tiny", "varley", "oracle") for s in SCORINGS
    ]
    by = {(r.model, r.scoring): r for r in t}
    h = by["hypernet-tiny", "hyperpcr"]
    assert h.mean == pytest.approx(0.6) and h.n == 3 and h.n_samples == 4
    assert (h.ci_low, h.ci_high) == bootstrap_ci([0.5, 0.7, 0.6], n_boot=200, seed=3)
    assert h.notes == ("samples without a score: adapter: boom", FEW_SAMPLES)
    assert h.subset50_mean is h.subset50_p2_5 is h.subset50_p97_5 is None
    # the published number sits on the row of the scoring it was reported under, only there
    assert h.published == 0.6712
    assert by["hypernet-tiny", "varley"].published is None
    assert by["hypernet-tiny", "jaccard_mesh_usn"].published is None
    vm = by["varley", "jaccard_mesh_usn"]
    assert vm.published == 0.6205 and vm.mean is None and vm.n == 0
    assert "did not compute jaccard_mesh_usn" in vm.note  # absent column: said, never 0
    assert by["varley", "varley"].mean == pytest.approx(0.3)
    assert by["varley", "varley"].published is None
    assert all(r.published is None for r in t if r.model == "oracle")
    assert by["oracle", "hyperpcr"].ci_low == by["oracle", "hyperpcr"].ci_high == 1.0


def test_not_run_split_and_models_order() -> None:
    rows = _rows("usn", "holdout_views", [0.1] * 3, col=V)
    t = table1_rows(rows, splits=["train_views", "holdout_views"], models=["usn"])
    assert [r.split for r in t] == ["train_views"] * 3 + ["holdout_views"] * 3
    tv = [r for r in t if r.split == "train_views"]
    assert all(r.note == "not run on this split" and r.mean is None for r in tv)
    # the published number is there even when nothing was computed (it is copied, not computed)
    assert [r.published for r in tv] == [None, 0.6446, None]


def test_subset_protocol_hand_cases() -> None:
    rng = np.random.default_rng(0)
    assert subset_protocol(np.arange(49.0), rng) is None
    # exactly 50 samples: every subset is the whole split
    v = np.linspace(0.0, 1.0, 50)
    p = subset_protocol(v, rng)
    assert p is not None
    assert p.one_mean == pytest.approx(0.5) and p.p_low == pytest.approx(0.5)
    assert p.p_high == pytest.approx(0.5)
    # constant scores: no spread
    p = subset_protocol(np.full(200, 0.25), rng)
    assert p is not None and p.p_low == p.p_high == p.one_mean == 0.25
    with pytest.raises(ValueError, match="finite"):
        subset_protocol([0.1, float("nan")], rng)


def test_against_naive_implementation_and_order_independence() -> None:
    r = random.Random(7)
    vals = [r.random() for _ in range(137)]
    vals[5] = vals[90] = float("nan")
    rows = _rows("hypernet", "holdout_models", vals)
    t = {x.scoring: x for x in table1_rows(rows, seed=11, n_boot=300)}["hyperpcr"]
    finite = [v for v in vals if math.isfinite(v)]  # sample ids s0000.. sort as listed
    one, lo, hi = _naive_subsets(finite, 11, "holdout_models")
    assert t.n == 135
    assert t.mean == pytest.approx(sum(finite) / len(finite), abs=1e-12)
    assert t.subset50_mean == pytest.approx(one, abs=1e-12)
    assert t.subset50_p2_5 == pytest.approx(lo, abs=1e-12)
    assert t.subset50_p97_5 == pytest.approx(hi, abs=1e-12)
    assert lo < t.mean < hi
    assert t.published == 0.6023
    # the rows' order does not matter (subsets are drawn over sample ids, sorted)
    shuffled = rows[:]
    random.Random(1).shuffle(shuffled)
    t2 = {x.scoring: x for x in table1_rows(shuffled, seed=11, n_boot=300)}["hyperpcr"]
    assert (t2.subset50_mean, t2.subset50_p2_5, t2.subset50_p97_5) == (
        t.subset50_mean, t.subset50_p2_5, t.subset50_p97_5)  # fmt: skip
    # another split name or seed: other subsets
    t3 = {x.scoring: x for x in table1_rows(rows, seed=12, n_boot=300)}["hyperpcr"]
    assert t3.subset50_mean != t.subset50_mean


def test_same_samples_same_subsets_across_models() -> None:
    r = random.Random(3)
    a = [r.random() for _ in range(80)]
    rows = _rows("m1", "train_views", a) + _rows("m2", "train_views", [x + 1.0 for x in a])
    t = {x.model: x for x in table1_rows(rows, scorings=SCORINGS[2:])}
    # model 2 is model 1 shifted by 1 on every sample: the same subsets give shifted means
    for c in ("subset50_mean", "subset50_p2_5", "subset50_p97_5", "mean"):
        assert getattr(t["m2"], c) == pytest.approx(getattr(t["m1"], c) + 1.0, abs=1e-12), c


def test_subset_spread_matches_sampling_theory() -> None:
    """The 2.5-97.5% range of 1,000 subset means vs the normal approximation of a mean of 50
    drawn without replacement from N: sd = sigma / sqrt(50) * sqrt((N - 50) / (N - 1))."""
    rng = np.random.default_rng(5)
    v = rng.normal(0.6, 0.1, 2000)
    p = subset_protocol(v, subset_generator(0, "s"))
    assert p is not None
    sd = v.std() / math.sqrt(50) * math.sqrt((len(v) - 50) / (len(v) - 1))
    assert p.p_low == pytest.approx(v.mean() - 1.96 * sd, abs=0.15 * 1.96 * sd)
    assert p.p_high == pytest.approx(v.mean() + 1.96 * sd, abs=0.15 * 1.96 * sd)


def test_grasp_row() -> None:
    rows = _rows("usn", "train_views", [0.5, 0.6], col=V)
    g = _rows("usn", "train_views", [1, 0], col="top1_success")
    t = table1_rows(rows, grasp_rows=g, n_boot=100)
    assert [x.scoring for x in t] == [*(s.name for s in SCORINGS), "grasp_top1"]
    assert t[-1].mean == 0.5 and t[-1].n == 2 and t[-1].published is None
    t = table1_rows(rows, grasp_rows=[], n_boot=100)
    assert t[-1].note == "no grasp results for this model and split"
    t = table1_rows(rows, grasp_rows=_rows("usn", "train_views", [1], col="other"), n_boot=100)
    assert "no top1_success column" in t[-1].note and t[-1].mean is None


def test_published_model_mapping() -> None:
    assert published_model("varley") == "varley"
    assert published_model("usn-tiny") == "usn"
    assert published_model("hypernet-tiny-untrained") == "hypernet"
    assert published_model("hypernet-2") == "hypernet"
    assert published_model("oracle") is None
    assert published_model("mine", ref="usn") == "usn"
    assert published_model("usnet") is None
    assert [PUBLISHED[k].values["train_views"] for k in ("varley", "usn", "hypernet")] == [
        0.6205, 0.6446, 0.6712]  # fmt: skip


def test_csv_exact_columns_and_markdown() -> None:
    rows = _rows("hypernet", "train_views", [0.5 + 0.001 * i for i in range(60)])
    t = table1_rows(rows, n_boot=100)
    text = table1_csv(t)
    rd = list(csv.reader(io.StringIO(text)))
    assert tuple(rd[0]) == CSV_COLUMNS == (
        "split", "model", "scoring", "mean", "ci_low", "ci_high", "n", "subset50_mean",
        "subset50_p2_5", "subset50_p97_5", "published")  # fmt: skip
    assert len(rd) == 1 + len(SCORINGS)
    line = {r[2]: dict(zip(rd[0], r)) for r in rd[1:]}
    assert line["varley"]["mean"] == "" and line["varley"]["n"] == "0"  # absent: empty, not 0
    assert float(line["hyperpcr"]["mean"]) == t[2].mean  # round-trips exactly
    assert float(line["hyperpcr"]["published"]) == 0.6712
    assert line["jaccard_mesh_usn"]["published"] == ""
    assert float(line["hyperpcr"]["subset50_p2_5"]) < float(line["hyperpcr"]["subset50_p97_5"])
    md = table1_markdown(t)
    assert "published (copied from the paper)" in md and "not computed here" in md
    assert "| training views | hypernet | hyperpcr | 0.5295 [" in md
    assert "| 60 of 60 | " in md and "| 0.6712 |" in md
    assert "adapter `varley` -> V (Varley et al. 2017): 0.6205 / 0.6143 / 0.5632" in md
    assert "under `jaccard_mesh_usn`" in md and "under `hyperpcr`" in md


@pytest.fixture(scope="module")
def split_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from scdata.shard import write_shard
    from scdata.splits.assign import SplitConfig
    from scdata.splits.writer import make_splits
    from tests.splits.conftest import make_content

    root = tmp_path_factory.mktemp("table1")
    for i in range(5):
        write_shard(root / "shards" / f"obj_{i}.h5", make_content(f"obj_{i}", 6, seed=i))
    make_splits(root / "shards", root / "splits", SplitConfig(seed=0, n_val_objects=1))
    return root / "splits"


def test_bench_table_published_end_to_end(
    split_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import scdata.runs.bench as B
    from scdata.cli.main import main

    real = B.run_bench_report
    seen: dict[str, Any] = {}

    def no_figures(*a: Any, **kw: Any) -> Any:  # the figures are not what is tested: skip them
        seen.update(kw)
        return real(*a, **{**kw, "figures": False})

    monkeypatch.setattr(B, "run_bench_report", no_figures)
    out = tmp_path / "b"
    rc = main(["bench", str(split_dir), "--out", str(out), "--adapter", "partial",
               "--adapter", "voxel-fill", "--no-progress", "--no-plots", "--limit", "3",
               "--table", "published"])  # fmt: skip
    assert rc == 0 and seen["table"] == "published"
    text = (out / "table1.csv").read_text()
    rd = list(csv.DictReader(io.StringIO(text)))
    assert tuple(rd[0]) == CSV_COLUMNS
    assert len(rd) == 3 * 2 * len(SCORINGS)
    # the cells are table1_rows of the bench's own per-sample scores
    from scdata.metrics.schema import rows_from_csv_text

    scores = rows_from_csv_text((out / "scores.csv").read_text())
    want = table1_rows(scores, splits=["train_views", "holdout_views", "holdout_models"],
                       models=["partial", "voxel-fill"])  # fmt: skip
    for got, w in zip(rd, want):
        assert (got["split"], got["model"], got["scoring"]) == (w.split, w.model, w.scoring)
        assert int(got["n"]) == w.n
        assert (float(got["mean"]) if got["mean"] else None) == w.mean
        assert (float(got["ci_low"]) if got["ci_low"] else None) == w.ci_low
    vf = [r for r in rd if r["model"] == "voxel-fill" and r["scoring"] == "varley"]
    assert all(int(r["n"]) > 0 for r in vf)
    assert all(r["published"] == "" for r in rd)  # neither adapter has a published row
    md = (out / "table1.md").read_text()
    # partial's varley cells are empty (points have no filled grid), and say why
    assert "samples without a score: jaccard_filled needs a grid or mesh completion." in md
    assert "did not compute jaccard_mesh_usn" in md
    assert "| training views | partial | varley |  | 0 of 3 |" in md


def test_bench_refuses_unknown_table(split_dir: Path, tmp_path: Path) -> None:
    from scdata.adapters.registry import load_adapter
    from scdata.runs.bench import run_bench_report

    with pytest.raises(ValueError, match="unknown table 'paper'"):
        run_bench_report([load_adapter("partial")], split_dir, tmp_path / "x", table="paper")


def test_bench_passes_grasp_rows_to_the_table(split_dir: Path, tmp_path: Path) -> None:
    """``grasp_report_extras``'s per-sample rows reach the table (not ``write_report``)."""
    from scdata.adapters.registry import load_adapter
    from scdata.runs.bench import TABLE1_GRASP_ROWS, BenchConfig, run_bench_report

    def extras(result: Any) -> dict[str, Any]:  # stands in for the MuJoCo run
        return {TABLE1_GRASP_ROWS: [
            {"adapter": r["adapter"], "split": r["split"], "sample_id": r["sample_id"],
             "status": "ok", "top1_success": i % 2}
            for i, r in enumerate(result.rows)]}  # fmt: skip

    cfg = BenchConfig(splits=("holdout_views",), limit=4, gallery=0, progress=False)
    res, files = run_bench_report([load_adapter("partial")], split_dir, tmp_path / "g", cfg,
                                figures=False, report_extras=extras, table="published")  # fmt: skip
    rd = list(csv.DictReader(io.StringIO(files["table1_csv"].read_text())))
    assert [r["scoring"] for r in rd] == [*(s.name for s in SCORINGS), "grasp_top1"]
    n = len(res.rows)
    assert n >= 2 and rd[-1]["n"] == str(n)
    assert float(rd[-1]["mean"]) == pytest.approx(sum(i % 2 for i in range(n)) / n)
    assert "grasp_top1" in files["table1_md"].read_text()

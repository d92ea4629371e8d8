"""The report's figures: model colours and order, shared bins, gallery picks, point-confidence
reliability against a naive count, and labelled axes with units on every figure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from scdata.metrics.confidence import precision_confidence_curve
from scdata.metrics.sample import POOLED_CONFIDENCE_THRESHOLDS
from scdata.report.gallery import (
    GalleryItem,
    GalleryPick,
    choose_gallery,
    plot_gallery,
    plot_models_per_object,
    reference_models,
)
from scdata.report.plots import (
    plot_confidence_by_model,
    plot_distributions,
    point_reliability,
    shared_bins,
)
from scdata.report.style import format_value, metric_axis, model_colours


def test_model_colours() -> None:
    c = model_colours(["mine", "partial", "oracle", "mirror"])
    assert c["partial"] == "#7f7f7f" and c["oracle"] == "#000000"
    assert c["mine"] == "#1f77b4" and c["mirror"] == "#ff7f0e"
    assert len(set(c.values())) == 4
    # the references keep their colour whatever the order
    assert model_colours(["oracle", "x"])["oracle"] == "#000000"


def test_metric_axis_units() -> None:
    assert metric_axis("chamfer_l1").text() == "chamfer L1 (CD-L1) [mm]"
    assert metric_axis("chamfer_l1").scale == 1000.0
    assert metric_axis("fscore@0.01").label == "F-score at τ = 1 cm"
    assert metric_axis("jaccard_surface_hyperpcr").unit == "unitless"
    assert metric_axis("chamfer_l2").unit == "mm²" and metric_axis("chamfer_l2").scale == 1e6
    assert format_value("chamfer_l1", 0.0121) == "12.1 mm"
    assert format_value("jaccard_surface_varley", 0.31234) == "0.312"


def test_shared_bins() -> None:
    oracle = np.ones(20)
    other = np.linspace(0.1, 0.4, 20)
    e = shared_bins([oracle, other], "jaccard_surface_hyperpcr")
    assert e[0] == 0.0 and e[-1] == 1.0  # the natural range, whatever is constant
    mm = shared_bins([np.zeros(10), np.linspace(0.001, 0.05, 100)], "chamfer_l1")
    assert mm[0] == 0.0 and mm[-1] == pytest.approx(np.percentile(np.r_[np.zeros(10),
                                                    np.linspace(1, 50, 100)], 99))  # fmt: skip
    const = shared_bins([np.full(5, 0.002)], "chamfer_l1")
    assert const[-1] > const[0]


def _rows() -> list[dict[str, Any]]:
    rows = []
    for i in range(7):
        rows.append({"adapter": "a", "split": "s", "sample_id": f"o/{i}", "status": "ok",
                     "j": [0.5, 0.1, 0.9, 0.3, 0.7, 0.2, 0.6][i], "chamfer_l1": 0.001 * i})  # fmt: skip
        rows.append({"adapter": "oracle", "split": "s", "sample_id": f"o/{i}", "status": "ok",
                     "j": 1.0 - 1e-4 * i, "chamfer_l1": 0.0})  # fmt: skip
    rows.append({"adapter": "a", "split": "s", "sample_id": "o/9", "status": "failed",
                 "j": float("nan"), "chamfer_l1": float("nan")})  # fmt: skip
    return rows


def test_choose_gallery() -> None:
    rows = [{**r, "jaccard_surface_x": r["j"]} for r in _rows()]
    got = choose_gallery(rows, "jaccard_surface_x", k=2)
    assert set(got) == {"a"}  # the oracle's spread is under 0.01: a reference
    assert [(p.role, p.sample_id) for p in got["a"]] == [
        ("best 1", "o/2"), ("best 2", "o/4"), ("median", "o/0"),
        ("worst 2", "o/5"), ("worst 1", "o/1"),
    ]  # fmt: skip
    # lower is better for chamfer: the best is the smallest
    ch = choose_gallery(rows, "chamfer_l1", k=1)
    assert [p.sample_id for p in ch["a"]] == ["o/0", "o/3", "o/6"]
    assert choose_gallery(rows, "jaccard_surface_x", k=0)["a"][0].role == "median"
    assert choose_gallery(rows, "jaccard_surface_x", split="other") == {}
    with pytest.raises(ValueError):
        choose_gallery(rows, "j", k=-1)


def test_point_reliability_matches_a_naive_count() -> None:
    rng = np.random.default_rng(0)
    gt = rng.uniform(-0.1, 0.1, (400, 3))
    pts = gt[rng.integers(0, 400, 900)] + rng.normal(scale=0.01, size=(900, 3))
    conf = rng.uniform(0, 1, 900)
    conf[:30] = 1.0
    curve = precision_confidence_curve(pts, conf, gt, 0.01, POOLED_CONFIDENCE_THRESHOLDS)
    x, obs, n = point_reliability(curve, 10)
    from scipy.spatial import cKDTree

    hit = cKDTree(gt).query(pts)[0] < 0.01
    b = np.minimum((conf * 10).astype(int), 9)
    for i in range(10):
        sel = b == i
        assert n[i] == sel.sum()
        assert obs[i] == pytest.approx(hit[sel].mean())
    np.testing.assert_allclose(x, np.arange(10) / 10 + 0.05)


class _Capture:
    def __init__(self) -> None:
        self.figs: list[Any] = []


@pytest.fixture
def captured(monkeypatch: pytest.MonkeyPatch) -> _Capture:
    from matplotlib.figure import Figure

    cap = _Capture()
    real = Figure.savefig

    def save(self: Any, *a: Any, **k: Any) -> Any:
        cap.figs.append(self)
        return real(self, *a, **k)

    monkeypatch.setattr(Figure, "savefig", save)
    return cap


def _labelled(ax: Any) -> bool:
    return "[" in ax.get_xlabel() and "]" in ax.get_xlabel()


def test_every_figure_has_labelled_axes_with_units(tmp_path: Path, captured: _Capture) -> None:
    rows = [{**r, "jaccard_surface_hyperpcr": r["j"], "fscore@0.01": r["j"] / 2} for r in _rows()]
    plot_distributions(rows, ["jaccard_surface_hyperpcr", "chamfer_l1"], tmp_path / "d.png",
                       group="adapter", order=["oracle", "a"])  # fmt: skip
    summ = {
        m: {"splits": {"s": {"by_object": {
            o: {"metrics": {"fscore@0.01": {"mean": v, "ci_low": v - 0.01, "ci_high": v + 0.01,
                                            "n": 3}}}
            for o, v in (("x", 1.0 if m == "oracle" else 0.4), ("y", 1.0 if m == "oracle" else 0.6))
        }}}}
        for m in ("a", "oracle")
    }  # fmt: skip
    assert reference_models(summ, "s", "fscore@0.01") == {"oracle": 1.0}
    plot_models_per_object(summ, "s", "fscore@0.01", tmp_path / "p.png")
    rng = np.random.default_rng(1)
    gt = rng.normal(size=(300, 3)) * 0.05 + [0, 0, 0.8]
    item = GalleryItem(GalleryPick("median", "o/1", 0.3), gt[:80].astype(np.float32),
                       gt.astype(np.float32), (gt + 0.003).astype(np.float32),
                       rng.uniform(0, 1, 300).astype(np.float32), {"chamfer_l1": 0.004})  # fmt: skip
    failed = GalleryItem(GalleryPick("worst 1", "o/2", 0.1), gt[:50].astype(np.float32),
                         gt.astype(np.float32), None, None)  # fmt: skip
    for by in ("confidence", "distance"):
        plot_gallery([item, failed], "a", tmp_path / f"g_{by}.png", colour_by=by)
    with pytest.raises(ValueError):
        plot_gallery([item], "a", tmp_path / "x.png", colour_by="nope")
    curve = precision_confidence_curve(gt, rng.uniform(0, 1, 300), gt + 0.004, 0.01,
                                       POOLED_CONFIDENCE_THRESHOLDS)  # fmt: skip
    plot_confidence_by_model({"a": curve}, {}, tmp_path / "c.png")
    assert len(captured.figs) == 5
    for fig in captured.figs:
        axes = [a for a in fig.axes if a.get_label() != "<colorbar>"]
        for ax in axes:  # labelled, or sharing its x axis with a labelled panel below
            sib = ax.get_shared_x_axes().get_siblings(ax)
            assert any(_labelled(a) for a in sib), (fig, ax.get_title())
        assert any(ax.get_ylabel() for ax in axes)
        if fig is not captured.figs[1]:
            continue
        assert "oracle" in axes[0].get_title()  # left out of the bars, and said so
        assert [t.get_text() for t in fig.legends[0].get_texts()] == ["a"]
    for p in ("d", "p", "g_confidence", "g_distance", "c"):
        assert (tmp_path / f"{p}.png").read_bytes()[:4] == b"\x89PNG"

"""The seed's hypernetwork: generated weights, the implicit layer's semantics, the geometry-aware
block, determinism, resume, the adapter, and a short training run that must learn."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from scdata.adapters.base import ImplicitOutput, ModelInput  # noqa: E402
from scdata.adapters.hypernet.adapter import HypernetAdapter, surface_jaccard  # noqa: E402
from scdata.adapters.hypernet.model import (  # noqa: E402
    PAPER,
    TINY,
    GeometryEdges,
    Hypernet,
    HypernetConfig,
    ImplicitFunction,
    implicit_forward,
    knn_indices,
)
from scdata.adapters.hypernet.train import (  # noqa: E402
    QueryConfig,
    TrainConfig,
    cpu_recipe,
    learning_rate,
    load_checkpoint,
    make_queries,
    normalized_input,
    train,
)
from scdata.grids import Normalization  # noqa: E402
from tests.conftest import shared_build  # noqa: E402
from tests.hypernet_data import render_splits  # noqa: E402

#: A very small network for the fast tests (the tiny config with fewer points and channels).
MICRO = replace(
    TINY,
    name="micro",
    n_input_points=256,
    grouper_channels=(4, 8, 8, 8, 16),
    grouper_points=(64, 16),
    embed_dim=16,
    global_dim=32,
)


@pytest.fixture(autouse=True)
def _threads() -> None:
    torch.set_num_threads(2)


def test_import_does_not_load_torch() -> None:
    code = "import sys, scdata, scdata.adapters, scdata.adapters.hypernet; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("cfg", [MICRO, TINY])
def test_generated_weight_shapes(cfg: HypernetConfig) -> None:
    torch.manual_seed(0)
    model = Hypernet(cfg).eval()
    x = torch.rand(3, cfg.n_input_points, 3) - 0.5
    params = model.generate(x)
    assert [tuple(w.shape) for w, _, _ in params] == [(3, 32, 3), (3, 32, 32), (3, 1, 32)]
    assert [tuple(b.shape) for _, b, _ in params] == [(3, 32), (3, 32), (3, 1)]
    assert [tuple(s.shape) for _, _, s in params] == [(3, 32), (3, 32), (3, 1)]
    logits = model(x, torch.rand(3, 50, 3))
    assert logits.shape == (3, 50)
    # different clouds give different functions
    assert not torch.allclose(params[0][0][0], params[0][0][1])


def test_paper_config_is_the_papers() -> None:
    assert (PAPER.embed_dim, PAPER.num_heads, PAPER.depth) == (384, 6, 4)
    assert PAPER.implicit_layers == [(3, 32), (32, 32), (32, 1)]
    assert PAPER.n_geo_blocks == 1 and TINY.n_geo_blocks == 1


def test_implicit_layer_semantics_hand_built() -> None:
    """y = ((W x) * s) + b per layer, LeakyReLU(0.2) between layers, sigmoid at the end."""
    W1 = torch.tensor([[[1.0, 0.0, 0.0], [0.0, -2.0, 0.0]]])  # (1, out=2, in=3)
    s1 = torch.tensor([[2.0, 0.5]])
    b1 = torch.tensor([[0.0, 1.0]])
    W2 = torch.tensor([[[1.0, 1.0]]])  # (1, 1, 2)
    s2 = torch.tensor([[3.0]])
    b2 = torch.tensor([[-1.0]])
    x = torch.tensor([[[1.0, 2.0, 3.0], [-1.0, -1.0, 0.0]]])  # (1, Q=2, 3)
    # point 1: W1 x = (1, -4); * s = (2, -2); + b = (2, -1); lrelu = (2, -0.2); W2 h = 1.8;
    #          * 3 = 5.4; - 1 = 4.4.
    # point 2: W1 x = (-1, 2); * s = (-2, 1); + b = (-2, 2); lrelu = (-0.4, 2); W2 h = 1.6;
    #          * 3 = 4.8; - 1 = 3.8.
    out = implicit_forward([(W1, b1, s1), (W2, b2, s2)], x)
    torch.testing.assert_close(out, torch.tensor([[4.4, 3.8]]))
    fn = ImplicitFunction([(W1[0], b1[0], s1[0]), (W2[0], b2[0], s2[0])])
    torch.testing.assert_close(fn(x[0]), torch.sigmoid(torch.tensor([4.4, 3.8])))


def test_geometry_aware_edges_match_a_naive_loop() -> None:
    torch.manual_seed(1)
    B, P, C, k = 2, 10, 6, 4
    xyz = torch.rand(B, P, 3)
    f = torch.randn(B, P, C)
    geo = GeometryEdges(C, k, "relu")
    knn = knn_indices(xyz, xyz, k)
    got = geo(f, knn)
    want = torch.empty(B, P, C)
    theta, phi = geo.theta.weight, geo.phi.weight
    for b in range(B):
        for i in range(P):
            d = ((xyz[b] - xyz[b, i]) ** 2).sum(-1)
            nn_idx = torch.argsort(d)[:k]  # the k nearest proxies (i itself first)
            assert set(nn_idx.tolist()) == set(knn[b, i].tolist())
            edges = [
                torch.relu(theta @ (f[b, j] - f[b, i]) + phi @ f[b, i] + geo.phi.bias)
                for j in nn_idx
            ]
            want[b, i] = torch.stack(edges).max(dim=0).values
    torch.testing.assert_close(got, want)


def test_model_is_deterministic_for_a_seed() -> None:
    x = torch.rand(2, MICRO.n_input_points, 3) - 0.5
    q = torch.rand(2, 20, 3) - 0.5
    outs = []
    for _ in range(2):
        torch.manual_seed(7)
        outs.append(Hypernet(MICRO).eval()(x, q))
    torch.testing.assert_close(outs[0], outs[1], rtol=0, atol=0)


# ------------------------------------------------------------------------------- data and training


@pytest.fixture(scope="module")
def splits(two_view_splits: Path) -> Path:
    """The training mechanics' data (queries, determinism, resume, schedules, validation file):
    the two training samples of :func:`two_view_splits`, whose training steps are cheap."""
    return two_view_splits


def test_queries_labels_against_a_brute_force_distance(splits: Path) -> None:
    from pykdtree.kdtree import KDTree

    from scdata.splits.reader import Split

    with Split(splits / "train_views.h5", grids=None) as sp:
        s = sp[1]
        rng = np.random.default_rng(0)
        x, norm = normalized_input(s, 2048, rng)
        assert x.shape == (2048, 3) and norm.source == "partial"
        np.testing.assert_allclose(x.min(0).min(), -0.5, atol=0.02)  # the partial's box
        q = QueryConfig(n_query=400, tolerance=0.02)
        tree = KDTree(s.gt_points_object.astype(np.float64))
        pts, lab = make_queries(s, norm, q, rng, tree)
        assert pts.shape == (400, 3) and lab.shape == (400,)
        gt_n = norm.apply(s.gt_points_camera)
        d = np.sqrt(((pts[:, None, :] - gt_n[None, ::4, :]) ** 2).sum(-1)).min(1)
        assert lab[:200].all()  # surface points
        # every labelled-negative point is far from the (subsampled) ground truth too
        assert (d[lab == 0] > 0.02 - 1e-5).all()
        assert 0 < lab[200:].sum() < 200


def test_train_is_deterministic_and_resumes(splits: Path, tmp_path: Path) -> None:
    # 2 training samples at batch 1: 2 steps an epoch, the 4 steps in 2 epochs
    cfg = TrainConfig(
        model="tiny", epochs=2, batch_size=1, query=QueryConfig(n_query=128), val_max_samples=4
    )
    cfg = replace(cfg, max_steps=4)
    a = train(splits, tmp_path / "a", cfg, progress=False)
    b = train(splits, tmp_path / "b", replace(cfg, max_steps=2), progress=False)
    assert b.steps == 2 and (tmp_path / "b" / "last.pt").is_file()
    b = train(splits, tmp_path / "b", replace(cfg, max_steps=4), resume=True, progress=False)
    assert a.steps == b.steps == 4
    wa = load_checkpoint(tmp_path / "a" / "last.pt")["model"]
    wb = load_checkpoint(tmp_path / "b" / "last.pt")["model"]
    for k in wa:
        torch.testing.assert_close(wa[k], wb[k], rtol=0, atol=0, msg=k)
    hist = json.loads((tmp_path / "a" / "history.json").read_text())["epochs"]
    assert hist[-1]["step"] == 4 and np.isfinite(hist[-1]["val_loss"])


def test_learning_rate_schedules_hand_values() -> None:
    const = TrainConfig(lr=0.01)
    assert [learning_rate(const, k, 10) for k in (0, 5, 9)] == [0.01, 0.01, 0.01]
    warm = TrainConfig(lr=0.01, warmup_steps=4)
    assert [learning_rate(warm, k, 10) for k in range(5)] == pytest.approx(
        [0.0025, 0.005, 0.0075, 0.01, 0.01]
    )
    cos = TrainConfig(lr=0.01, lr_schedule="cosine", warmup_steps=2, min_lr_ratio=0.1)
    # after the warm-up t = (step - 2) / (10 - 1 - 2): 0 at step 2, 1/2 at 5.5, 1 at step 9
    assert learning_rate(cos, 2, 10) == pytest.approx(0.01)
    assert learning_rate(cos, 9, 10) == pytest.approx(0.001)
    t = 3 / 7  # step 5
    assert learning_rate(cos, 5, 10) == pytest.approx(
        0.01 * (0.1 + 0.9 * 0.5 * (1 + np.cos(np.pi * t)))
    )
    assert learning_rate(cos, 50, 10) == pytest.approx(0.001)  # past the end: the floor
    with pytest.raises(ValueError, match="lr_schedule"):
        TrainConfig(lr_schedule="step")
    with pytest.raises(ValueError, match="min_lr_ratio"):
        TrainConfig(min_lr_ratio=1.5)


def test_cosine_schedule_reaches_the_optimizer(splits: Path, tmp_path: Path) -> None:
    """The optimiser ran at the scheduled rates (the checkpoint's Adam state holds the last
    step's rate), and a run that crashed and resumed equals an uninterrupted one."""
    cfg = TrainConfig(
        epochs=3,
        batch_size=1,
        lr=1e-3,
        lr_schedule="cosine",
        warmup_steps=2,
        query=QueryConfig(n_query=64),
        val_max_samples=2,
    )
    a = train(splits, tmp_path / "a", cfg, progress=False)
    ck = load_checkpoint(a.last_checkpoint)
    assert a.steps == 6  # 2 training samples, batch 1, 3 epochs
    assert ck["optimizer"]["param_groups"][0]["lr"] == pytest.approx(learning_rate(cfg, 5, 6))
    assert ck["optimizer"]["param_groups"][0]["lr"] == pytest.approx(0.0, abs=1e-12)

    calls: list[str] = []

    def crash_after_first_epoch(msg: str) -> None:
        calls.append(msg)
        if len(calls) == 2:  # epoch 1's record: last.pt still holds the end of epoch 0
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(splits, tmp_path / "b", cfg, progress=False, log=crash_after_first_epoch)
    b = train(splits, tmp_path / "b", cfg, resume=True, progress=False)
    assert b.steps == 6
    wa, wb = ck["model"], load_checkpoint(b.last_checkpoint)["model"]
    for k in wa:
        torch.testing.assert_close(wa[k], wb[k], rtol=0, atol=0, msg=k)


def test_validation_must_be_the_val_split(splits: Path, tmp_path: Path) -> None:
    cfg = TrainConfig(epochs=1, max_steps=1, batch_size=2, query=QueryConfig(n_query=64))
    with pytest.raises(ValueError, match="validation split only"):
        train(splits, tmp_path / "r", cfg, val_file=splits / "holdout_models.h5", progress=False)


def test_adapter_returns_implicit_occupancy(splits: Path) -> None:
    with pytest.raises(ValueError, match="no checkpoint"):
        HypernetAdapter()
    a = HypernetAdapter(untrained=True, n_points="500", iterations=3)
    assert a.sampler == {"n_points": 500, "iterations": 3}
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.5, 0.5, (2048, 3)).astype(np.float32)
    norm = Normalization.from_points(pts, "partial")
    inp = ModelInput("x/0_0_0", pts, "normalized", norm, np.eye(4))
    (out,) = a.complete([inp])
    assert isinstance(out, ImplicitOutput)
    assert out.output == "logit"  # the sampler steps on logits, as the published code does
    logit = out.fn(torch.from_numpy(pts[:100]))
    g = torch.sigmoid(logit)
    assert g.shape == (100,) and float(g.min()) >= 0 and float(g.max()) <= 1
    with pytest.raises(ValueError, match="normalized"):
        a.complete([replace(inp, frame="camera")])
    j = surface_jaccard(a, splits / "train_views.h5", max_samples=2)
    assert j.n_samples == 2 and j.split == "train_views"
    assert all(0 <= v <= 1 for v in j.per_sample_model + j.per_sample_partial)
    assert 0 < j.partial < 1


@pytest.fixture(scope="module")
def two_view_splits(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One training view per training object (soup_can/0_0_0, cracker_box/0_0_0): the first 2
    protocol views of 4 objects, half of each training object's views to train_views."""
    build = lambda tmp: render_splits(tmp, "first:2", train_view_fraction=0.5)  # noqa: E731
    return shared_build(tmp_path_factory, "hypernet_first2", build) / "splits"


#: The CPU recipe for 200 steps (measured, seed 0: surface Jaccard 0.313 at the seed's threshold
#: 0.85 against the partial's 0.105, the last 20 losses 0.59 of the first 5; 150 steps: 0.199;
#: the recipe's 300 steps: 0.35, 0.41, 0.34 for seeds 0, 1, 2; docs/HYPERNET.md).
LEARN = cpu_recipe(200, batch_size=2, val_every=10_000, val_max_samples=2)


def test_cpu_recipe_is_the_documented_one() -> None:
    r = cpu_recipe(300)
    assert (r.model, r.max_steps, r.batch_size, r.lr, r.lr_schedule, r.warmup_steps) == (
        "tiny",
        300,
        2,
        1e-3,
        "cosine",
        20,
    )
    assert (r.query.n_query, r.query.tolerance, r.query.noise_std) == (4096, 0.03, 0.05)
    assert r.checkpoint_every_s == 30.0
    assert cpu_recipe(4).warmup_steps == 2 and cpu_recipe(4).epochs == 4


def test_tiny_model_learns_on_two_objects(two_view_splits: Path, tmp_path: Path) -> None:
    """Brief, deterministic training of the tiny config on one view each of soup_can and
    cracker_box: the loss falls, and the surface Jaccard of the sampled completion (the
    published code's sampler at the seed's threshold 0.85) beats the ``partial`` baseline on
    the training views. (Determinism of the run itself: test_train_is_deterministic_and_resumes.)
    """
    from scdata.adapters.sampling import SamplerConfig
    from scdata.splits.reader import Split

    with Split(two_view_splits / "train_views.h5", grids=None) as sp:
        assert sorted(sp.sample_ids()) == ["cracker_box/0_0_0", "soup_can/0_0_0"]
    res = train(two_view_splits, tmp_path / "run", LEARN, progress=False)
    assert res.steps == 200
    losses = [h["train_loss"] for h in res.history]  # one step per epoch (2 samples, batch 2)
    assert np.mean(losses[-20:]) < 0.7 * np.mean(losses[:5]), losses[::20]

    adapter = HypernetAdapter(res.last_checkpoint, sampler="code", n_points=20_000)
    assert SamplerConfig(**adapter.sampler).threshold == 0.85  # the seed's threshold
    j = surface_jaccard(adapter, two_view_splits / "train_views.h5")
    assert j.n_samples == 2
    assert 0.05 < j.partial < 0.2, j  # the partial covers the visible side only
    assert j.model > 1.5 * j.partial, j
    assert all(m > p for m, p in zip(j.per_sample_model, j.per_sample_partial)), j

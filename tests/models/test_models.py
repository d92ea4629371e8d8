"""scdata.models: Varley's and USN's networks (shapes, exact parameter counts), the training
engine (learning, determinism, resume, bad input) and the varley / usn adapters."""

from __future__ import annotations

import json
import math
import shutil
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from scdata import models  # noqa: E402
from scdata.models import usn as usn_mod  # noqa: E402
from scdata.models import varley as varley_mod  # noqa: E402
from scdata.models.checkpoints import load_checkpoint  # noqa: E402
from scdata.models.config import TrainConfig, recipe  # noqa: E402
from scdata.models.engine import TrainingDiverged, TrainingError, train  # noqa: E402
from scdata.models.tasks import GridTask, clipped_bce  # noqa: E402
from tests.conftest import shared_build  # noqa: E402


@pytest.fixture(autouse=True)
def _threads() -> None:
    torch.set_num_threads(2)


@pytest.fixture(scope="module")
def splits(train_splits_first2: Path) -> Path:
    """The session's first:2 split folder (tests/conftest.py), shared with the other tests."""
    return train_splits_first2


def _cfg(network: str, **kw: object) -> TrainConfig:
    """The tiny recipe on the two samples: an epoch is one step, so last.pt is written only when
    a run ends (``checkpoint_every_s``; test_checkpoint_every_s_... checks both settings)."""
    base = recipe(network, "tiny", batch_size=2, val_max_samples=2, epochs=50,
                  checkpoint_every_s=3600.0)  # fmt: skip
    return replace(base, **kw)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------------
# the networks


def test_paper_parameter_counts_are_the_published_ones() -> None:
    for name, count in (("varley", 148_429_692), ("usn", 35_534_289)):
        net = models.build(name, "paper", device="meta")  # no memory: shapes only
        assert sum(p.numel() for p in net.parameters()) == count, name
    assert varley_mod.parameter_count(varley_mod.PAPER) == 148_429_692
    assert usn_mod.parameter_count(usn_mod.PAPER) == 35_534_289
    # BatchNorm's affine weights are part of USN's count, its running statistics are not
    bn = models.build("usn", "paper", device="meta").bn1
    assert bn.weight.numel() + bn.bias.numel() == 128
    for cfg in (varley_mod.TINY, usn_mod.TINY):
        net = models.build("varley" if isinstance(cfg, varley_mod.VarleyConfig) else "usn", cfg)
        counted = (
            varley_mod.parameter_count(cfg)
            if isinstance(cfg, varley_mod.VarleyConfig)
            else usn_mod.parameter_count(cfg)
        )
        assert sum(p.numel() for p in net.parameters()) == counted


def _shapes(net: torch.nn.Module, names: list[str], x: torch.Tensor) -> dict[str, tuple[int, ...]]:
    got: dict[str, tuple[int, ...]] = {}
    mods = dict(net.named_modules())
    hooks = [
        mods[n].register_forward_hook(lambda m, i, o, n=n: got.__setitem__(n, tuple(o.shape)))
        for n in names
    ]
    net(x)
    for h in hooks:
        h.remove()
    return got


def test_varley_layer_shapes_paper() -> None:
    net = models.build("varley", "paper", device="meta")
    got = _shapes(
        net,
        ["conv1", "conv2", "conv3", "fc1", "fc2", "out"],
        torch.zeros(2, 40, 40, 40, device="meta"),
    )
    assert got == {
        "conv1": (2, 64, 37, 37, 37),
        "conv2": (2, 64, 15, 15, 15),  # after the pool 37 -> 18, then 18 -> 15
        "conv3": (2, 64, 4, 4, 4),  # 15 -> 7 -> 4: 4,096 features
        "fc1": (2, 10976),
        "fc2": (2, 1372),
        "out": (2, 64000),
    }
    assert tuple(net(torch.zeros(2, 40, 40, 40, device="meta")).shape) == (2, 40, 40, 40)


def test_usn_layer_shapes_paper() -> None:
    net = models.build("usn", "paper", device="meta")
    got = _shapes(
        net,
        ["e1", "e2", "e3", "fc1", "fc2", "d1", "d2", "d3"],
        torch.zeros(2, 1, 40, 40, 40, device="meta"),
    )
    assert got == {
        "e1": (2, 64, 19, 19, 19),
        "e2": (2, 128, 8, 8, 8),
        "e3": (2, 256, 3, 3, 3),
        "fc1": (2, 2000),
        "fc2": (2, 6912),
        "d1": (2, 128, 8, 8, 8),
        "d2": (2, 64, 19, 19, 19),
        "d3": (2, 1, 40, 40, 40),
    }
    assert (net.d1.in_channels, net.d2.in_channels, net.d3.in_channels) == (512, 256, 128)
    assert len(net.dropout_layers()) == 6 and all(d.p == 0.2 for d in net.dropout_layers())


def test_varley_initialisation_is_he_and_glorot() -> None:
    torch.manual_seed(0)
    net = models.build("varley", "tiny")
    w = net.conv2.weight.detach()
    fan_in = w.shape[1] * 4**3
    assert float(w.std()) == pytest.approx(math.sqrt(2.0 / fan_in), rel=0.05)
    o = net.out.weight.detach()
    assert float(o.std()) == pytest.approx(math.sqrt(2.0 / (o.shape[0] + o.shape[1])), rel=0.05)
    assert float(net.fc1.bias.detach().abs().max()) == 0.0


def test_mc_dropout_keeps_batchnorm_in_eval_and_is_seeded() -> None:
    torch.manual_seed(0)
    net = models.build("usn", "tiny")
    x = torch.zeros(3, 40, 40, 40)
    x[:, 12:26, 14:24, 10:20] = 1
    net.train()
    net(x)  # give BatchNorm some running statistics
    stats = net.bn1.running_mean.clone()
    m1, s1 = usn_mod.mc_dropout(net, x, passes=5, generator_seed=3)
    m2, s2 = usn_mod.mc_dropout(net, x, passes=5, generator_seed=3)
    torch.testing.assert_close(s1, s2, rtol=0, atol=0)
    torch.testing.assert_close(m1, m2, rtol=0, atol=0)
    assert torch.equal(net.bn1.running_mean, stats)  # BatchNorm in eval: statistics untouched
    assert net.training  # the caller's mode is restored
    assert float(s1.max()) > 0  # dropout active: the passes differ
    # the mean / std are those of the passes themselves (a naive re-run of the 5 passes)
    net.eval()
    for d in net.dropout_layers():
        d.train()
    torch.manual_seed(3)
    with torch.no_grad():
        passes = torch.stack([net(x) for _ in range(5)])
    net.train()
    torch.testing.assert_close(m1, passes.mean(0))
    torch.testing.assert_close(s1, passes.std(0, correction=0))
    no_drop = models.build("usn", replace(usn_mod.TINY, dropout=0.0))
    _, s0 = usn_mod.mc_dropout(no_drop, x, passes=3)
    assert float(s0.max()) == 0.0


def test_losses_against_hand_values() -> None:
    p = torch.tensor([[0.9, 0.2], [0.0, 1.0]], dtype=torch.float64)
    y = torch.tensor([[1.0, 0.0], [0.0, 0.0]], dtype=torch.float64)
    want = -np.array([[np.log(0.9), np.log(0.8)], [np.log(1 - 1e-6), np.log(1e-6)]])
    np.testing.assert_allclose(clipped_bce(p, y).numpy(), want, rtol=1e-5)

    class Const(torch.nn.Module):
        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return torch.full_like(x, 0.25)

    x = torch.zeros(2, 40, 40, 40)
    t = torch.zeros(2, 40, 40, 40)
    t[0, :10] = 1  # 16,000 occupied voxels in sample 0
    per = -np.log(0.75) * 64000 * 2 + (np.log(0.75) - np.log(0.25)) * 16000  # summed, both samples
    assert float(GridTask("usn").loss(Const(), (x, t))) == pytest.approx(per, rel=1e-5)
    assert float(GridTask("varley").loss(Const(), (x, t))) == pytest.approx(per / 2, rel=1e-5)


# ---------------------------------------------------------------------------------------------
# the engine


@pytest.mark.parametrize("network", ["varley", "usn"])
def test_a_few_steps_overfit_the_training_samples(
    network: str, splits: Path, tmp_path: Path
) -> None:
    """The tiny networks learn the two training samples: the loss falls by more than half and
    their 40^3 Jaccard rises well above the untrained network's (same code path as paper, a
    reduced width). Varley fits them (> 0.6) in 40 steps. USN only starts to: its output is a
    transposed convolution with a zero-initialised bias that Adam moves by about the learning
    rate a step, so in 50 steps its Jaccard doubles from the untrained network's (measured
    0.05-0.08 -> 0.12-0.17) but stays far from a fit; on the demo data it reaches a validation
    Jaccard of 0.5-0.6 in a few hundred steps (docs/TABLE1.md)."""
    from scdata.metrics.voxels import jaccard
    from scdata.models.engine import setup_torch
    from scdata.splits.reader import Split

    steps = 40 if network == "varley" else 50
    cfg = _cfg(network, max_steps=steps, lr=3e-3, val_every=1000)
    task = GridTask(network)
    with Split(splits / "train_views.h5", grids=task.grids) as sp:
        items = [task.item(sp, i, "val", 0) for i in range(len(sp))]
    x = torch.from_numpy(np.stack([i[0] for i in items]))

    def jaccards(net: object) -> list[float]:
        with torch.no_grad():
            pred = net(x).numpy()  # type: ignore[operator]
        return [jaccard(p, it[1], 0.5).jaccard for p, it in zip(pred, items)]

    setup_torch(cfg.seed, cfg.num_threads)  # the engine's initial weights
    js0 = jaccards(task.build(cfg).eval())
    res = train(splits, tmp_path / "run", cfg, progress=False)
    hist = json.loads((tmp_path / "run" / "history.json").read_text())
    losses = [s["loss"] for s in hist["steps"]]
    assert len(losses) == steps
    assert np.mean(losses[-5:]) < 0.5 * np.mean(losses[:3]), losses[::5]
    assert (tmp_path / "run" / "loss_curve.png").stat().st_size > 1000
    net, meta = models.load(res.last_checkpoint, model=network)
    assert meta["step"] == steps and meta["fingerprint"]["model"] == network
    js = jaccards(net)
    if network == "varley":
        assert min(js) > 0.6, (js0, js)
    else:
        assert all(j > 1.3 * j0 for j, j0 in zip(js, js0)), (js0, js)
        assert np.mean(js) > np.mean(js0) + 0.05, (js0, js)


def test_same_command_same_weights_and_resume_equals_uninterrupted(
    splits: Path, tmp_path: Path
) -> None:
    cfg = _cfg("varley", max_steps=4, val_every=1)
    a = train(splits, tmp_path / "a", cfg, progress=False)
    a2 = train(splits, tmp_path / "a2", cfg, progress=False)
    b = train(splits, tmp_path / "b", replace(cfg, max_steps=1), progress=False)
    assert b.steps == 1 and b.stopped == "max_steps"
    b = train(splits, tmp_path / "b", cfg, resume=True, progress=False)
    assert a.steps == b.steps == 4
    wa = load_checkpoint(a.last_checkpoint)["model"]
    for other in (a2, b):
        wo = load_checkpoint(other.last_checkpoint)["model"]
        for k in wa:
            torch.testing.assert_close(wa[k], wo[k], rtol=0, atol=0, msg=k)
    hist = json.loads((tmp_path / "b" / "history.json").read_text())
    assert [s["step"] for s in hist["steps"]] == [1, 2, 3, 4]
    prov = hist["provenance"]
    assert prov["model"] == "varley" and prov["config"] == "tiny" and prov["seed"] == 0
    assert len(prov["train_split_sha256"]) == 64 and prov["torch_version"] == torch.__version__
    assert all(np.isfinite(e["val_jaccard"]) for e in hist["epochs"])


def test_resume_refuses_another_model_config_seed_or_split(splits: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    train(splits, run, _cfg("varley", max_steps=1), progress=False)
    with pytest.raises(TrainingError, match=r"model: the run has 'varley', this command 'usn'"):
        train(splits, run, _cfg("usn", max_steps=2), resume=True, progress=False)
    with pytest.raises(TrainingError, match=r"config: the run has 'tiny', this command 'cpu'"):
        train(
            splits,
            run,
            replace(_cfg("varley", max_steps=2), model="cpu"),
            resume=True,
            progress=False,
        )
    with pytest.raises(TrainingError, match=r"seed: the run has 0, this command 7"):
        train(splits, run, _cfg("varley", max_steps=2, seed=7), resume=True, progress=False)
    other = tmp_path / "other"
    shutil.copytree(splits, other)
    with Path(other / "val.h5").open("ab") as f:  # another val split (its bytes differ)
        f.write(b"\0")
    with pytest.raises(TrainingError, match=r"val split sha256: the run has"):
        train(other, run, _cfg("varley", max_steps=2), resume=True, progress=False)
    # without --resume an existing run is refused, never overwritten
    before = (run / "last.pt").read_bytes()
    with pytest.raises(TrainingError, match="pass --resume"):
        train(splits, run, _cfg("varley", max_steps=2), progress=False)
    assert (run / "last.pt").read_bytes() == before


def test_a_checkpoint_of_another_model_or_a_corrupt_one_is_refused(
    splits: Path, tmp_path: Path
) -> None:
    from scdata.adapters.registry import AdapterLoadError, load_adapter

    res = train(splits, tmp_path / "v", _cfg("varley", max_steps=1), progress=False)
    with pytest.raises(ValueError, match=r"a varley \(tiny\) checkpoint, not a usn one"):
        models.load(res.last_checkpoint, model="usn")
    with pytest.raises(ValueError, match=r"config 'tiny', not 'paper'"):
        models.load(res.last_checkpoint, model="varley", config="paper")
    with pytest.raises(AdapterLoadError, match=r"varley \(tiny\) checkpoint, not a usn"):
        load_adapter("usn", {"checkpoint": str(res.last_checkpoint)})
    with pytest.raises(AdapterLoadError, match=r"varley \(tiny\) checkpoint, not a hypernet"):
        load_adapter("hypernet", {"checkpoint": str(res.last_checkpoint)})
    raw = res.last_checkpoint.read_bytes()
    cut = tmp_path / "truncated.pt"
    cut.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match=r"truncated\.pt: not a readable scdata checkpoint"):
        models.load(cut)
    junk = tmp_path / "junk.pt"
    torch.save({"format": "something-else"}, junk)
    with pytest.raises(ValueError, match=r"junk\.pt: not an scdata model checkpoint"):
        models.load(junk)
    # weights of another width under a varley name
    ck = load_checkpoint(res.last_checkpoint)
    ck["model_config"] = varley_mod.VarleyConfig(
        name="tiny", conv_channels=4, dense=(8, 8)
    ).to_dict()
    bad = tmp_path / "mismatch.pt"
    torch.save(ck, bad)
    with pytest.raises(ValueError, match=r"mismatch\.pt: its weights do not fit a varley \(tiny\)"):
        models.load(bad)


def test_torch_missing_names_the_extra(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from scdata.cli.main import main

    monkeypatch.setitem(sys.modules, "torch", None)  # `import torch` now raises ImportError
    with pytest.raises(ImportError, match=r"scdata\[model\]"):
        models.build("varley", "tiny")
    with pytest.raises(ImportError, match=r"scdata\[model\]"):
        models.load(tmp_path / "x.pt")
    assert main(["train", str(tmp_path), "--out", str(tmp_path / "r")]) != 0
    assert "scdata[model]" in capsys.readouterr().err


def test_a_split_without_val_trains_without_selection_and_says_so(
    splits: Path, tmp_path: Path
) -> None:
    noval = tmp_path / "splits"
    noval.mkdir()
    shutil.copy(splits / "train_views.h5", noval / "train_views.h5")
    said: list[str] = []
    res = train(
        noval,
        tmp_path / "run",
        _cfg("usn", max_steps=2, patience=1),
        progress=False,
        log=said.append,
    )
    assert any("without validation, model selection or early stopping" in m for m in said), said
    assert res.best_metric is None and res.steps == 2
    assert res.best_checkpoint is not None and res.best_checkpoint.is_file()  # the final state
    hist = json.loads((tmp_path / "run" / "history.json").read_text())
    assert hist["provenance"]["val_file"] is None
    assert not any("val_jaccard" in e for e in hist["epochs"])


def test_a_nan_loss_stops_and_keeps_the_last_good_state(
    splits: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls = {"n": 0}
    real = GridTask.loss

    def loss(self: GridTask, model: torch.nn.Module, batch: object) -> torch.Tensor:
        calls["n"] += 1
        out = real(self, model, batch)  # type: ignore[arg-type]
        return out * float("nan") if calls["n"] == 3 else out

    monkeypatch.setattr(GridTask, "loss", loss)
    run = tmp_path / "run"
    with pytest.raises(
        TrainingDiverged, match=r"loss is nan at step 3 .*last good state \(step 2\)"
    ):
        train(splits, run, _cfg("varley", max_steps=10), progress=False)
    ck = load_checkpoint(run / "last.pt")
    assert ck["step"] == 2
    assert all(bool(torch.isfinite(v).all()) for v in ck["model"].values())
    monkeypatch.setattr(GridTask, "loss", real)
    res = train(splits, run, _cfg("varley", max_steps=4), resume=True, progress=False)
    assert res.steps == 4


def test_max_minutes_ends_cleanly_with_a_checkpoint(splits: Path, tmp_path: Path) -> None:
    res = train(splits, tmp_path / "run", _cfg("varley", max_minutes=1e-9), progress=False)
    assert res.stopped == "max_minutes"
    ck = load_checkpoint(res.last_checkpoint)
    assert ck["step"] == res.steps == 0
    res = train(splits, tmp_path / "run", _cfg("varley", max_steps=2), resume=True, progress=False)
    assert res.steps == 2


def test_checkpoint_every_s_writes_last_pt_less_often_and_always_at_the_end(
    splits: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import scdata.models.engine as E

    saved: list[tuple[str, int]] = []
    real = E.save_checkpoint

    def counting(path: Path, state: dict[str, Any]) -> None:
        saved.append((Path(path).name, int(state["epoch"])))
        real(path, state)

    monkeypatch.setattr(E, "save_checkpoint", counting)
    cfg = _cfg("varley", epochs=3, val_every=100, checkpoint_every_s=0.0)
    every = train(splits, tmp_path / "every", cfg, progress=False)
    n_every = [e for n, e in saved if n == "last.pt"]
    assert n_every == [1, 2, 3]  # one per epoch (0: the default)
    saved.clear()
    rare = train(splits, tmp_path / "rare", replace(cfg, checkpoint_every_s=3600.0), progress=False)
    assert [e for n, e in saved if n == "last.pt"] == [3]  # only when the run ends
    wa, wb = (load_checkpoint(r.last_checkpoint)["model"] for r in (every, rare))
    for k in wa:  # how often it is saved does not change what is trained
        torch.testing.assert_close(wa[k], wb[k], rtol=0, atol=0, msg=k)
    h = json.loads((tmp_path / "rare" / "history.json").read_text())
    assert [e["epoch"] for e in h["epochs"]] == [0, 1, 2]
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="checkpoint_every_s must be finite and >= 0"):
            TrainConfig(checkpoint_every_s=bad)


def test_bad_settings_are_refused(
    splits: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from scdata.cli.main import main

    with pytest.raises(ValueError, match="max_minutes must be > 0"):
        TrainConfig(max_minutes=0)
    with pytest.raises(ValueError, match="max_steps must be >= 1"):
        TrainConfig(max_steps=-3)
    with pytest.raises(ValueError, match="unknown model 'pointnet'"):
        recipe("pointnet", "paper")
    with pytest.raises(ValueError, match="unknown model 'pointnet'"):
        models.build("pointnet")
    with pytest.raises(ValueError, match="unknown config 'huge'"):
        models.build("usn", "huge")
    out = str(tmp_path / "r")
    assert main(["train", str(splits), "--out", out, "--max-minutes", "0"]) != 0
    assert "--max-minutes must be > 0" in capsys.readouterr().err
    assert main(["train", str(splits), "--out", out, "--steps", "-2"]) != 0
    assert "--steps must be >= 1" in capsys.readouterr().err
    assert main(["train", str(splits), "--out", out, "--checkpoint-every", "-1"]) != 0
    assert "checkpoint_every_s must be finite and >= 0, got -1.0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["train", str(splits), "--out", out, "--model", "pointnet"])
    assert "invalid choice: 'pointnet'" in capsys.readouterr().err
    assert not Path(out).exists()


def test_cli_trains_varley_and_checks_the_adapter(
    splits: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from scdata.cli.main import main

    run = tmp_path / "run"
    rc = main(["train", "--model", "varley", "--config", "tiny", str(splits), "--out", str(run),
               "--steps", "2", "--batch-size", "2", "--no-progress"])  # fmt: skip
    assert rc == 0
    out = capsys.readouterr().out
    assert "trained 2 steps" in out and "best val_jaccard" in out
    assert "check: " in out and "val samples" in out
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["network"] == "varley" and cfg["train"]["batch_size"] == 2
    assert cfg["train"]["lr"] == 1e-4 and cfg["train"]["grad_clip"] is None  # Varley's Adam 1e-4


def test_cpu_recipes() -> None:
    v, u, h = recipe("varley", "cpu"), recipe("usn", "cpu"), recipe("hypernet", "cpu")
    assert models.arch_config("varley", "cpu") == varley_mod.TINY
    assert models.arch_config("usn", "cpu") == usn_mod.TINY
    assert (v.batch_size, v.lr, v.max_minutes) == (8, 1e-3, 8.0)
    assert (u.batch_size, u.lr, u.max_minutes) == (8, 1e-3, 8.0)
    assert (h.lr, h.lr_schedule, h.batch_size, h.max_steps, h.query.tolerance) == (
        1e-3,
        "cosine",
        8,
        2000,
        0.03,
    )
    p = recipe("usn", "paper")
    assert (p.lr, p.batch_size, p.epochs) == (1e-3, 256, 10)
    assert (recipe("varley", "paper").lr, recipe("varley", "paper").batch_size) == (1e-4, 32)


# ---------------------------------------------------------------------------------------------
# adapters


@pytest.fixture(scope="module")
def checkpoints(splits: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """varley and usn trained 30 steps, once per session (shared by the xdist workers)."""
    names = ("varley", "usn")

    def build(tmp: Path) -> None:
        for n in names:
            cfg = _cfg(n, max_steps=30, lr=3e-3, val_every=1000)
            assert (
                train(splits, tmp / n, cfg, progress=False).last_checkpoint == tmp / n / "last.pt"
            )

    tmp = shared_build(tmp_path_factory, "models_checkpoints", build)
    return {n: tmp / n / "last.pt" for n in names}


def test_partial_grid_at_test_time_is_the_training_input(splits: Path) -> None:
    from scdata.adapters.voxel import partial_grid
    from scdata.splits.reader import Split

    with Split(splits / "val.h5", grids=[("varley", "partial_surface")]) as sp:
        for s in sp:
            g, _ = partial_grid(s.partial_points)
            np.testing.assert_array_equal(g, s.grid("varley", "partial_surface"))


def test_varley_and_usn_adapters_give_probability_grids(
    splits: Path, checkpoints: dict[str, Path]
) -> None:
    from scdata.adapters.base import GridOutput, PointsOutput
    from scdata.adapters.prepare import prepare_input
    from scdata.adapters.registry import load_adapter
    from scdata.splits.reader import Split

    v = load_adapter("varley", {"checkpoint": str(checkpoints["varley"])})
    u = load_adapter("usn", {"checkpoint": str(checkpoints["usn"]), "samples": 4, "seed": 1})
    with Split(splits / "train_views.h5", grids=[("varley", "gt_filled")]) as sp:
        inputs = [prepare_input(s, v.input_spec) for s in sp]
    for a in (v, u):
        outs = a.complete(inputs)
        assert len(outs) == len(inputs)
        for o in outs:
            assert isinstance(o, GridOutput) and o.convention == "varley"
            assert o.grid.shape == (40, 40, 40) and o.grid.dtype == np.float32
            assert 0.0 <= o.grid.min() and o.grid.max() <= 1.0 and (o.grid > 0.5).any()
    again = u.complete(inputs)  # the masks come from the seed again: the same result
    np.testing.assert_array_equal(u.complete(inputs)[0].grid, again[0].grid)  # type: ignore[union-attr]
    from scdata.adapters.voxel import partial_grid

    g = partial_grid(inputs[0].points)[0][None].astype(np.float32)
    mean, sigma = u.predict(g)
    pts = load_adapter(
        "usn", {"checkpoint": str(checkpoints["usn"]), "samples": 4, "seed": 1, "output": "points"}
    )
    po = pts.complete(inputs[:1])[0]
    assert isinstance(po, PointsOutput)
    occ = mean[0] > 0.5
    assert len(po.points) == int(occ.sum())
    np.testing.assert_allclose(po.confidence, np.clip(1 - 2 * sigma[0][occ], 0, 1), rtol=1e-6)
    # fingerprints: the checkpoint's sha256 and every argument
    fps = {
        load_adapter("usn", {"checkpoint": str(checkpoints["usn"]), **kw}).fingerprint()  # type: ignore[attr-defined]
        for kw in ({}, {"samples": 4}, {"seed": 1}, {"output": "points"})
    }
    assert len(fps) == 4
    assert (
        v.fingerprint()
        != load_adapter(
            "varley", {"checkpoint": str(checkpoints["varley"]), "batch_size": 3}
        ).fingerprint()
    )  # type: ignore[attr-defined]


def test_the_final_check_says_when_a_model_cannot_complete(
    splits: Path, checkpoints: dict[str, Path], tmp_path: Path
) -> None:
    from scdata.adapters.checks import check_checkpoint

    ok = check_checkpoint("varley", checkpoints["varley"], splits / "val.h5", n=2)
    assert ok.n == ok.n_ok == 1 or ok.n == ok.n_ok == 2
    assert "val samples gave a completion" in ok.summary()
    # a Varley network whose output bias says "empty everywhere" cannot complete
    ck = load_checkpoint(checkpoints["varley"])
    ck["model"]["out.bias"] = torch.full_like(ck["model"]["out.bias"], -50.0)
    ck["model"]["out.weight"] = torch.zeros_like(ck["model"]["out.weight"])
    dead = tmp_path / "dead.pt"
    torch.save(ck, dead)
    bad = check_checkpoint("varley", dead, splits / "val.h5", n=2)
    assert bad.n_ok == 0 and not bad.usable
    assert "CANNOT complete yet" in bad.summary() and "no voxel above 0.5" in bad.summary()
    # a run whose best.pt (chosen on validation) cannot complete but whose last.pt can: the
    # end of training checks both and says which one to bench
    from scdata.adapters.checks import check_run, run_check_summary

    both = check_run("varley", dead, checkpoints["varley"], splits / "val.h5", n=2)
    assert [c.checkpoint for c in both] == [str(dead), str(checkpoints["varley"])]
    text = run_check_summary(both)
    assert "dead.pt: check: the model CANNOT complete yet" in text
    assert f"use {checkpoints['varley']}" in text
    assert f"--adapter-arg checkpoint={checkpoints['varley']}" in text
    # a usable best.pt is checked alone
    alone = check_run("varley", checkpoints["varley"], dead, splits / "val.h5", n=2)
    assert len(alone) == 1 and alone[0].usable
    assert "use " not in run_check_summary(alone)

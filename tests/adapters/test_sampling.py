"""The seed's sampler on analytic occupancy functions (sphere, box, torus).

The seed's g is a *surface* occupancy (high on the surface), so the test functions are shells
``g = sigmoid(k (w - |sdf|))`` (``g > 0.85`` where ``|sdf| < w - ln(0.85/0.15) / k``) and
Gaussian shells ``g = exp(-sdf^2 / (2 s^2))``, each with its analytic gradient; torch versions
of the same functions check the autograd path.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.special import expit

from scdata.adapters.sampling import SamplerConfig, SampleResult, initial_points, sample_implicit

SdfFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
THR_LOGIT = float(np.log(0.85 / 0.15))  # g = sigmoid(z) > 0.85  <=>  z > 1.7346


# ----------------------------------------------------------------------- analytic shapes (numpy)


def sphere_sdf(x: np.ndarray, r: float = 0.4) -> tuple[np.ndarray, np.ndarray]:
    n = np.linalg.norm(x, axis=1)
    return n - r, x / np.maximum(n, 1e-12)[:, None]


def torus_sdf(x: np.ndarray, big: float = 0.3, small: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    rho = np.hypot(x[:, 0], x[:, 1])
    q = rho - big
    d = np.hypot(q, x[:, 2])
    rho_safe = np.maximum(rho, 1e-12)
    g = np.stack([q * x[:, 0] / rho_safe, q * x[:, 1] / rho_safe, x[:, 2]], axis=1)
    return d - small, g / np.maximum(d, 1e-12)[:, None]


BOX_HALF = np.array([0.3, 0.2, 0.25])


def box_sdf(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    q = np.abs(x) - BOX_HALF
    qp = np.maximum(q, 0.0)
    out = np.linalg.norm(qp, axis=1)
    sdf = out + np.minimum(q.max(axis=1), 0.0)
    sign = np.where(x < 0, -1.0, 1.0)
    g_out = qp / np.maximum(out, 1e-12)[:, None]
    g_in = np.zeros_like(x)
    g_in[np.arange(len(x)), q.argmax(axis=1)] = 1.0
    return sdf, np.where((out > 0)[:, None], g_out, g_in) * sign


SHAPES: dict[str, SdfFn] = {"sphere": sphere_sdf, "box": box_sdf, "torus": torus_sdf}


class Shell:
    """g = sigmoid(k (w - |sdf|)); ``logit=True`` returns k (w - |sdf|) instead."""

    def __init__(self, sdf: SdfFn, k: float = 40.0, w: float = 0.08, logit: bool = False):
        self.sdf, self.k, self.w, self.logit = sdf, k, w, logit

    @property
    def band(self) -> float:  # |sdf| below which g > 0.85
        return self.w - THR_LOGIT / self.k

    def __call__(self, x: np.ndarray) -> np.ndarray:
        z = self.k * (self.w - np.abs(self.sdf(x)[0]))
        return z if self.logit else expit(z)

    def grad(self, x: np.ndarray) -> np.ndarray:
        d, n = self.sdf(x)
        dz = (-self.k * np.sign(d))[:, None] * n
        if self.logit:
            return dz
        g = expit(self.k * (self.w - np.abs(d)))
        return (g * (1 - g))[:, None] * dz


class Gaussian:
    """g = exp(-sdf^2 / (2 s^2)): grad log g = -sdf / s^2 * n, so a step of s^2 projects."""

    def __init__(self, sdf: SdfFn, s: float = 0.1):
        self.sdf, self.s = sdf, s

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return np.exp(-(self.sdf(x)[0] ** 2) / (2 * self.s**2))

    def grad(self, x: np.ndarray) -> np.ndarray:
        d, n = self.sdf(x)
        return (np.exp(-(d**2) / (2 * self.s**2)) * -d / self.s**2)[:, None] * n


# ------------------------------------------------------------------------ the same, in torch


def torch_sdf(name: str, x: Any) -> Any:
    import torch

    if name == "sphere":
        return torch.linalg.norm(x, dim=1) - 0.4
    if name == "torus":
        q = torch.linalg.norm(x[:, :2], dim=1) - 0.3
        return torch.sqrt(q**2 + x[:, 2] ** 2) - 0.1
    q = x.abs() - torch.as_tensor(BOX_HALF, dtype=x.dtype)
    return torch.linalg.norm(q.clamp_min(0), dim=1) + q.max(dim=1).values.clamp_max(0)


def torch_shell(name: str, k: float = 40.0, w: float = 0.08, logit: bool = False) -> Any:
    import torch

    def f(x: Any) -> Any:
        z = k * (w - torch_sdf(name, x).abs())
        return z if logit else torch.sigmoid(z)

    return f


# ----------------------------------------------------------------------------------- helpers

SMALL = {"n_points": 3000, "fps_points": 1500, "seed": 3}
# Plain gradient steps need a step matched to the function's slope (the paper's 0.1 suits its
# network, not a k = 40 shell); Adam's steps are ~lr whatever the slope.
PAPER = SamplerConfig(step=0.002, **SMALL)  # type: ignore[arg-type]
CODE = SamplerConfig(variant="code", step=0.02, **SMALL)  # type: ignore[arg-type]


def abs_sdf(name: str, pts: np.ndarray) -> np.ndarray:
    return np.abs(SHAPES[name](pts.astype(np.float64))[0])


def check_kept(res: SampleResult, fn: Callable[[np.ndarray], np.ndarray], cfg: SamplerConfig):
    conf = res.confidence.astype(np.float64)
    assert res.points.dtype == np.float32 and res.confidence.dtype == np.float32
    assert res.points.shape == (len(conf), 3)
    assert (conf > cfg.threshold).all() if cfg.variant == "paper" else (conf >= 0.85).all()
    # recomputed at the returned (float32-rounded) points
    again = fn(res.points.astype(np.float64))
    np.testing.assert_allclose(again, conf, atol=2e-4)
    assert (again > cfg.threshold - 2e-4).all()
    assert res.n_kept_total == res.kept_per_iteration.sum()
    assert len(res.kept_per_iteration) == cfg.iterations


# --------------------------------------------------------------------------------------- tests


def test_paper_step_is_a_projection_for_a_gaussian_shell() -> None:
    # grad log g = -sdf/s^2 * x/|x| for the sphere: one step of s^2 lands on |x| = r exactly, so
    # from iteration 1 on every point is kept and lies on the sphere.
    s = 0.1
    fn = Gaussian(sphere_sdf, s)
    cfg = SamplerConfig(n_points=2000, step=s**2, fps_points=None, iterations=5)
    res = sample_implicit(fn, cfg, grad=fn.grad)
    x0 = initial_points(cfg)
    n0 = int((fn(x0) > 0.85).sum())  # kept before any step: hand-computed
    np.testing.assert_array_equal(res.kept_per_iteration, [n0, 2000, 2000, 2000, 2000])
    np.testing.assert_allclose(res.confidence[n0:], 1.0, atol=1e-6)
    on = res.points[n0:].astype(np.float64)
    np.testing.assert_allclose(np.linalg.norm(on, axis=1), 0.4, atol=1e-6)
    # each start point moved radially
    dirs = x0 / np.linalg.norm(x0, axis=1, keepdims=True)
    np.testing.assert_allclose(on[:2000] / 0.4, dirs, atol=1e-5)
    # finite differences give the same result (error O(eps^2))
    res_fd = sample_implicit(fn, cfg)
    np.testing.assert_array_equal(res_fd.kept_per_iteration, res.kept_per_iteration)
    np.testing.assert_allclose(res_fd.points, res.points, atol=1e-5)


@pytest.mark.parametrize("name", list(SHAPES))
@pytest.mark.parametrize("cfg", [PAPER, CODE], ids=["paper", "code"])
@pytest.mark.parametrize("gradient", ["analytic", "fd"])
def test_points_near_surface_numpy(name: str, cfg: SamplerConfig, gradient: str) -> None:
    fn = Shell(SHAPES[name])
    res = sample_implicit(fn, cfg, grad=fn.grad if gradient == "analytic" else None)
    assert len(res.points) == cfg.fps_points  # more than 1500 kept, then FPS
    check_kept(res, fn, cfg)
    d = abs_sdf(name, res.points)
    assert d.max() <= fn.band + 1e-4  # what the threshold alone guarantees
    assert np.median(d) < 0.6 * fn.band  # concentrated towards the surface itself
    if name == "sphere":
        assert np.median(d) < 0.05 * 0.4  # 5% of the radius


def test_fd_agrees_with_analytic() -> None:
    fn = Shell(torus_sdf)
    for cfg in (PAPER, CODE):
        a = sample_implicit(fn, cfg, grad=fn.grad)
        b = sample_implicit(fn, cfg)
        rel = np.abs(a.kept_per_iteration - b.kept_per_iteration).sum() / a.n_kept_total
        assert rel < 0.01


def test_logit_output_equals_probability_output() -> None:
    p_fn, l_fn = Shell(box_sdf), Shell(box_sdf, logit=True)
    for cfg in (PAPER, CODE):
        a = sample_implicit(p_fn, cfg, grad=p_fn.grad)
        b = sample_implicit(l_fn, replace(cfg, output="logit"), grad=l_fn.grad)
        np.testing.assert_array_equal(a.kept_per_iteration, b.kept_per_iteration)
        np.testing.assert_allclose(a.points, b.points, atol=1e-6)
        np.testing.assert_allclose(a.confidence, b.confidence, atol=1e-6)


@pytest.mark.parametrize("variant", ["paper", "code"])
def test_more_points_when_n_grows(variant: str) -> None:
    fn = Shell(sphere_sdf)
    base = PAPER if variant == "paper" else CODE
    counts = []
    for n in (1000, 4000, 16000):
        res = sample_implicit(fn, replace(base, n_points=n, fps_points=None), grad=fn.grad)
        counts.append(len(res.points))
        assert np.median(abs_sdf("sphere", res.points)) < 0.6 * fn.band
    assert counts[0] < counts[1] < counts[2]
    assert counts[2] > 10 * counts[0]  # grows with N (x16 here), the "arbitrary resolution"


def test_code_variant_start_cap_and_fps() -> None:
    fn = Shell(sphere_sdf)
    cfg = replace(CODE, fps_points=None)
    res = sample_implicit(fn, cfg, grad=fn.grad)
    assert res.n_start == 2 * cfg.n_points
    assert res.n_kept_total > cfg.n_points  # the cap is exercised
    assert res.n_selected == len(res.points) == cfg.n_points
    res2 = sample_implicit(fn, replace(cfg, fps_points=1000), grad=fn.grad)
    assert len(res2.points) == 1000 and res2.n_selected == cfg.n_points
    # the FPS subset is a subset of the drawn points
    assert cKDTree(res.points).query(res2.points)[0].max() == 0.0


def test_deterministic_under_seed() -> None:
    fn = Shell(torus_sdf)
    for cfg in (PAPER, CODE):
        a = sample_implicit(fn, cfg, grad=fn.grad)
        b = sample_implicit(fn, cfg, grad=fn.grad)
        np.testing.assert_array_equal(a.points, b.points)
        np.testing.assert_array_equal(a.confidence, b.confidence)
        c = sample_implicit(fn, replace(cfg, seed=cfg.seed + 1), grad=fn.grad)
        assert not np.array_equal(a.points, c.points)


def test_chunking_does_not_change_the_result() -> None:
    fn = Shell(box_sdf)
    for cfg in (PAPER, CODE):
        for grad in (fn.grad, None):
            a = sample_implicit(fn, cfg, grad=grad)
            b = sample_implicit(fn, replace(cfg, chunk_size=7 * 97), grad=grad)
            np.testing.assert_array_equal(a.points, b.points)


def test_chunk_size_bounds_each_call() -> None:
    sizes: list[int] = []
    shell = Shell(sphere_sdf)

    def fn(x: np.ndarray) -> np.ndarray:
        sizes.append(len(x))
        return shell(x)

    cfg = replace(PAPER, chunk_size=700, iterations=2)
    sample_implicit(fn, cfg, grad=shell.grad)
    assert max(sizes) == 700
    sizes.clear()
    sample_implicit(fn, cfg)  # finite differences: 100 centres x 7 per call
    assert max(sizes) == 700


def test_uniform_start_in_box() -> None:
    cfg = SamplerConfig(n_points=500, start="uniform", start_low=(-1, 0, 2), start_high=(0, 1, 3))
    x = initial_points(cfg)
    assert x.shape == (500, 3)
    assert (x.min(axis=0) >= [-1, 0, 2]).all() and (x.max(axis=0) <= [0, 1, 3]).all()
    g = SamplerConfig(n_points=20000, start_std=0.1, start_center=(1, 2, 3))
    xg = initial_points(g)
    np.testing.assert_allclose(xg.mean(axis=0), [1, 2, 3], atol=0.005)
    np.testing.assert_allclose(xg.std(axis=0), 0.1, rtol=0.03)
    assert initial_points(SamplerConfig(n_points=10, variant="code")).shape == (20, 3)


def test_uniform_start_samples_a_shell_far_from_origin() -> None:
    # a sphere centred off the origin, start points spread over a box around it
    c = np.array([1.0, -0.5, 0.2])
    shell = Shell(lambda x: sphere_sdf(x - c))
    cfg = replace(CODE, start="uniform", start_low=(0.4, -1.1, -0.4), start_high=(1.6, 0.1, 0.8))
    res = sample_implicit(shell, cfg, grad=shell.grad)
    d = np.abs(np.linalg.norm(res.points - c, axis=1) - 0.4)
    assert len(res.points) == 1500 and np.median(d) < 0.6 * shell.band


def test_solid_occupancy_fills_the_volume() -> None:
    # With a *solid* occupancy sigmoid(k (r - |x|)) the kept points are the interior, not the
    # surface: every one clears the threshold, i.e. |x| < r - 1.7346 / k.
    k, r = 40.0, 0.4

    def solid(x: np.ndarray) -> np.ndarray:
        return expit(k * (r - np.linalg.norm(x, axis=1)))

    res = sample_implicit(solid, replace(PAPER, fps_points=None))
    norms = np.linalg.norm(res.points, axis=1)
    assert (norms < r - THR_LOGIT / k + 1e-5).all()
    # N(0, 0.1) starts almost all inside: kept at once (hand count from the start points)
    x0 = initial_points(PAPER)
    assert res.kept_per_iteration[0] == (solid(x0) > 0.85).sum() > 0.99 * 3000


def test_nothing_kept() -> None:
    res = sample_implicit(lambda x: np.zeros(len(x)), replace(PAPER, iterations=3))
    assert res.points.shape == (0, 3) and res.confidence.shape == (0,)
    assert res.n_kept_total == 0 and res.kept_per_iteration.tolist() == [0, 0, 0]


# ------------------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    ("fn", "match"),
    [
        (lambda x: np.zeros((len(x), 2)), r"shape \(\d+, 2\)"),
        (lambda x: np.full(len(x), np.nan), "non-finite"),
        (lambda x: np.full(len(x), 1.5), r"outside \[0, 1\].*output='logit'"),
    ],
)
def test_bad_function_output(fn: Callable[[np.ndarray], np.ndarray], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        sample_implicit(fn, replace(PAPER, iterations=2))


def test_bad_gradient_output() -> None:
    shell = Shell(sphere_sdf)
    with pytest.raises(ValueError, match=r"grad returned shape"):
        sample_implicit(shell, PAPER, grad=lambda x: np.zeros((len(x), 2)))
    with pytest.raises(TypeError, match="must be callable"):
        sample_implicit(shell, PAPER, grad=3)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="must be callable"):
        sample_implicit(3, PAPER)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_points": 0}, "n_points"),
        ({"iterations": 0}, "iterations"),
        ({"threshold": 1.0}, "threshold"),
        ({"step": -0.1}, "step"),
        ({"variant": "other"}, "variant"),
        ({"start": "sphere"}, "start"),
        ({"start_low": (0, 0, 0), "start_high": (1, 1, 0)}, "start_low"),
        ({"fps_points": 0}, "fps_points"),
        ({"fps_method": "magic"}, "fps_method"),
        ({"output": "sdf"}, "output"),
        ({"chunk_size": 3}, "chunk_size"),
        ({"fd_eps": 0.0}, "fd_eps"),
    ],
)
def test_bad_config(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        SamplerConfig(**kwargs)


def test_presets() -> None:
    p = SamplerConfig.paper()
    assert (p.n_points, p.iterations, p.threshold, p.step, p.start_std) == (
        100_000,
        20,
        0.85,
        0.1,
        0.1,
    )
    assert (p.variant, p.fps_points, p.n_start) == ("paper", 16_384, 100_000)
    c = SamplerConfig.published_code(n_points=10)
    assert (c.variant, c.start_std, c.step, c.n_start) == ("code", 1.0, 0.1, 20)


# ----------------------------------------------------------------------------------- torch


@pytest.mark.parametrize("name", list(SHAPES))
@pytest.mark.parametrize("cfg", [PAPER, CODE], ids=["paper", "code"])
def test_points_near_surface_torch(name: str, cfg: SamplerConfig) -> None:
    pytest.importorskip("torch")
    fn = Shell(SHAPES[name])
    res = sample_implicit(torch_shell(name), cfg)
    assert len(res.points) == cfg.fps_points
    check_kept(res, fn, cfg)
    d = abs_sdf(name, res.points)
    assert d.max() <= fn.band + 1e-4 and np.median(d) < 0.6 * fn.band
    # float64 autograd reproduces the numpy analytic run
    ref = sample_implicit(fn, cfg, grad=fn.grad)
    t64 = sample_implicit(torch_shell(name), replace(cfg, torch_dtype="float64"))
    np.testing.assert_array_equal(t64.kept_per_iteration, ref.kept_per_iteration)
    np.testing.assert_allclose(t64.points, ref.points, atol=1e-6)


def test_adam_matches_torch_optim_reference() -> None:
    # The published loop, written with torch.optim.Adam and BCEWithLogitsLoss(mean), from the
    # same start points; our hand-written Adam must reproduce its kept points.
    torch = pytest.importorskip("torch")
    cfg = SamplerConfig.published_code(
        n_points=2000, iterations=8, step=0.05, start_std=0.3, fps_points=None, output="logit"
    )
    f = torch_shell("torus", logit=True)
    x = torch.tensor(initial_points(cfg), dtype=torch.float64, requires_grad=True)
    opt = torch.optim.Adam([x], lr=cfg.step)
    loss_fn = torch.nn.BCEWithLogitsLoss(reduction="mean")
    kept, counts = [], []
    for _ in range(cfg.iterations):
        logits = f(x)
        keep = torch.sigmoid(logits) >= cfg.threshold
        kept.append(x.detach()[keep].clone().numpy())
        counts.append(int(keep.sum()))
        opt.zero_grad()
        loss_fn(logits, torch.ones_like(logits)).backward()
        opt.step()
    ref = np.concatenate(kept)
    res = sample_implicit(f, replace(cfg, torch_dtype="float64"))
    np.testing.assert_array_equal(res.kept_per_iteration, counts)
    assert res.n_kept_total == len(ref) > cfg.n_points
    # the final draw: N distinct rows of the reference's kept points
    assert len(res.points) == cfg.n_points
    assert cKDTree(ref).query(res.points.astype(np.float64))[0].max() < 1e-6
    # the numpy analytic path with the same config agrees as well
    shell = Shell(torus_sdf, logit=True)
    res_np = sample_implicit(shell, cfg, grad=shell.grad)
    np.testing.assert_array_equal(res_np.kept_per_iteration, counts)


def test_torch_module_mlp_and_mode_restored() -> None:
    torch = pytest.importorskip("torch")
    torch.manual_seed(0)

    class Net(torch.nn.Module):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__()
            self.body = torch.nn.Sequential(
                torch.nn.Linear(3, 32),
                torch.nn.LeakyReLU(0.2),
                torch.nn.Dropout(0.5),  # would scramble sampling if left in train mode
                torch.nn.Linear(32, 1),
            )

        def forward(self, x: Any) -> Any:
            return torch.sigmoid(
                self.body(x) + 3.0 - 20.0 * (x.norm(dim=1, keepdim=True) - 0.3).abs()
            )

    net = Net()
    net.train()
    cfg = replace(CODE, n_points=2000, fps_points=500)
    a = sample_implicit(net, cfg)
    b = sample_implicit(net, cfg)
    assert net.training  # restored
    assert all(p.grad is None for p in net.parameters())  # parameters untouched
    np.testing.assert_array_equal(a.points, b.points)  # eval mode: no dropout noise
    assert len(a.points) == 500 and (a.confidence >= 0.85).all()
    with torch.no_grad():
        again = net.eval()(torch.as_tensor(a.points)).numpy().ravel()
    np.testing.assert_allclose(again, a.confidence, atol=1e-5)
    # works under an outer no_grad, as in an evaluation loop
    with torch.no_grad():
        c = sample_implicit(net, cfg)
    np.testing.assert_array_equal(a.points, c.points)


def test_backend_detection() -> None:
    torch = pytest.importorskip("torch")
    f = torch_shell("sphere")
    cfg = replace(PAPER, iterations=3)
    # a plain torch callable: fails on numpy, works on tensors -> torch
    auto = sample_implicit(f, cfg)
    forced = sample_implicit(f, replace(cfg, backend="torch"))
    np.testing.assert_array_equal(auto.points, forced.points)
    with pytest.raises(ValueError, match="backend='numpy'"):
        sample_implicit(torch.nn.Linear(3, 1), replace(cfg, backend="numpy"))
    with pytest.raises(ValueError, match="autograd"):
        sample_implicit(f, replace(cfg, backend="torch"), grad=lambda x: x)

    # a numpy function whose failure is its own is re-raised as is
    def broken(x: np.ndarray) -> np.ndarray:
        raise KeyError("broken model")

    with pytest.raises(KeyError, match="broken model"):
        sample_implicit(broken, cfg)

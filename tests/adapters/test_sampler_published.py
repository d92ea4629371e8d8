"""The seed's sampler steps in logit space, for logit and probability outputs alike.

The published algorithm is written here from its description (PROTOCOL.md section 6: 2N
start points from N(0, 1), Adam lr 0.1 on the mean BCE-with-logits against 1, keep
sigmoid >= 0.85 each iteration before the step), in torch, and its kept counts per iteration
are compared with scdata's on an analytic shell whose far points have logits of -30 and below.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from scdata.adapters import ImplicitOutput
from scdata.adapters.prepare import sampler_config
from scdata.adapters.sampling import SamplerConfig, sample_implicit

W = np.array([20.0, 0.0, 0.0])  # logit l(x) = W . x + C, |W|^2 = 400
X0 = np.array([0.1, 0.2, -0.3])
C = -30.0 - float(W @ X0)  # l(X0) = -30: sigmoid = 9.4e-14


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-z))


@pytest.mark.parametrize("output", ["logit", "probability"])
def test_a_logit_of_minus_30_moves_as_published(output: str) -> None:
    def fn(x: np.ndarray) -> np.ndarray:
        lg = x @ W + C
        return lg if output == "logit" else _sigmoid(lg)

    def grad(x: np.ndarray) -> np.ndarray:
        lg = x @ W + C
        if output == "logit":
            return np.tile(W, (len(x), 1))
        s = _sigmoid(lg)
        return (s * (1 - s))[:, None] * W

    cfg = SamplerConfig(
        n_points=1, iterations=2, step=0.1, start_std=1e-12, start_center=tuple(X0),
        fps_points=None, output=output,  # type: ignore[arg-type]
    )  # fmt: skip
    res = sample_implicit(fn, cfg, grad=grad)
    # the paper's step: x1 = x0 - step * grad BCE(sigmoid(l), 1) = x0 + step * sigmoid(30) * W
    x1 = X0 + 0.1 * (1.0 / (1.0 + math.exp(-30.0))) * W
    assert res.kept_per_iteration.tolist() == [0, 1]  # l(x1) = -30 + 40 = 10: kept
    np.testing.assert_allclose(res.points[0], x1, atol=1e-6)
    assert res.confidence[0] == pytest.approx(1.0 / (1.0 + math.exp(-10.0)), rel=1e-6)
    # the earlier rule, grad g / max(g, 1e-7), moved it by 9.4e-14 / 1e-7 of that: frozen
    g0 = 1.0 / (1.0 + math.exp(30.0))
    assert 0.1 * g0 / 1e-7 * 400 < 1e-3


def _shell_logit_np(x: np.ndarray) -> np.ndarray:
    return 4.0 - ((np.linalg.norm(x, axis=1) - 0.5) / 0.2) ** 2


def test_code_variant_kept_counts_equal_the_published_algorithm() -> None:
    torch = pytest.importorskip("torch")
    F = torch.nn.functional
    n, iters, seed = 1000, 20, 3

    def shell_logit(x):  # type: ignore[no-untyped-def]
        return 4.0 - ((torch.linalg.norm(x, dim=1) - 0.5) / 0.2) ** 2

    # -- the published algorithm, from its description --
    start = np.random.default_rng(seed).normal(0.0, 1.0, size=(2 * n, 3))
    x = torch.tensor(start, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.Adam([x], lr=0.1)
    published = []
    for _ in range(iters):
        logits = shell_logit(x)
        published.append(int((torch.sigmoid(logits) >= 0.85).sum()))
        loss = F.binary_cross_entropy_with_logits(logits, torch.ones_like(logits))
        opt.zero_grad()
        loss.backward()
        opt.step()
    # the case matters: many start points have logits far below -16 (g < 1e-7)
    assert (_shell_logit_np(start) < -30).sum() > 0.2 * len(start)

    base = SamplerConfig.published_code(
        n_points=n, iterations=iters, seed=seed, fps_points=None, torch_dtype="float64"
    )
    got_logit = sample_implicit(
        shell_logit, sampler_config(ImplicitOutput(shell_logit, output="logit"), base)
    )
    prob = lambda x: torch.sigmoid(shell_logit(x))  # noqa: E731
    got_prob = sample_implicit(prob, sampler_config(ImplicitOutput(prob), base))
    assert got_logit.kept_per_iteration.tolist() == published
    assert got_prob.kept_per_iteration.tolist() == published

    # numpy probabilities with their analytic gradient, too
    def g_np(p: np.ndarray) -> np.ndarray:
        return _sigmoid(_shell_logit_np(p))

    def dg_np(p: np.ndarray) -> np.ndarray:
        r = np.linalg.norm(p, axis=1)
        dl = (-2.0 * (r - 0.5) / 0.2**2 / r)[:, None] * p
        s = g_np(p)
        return (s * (1 - s))[:, None] * dl

    got_np = sample_implicit(g_np, SamplerConfig.published_code(
        n_points=n, iterations=iters, seed=seed, fps_points=None), grad=dg_np)  # fmt: skip
    assert got_np.kept_per_iteration.tolist() == published


def test_implicit_output_states_its_output() -> None:
    out = ImplicitOutput(lambda x: x[:, 0], output="logit")
    assert sampler_config(out).output == "logit"
    assert sampler_config(ImplicitOutput(lambda x: x[:, 0])).output == "probability"
    with pytest.raises(ValueError, match="probability' or 'logit"):
        ImplicitOutput(lambda x: x, output="logits")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="contradicts"):
        ImplicitOutput(lambda x: x, sampler={"output": "logit"})

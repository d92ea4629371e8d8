"""The optional depth-noise model."""

from __future__ import annotations

import numpy as np

from scdata.render.noise import NoiseConfig, apply_depth_noise


def test_noise_statistics_and_determinism() -> None:
    depth = np.full((200, 200), 1.0, np.float32)
    depth[:20] = 0.0  # no return stays no return
    cfg = NoiseConfig(quantize=False)
    a = apply_depth_noise(depth, 554.0, cfg, np.random.default_rng(0))
    b = apply_depth_noise(depth, 554.0, cfg, np.random.default_rng(0))
    np.testing.assert_array_equal(a, b)
    assert (a[:20] == 0).all()
    sigma = 0.0012 + 0.0019 * (1.0 - 0.4) ** 2
    assert abs(a[20:].std() - sigma) / sigma < 0.05
    assert abs(a[20:].mean() - 1.0) < 1e-3


def test_quantisation_and_dropout() -> None:
    depth = np.random.default_rng(1).uniform(0.5, 1.5, (100, 100)).astype(np.float32)
    cfg = NoiseConfig(sigma_a=0.0, sigma_b=0.0, dropout=0.3)
    out = apply_depth_noise(depth, 554.0, cfg, np.random.default_rng(2))
    assert abs((out == 0).mean() - 0.3) < 0.02
    z = out[out > 0].astype(np.float64)
    fb = 554.0 * cfg.baseline
    disp = fb / z / cfg.disparity_step  # integral disparity steps after quantisation
    np.testing.assert_allclose(disp, np.round(disp), atol=1e-3)
    # the step grows like z^2: at 1.5 m about 9x the step at 0.5 m
    assert np.abs(out - depth)[out > 0].max() < 1.5**2 * cfg.disparity_step / fb

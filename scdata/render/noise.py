"""An optional depth-sensor noise model (off by default), applied to the z-depth image.

Kinect-style (Nguyen, Izadi & Lovell 2012; Khoshelham & Elberink 2012), in order:

1. pixel dropout: each valid pixel is lost with probability ``dropout`` (returns 0);
2. axial noise: ``z += N(0, sigma(z))`` with ``sigma(z) = sigma_a + sigma_b * (z - sigma_z0)^2``
   (defaults 0.0012 + 0.0019 (z - 0.4)^2 m, the structured-light fit);
3. quantisation of disparity: depth is snapped to the disparity step ``disparity_step`` px of a
   camera with baseline ``baseline`` m and focal length ``fx`` px, i.e.
   ``z_q = fx * b / (round(fx * b / (z * s)) * s)`` with ``s = disparity_step``.

Seeded per (run seed, object, view), so results do not depend on the number of workers.
Its parameters are stored in the shard's config.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class NoiseConfig:
    sigma_a: float = 0.0012
    sigma_b: float = 0.0019
    sigma_z0: float = 0.4
    baseline: float = 0.075
    disparity_step: float = 0.125
    dropout: float = 0.0
    quantize: bool = True

    def __post_init__(self) -> None:
        if not 0.0 <= self.dropout < 1.0:
            raise ValueError(f"dropout must be a probability in [0, 1), got {self.dropout!r}")
        for k in ("sigma_a", "sigma_b", "sigma_z0", "baseline", "disparity_step"):
            v = getattr(self, k)
            if not (v >= 0 and v < float("inf")):
                raise ValueError(f"noise {k} must be a finite number >= 0, got {v!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def apply_depth_noise(
    depth: NDArray[np.float32], fx: float, cfg: NoiseConfig, rng: np.random.Generator
) -> NDArray[np.float32]:
    """Return a noisy copy of a z-depth image (0 = no return stays 0)."""
    d = np.array(depth, dtype=np.float64, copy=True)
    valid = d > 0
    if cfg.dropout > 0:
        valid &= rng.random(d.shape) >= cfg.dropout
    z = d[valid]
    z = z + rng.normal(size=z.shape) * (cfg.sigma_a + cfg.sigma_b * (z - cfg.sigma_z0) ** 2)
    if cfg.quantize and cfg.disparity_step > 0:
        fb = fx * cfg.baseline
        disp = np.maximum(np.round(fb / (z * cfg.disparity_step)), 1.0) * cfg.disparity_step
        z = fb / disp
    out = np.zeros_like(d)
    out[valid] = np.maximum(z, 0.0)
    return out.astype(np.float32)

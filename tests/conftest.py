"""Shared fixtures: small analytic meshes and a helper to run GL backends in a subprocess."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh


@pytest.fixture
def sphere_mesh() -> trimesh.Trimesh:
    """A 0.1 m radius icosphere (facet sagitta ~4e-6 m), centred at the origin."""
    return trimesh.creation.icosphere(subdivisions=6, radius=0.1)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)

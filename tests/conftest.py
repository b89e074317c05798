"""Shared test fixtures: seeded random numbers and small random (asymmetric) grids."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)


@pytest.fixture
def random_grid() -> Callable[..., np.ndarray]:
    """``random_grid(shape, density=0.3, seed=0)``: a bool grid no axis swap or flip preserves
    (almost surely), so a format that mixes up axes fails the comparison."""

    def make(shape: tuple[int, ...], density: float = 0.3, seed: int = 0) -> np.ndarray:
        return np.random.default_rng(seed).random(shape) < density

    return make

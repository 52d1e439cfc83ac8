"""Shared fixtures and helpers for the test suite."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pumactl.plant import Puma560

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


@pytest.fixture
def plant() -> Puma560:
    return Puma560()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


def random_states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Random configurations over the full circle, and velocities up to 3 rad/s."""
    return rng.uniform(-np.pi, np.pi, (n, 3)), rng.uniform(-3, 3, (n, 3))


def require_ghdl() -> None:
    """Skip without GHDL, except in CI (PUMACTL_REQUIRE_GHDL=1), where it must be there."""
    import os
    import shutil

    if shutil.which("ghdl") is None:
        if os.environ.get("PUMACTL_REQUIRE_GHDL") == "1":
            pytest.fail("GHDL is required here (PUMACTL_REQUIRE_GHDL=1): apt-get install -y ghdl")
        pytest.skip("GHDL not installed (apt-get install -y ghdl)")

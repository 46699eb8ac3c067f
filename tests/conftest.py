import numpy as np
import pytest

import philc


@pytest.fixture(scope="session")
def arm() -> philc.TwoLinkArm:
    return philc.TwoLinkArm()


@pytest.fixture(scope="session")
def arm_system(arm: philc.TwoLinkArm) -> philc.PortHamiltonianSystem:
    return arm.closed_loop()


@pytest.fixture(scope="session")
def grid() -> philc.TimeGrid:
    return philc.TimeGrid(L=4.0, dt=1e-3)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def smooth_signal(grid: philc.TimeGrid, rng: np.random.Generator, m: int, n_modes: int = 4):
    """A random smooth signal: a few sine modes with random amplitudes."""
    t = grid.t[:, None]
    out = np.zeros((grid.n_nodes, m))
    for k in range(1, n_modes + 1):
        out += rng.normal(size=m) / k * np.sin(np.pi * k * t / grid.L + rng.uniform(0, np.pi))
    return out

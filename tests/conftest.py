import os
import shutil
import tempfile

import numpy as np
import pytest

import philc

_CACHE_ENV = "PHILC_COMPILATION_CACHE"
_KERNEL_ENV = "PHILC_C_KERNELS"


def pytest_configure(config: pytest.Config) -> None:
    # One JAX compilation cache for the whole session: every xdist worker and every CLI
    # subprocess a test starts inherit the variable, so a model is compiled once per session
    # (and nothing is written to the user's ~/.cache).
    if _CACHE_ENV not in os.environ and not hasattr(config, "workerinput"):
        os.environ[_CACHE_ENV] = tempfile.mkdtemp(prefix="philc-test-jax-")
        config._philc_cache = os.environ[_CACHE_ENV]
    if _KERNEL_ENV not in os.environ and not hasattr(config, "workerinput"):
        os.environ[_KERNEL_ENV] = tempfile.mkdtemp(prefix="philc-test-c-")  # the same for C
        config._philc_kernels = os.environ[_KERNEL_ENV]
    philc.enable_compilation_cache()


def pytest_unconfigure(config: pytest.Config) -> None:
    for made in (getattr(config, "_philc_cache", None), getattr(config, "_philc_kernels", None)):
        if made is not None:
            shutil.rmtree(made, ignore_errors=True)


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


# -- a real browser for the tests of the live view and of the documentation site ----------
def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    return None


@pytest.fixture(scope="session")
def browser():
    """One headless chromium per test process (skipped without it, except under CI, where the
    Makefile has installed it)."""
    webdriver = pytest.importorskip("selenium.webdriver")
    binary, driver = _chromium(), shutil.which("chromedriver")
    if binary is None or driver is None:
        if os.environ.get("CI"):
            pytest.fail("CI needs chromium and chromedriver (the Makefile installs them)")
        pytest.skip("no chromium/chromedriver on this machine")
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    for arg in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--window-size=1300,1500",
    ):
        opts.add_argument(arg)
    opts.binary_location = binary
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    drv = webdriver.Chrome(service=Service(driver), options=opts)
    yield drv
    drv.quit()

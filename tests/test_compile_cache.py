"""The persistent compilation cache: on for the commands, off on request, the user's own kept,
results identical with a cached executable."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = """
import sys, numpy as np, jax, philc
events = []
jax.monitoring.register_event_listener(lambda name, **kw: events.append(name))
grid = philc.TimeGrid(1.0, 1e-2)
arm = philc.TwoLinkArm().closed_loop()
jax.jit(lambda x: x + 1)(1.0)             # a compilation before the cache is enabled
path = philc.enable_compilation_cache()
if sys.argv[1] != "path only":
    u = np.stack([np.sin(grid.t), np.cos(grid.t)], -1)
    y = philc.simulate(arm, grid, u, np.zeros(4)).y
    np.save(sys.argv[1], y)
print(path, events.count("/jax/compilation_cache/cache_hits"))
"""


def _run(tmp_path: Path, out: str | None, **env: str) -> tuple[str, int]:
    """The script in a fresh process; ``out=None``: only the cache directory it chose."""
    full = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_COMPILATION", "PHILC_"))}
    # trials in XLA (not compiled C), so that they go through JAX's cache
    full.update(XDG_CACHE_HOME=str(tmp_path / "xdg"), PHILC_C_KERNELS="0", **env)
    res = subprocess.run(
        [sys.executable, "-c", SCRIPT, "path only" if out is None else str(tmp_path / out)],
        env=full,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    path, hits = res.stdout.split()
    return path, int(hits)


@pytest.mark.slow
def test_second_process_reads_the_cache_and_gets_identical_results(tmp_path) -> None:
    import numpy as np

    path, hits = _run(tmp_path, "a.npy")
    assert Path(path) == tmp_path / "xdg" / "philc" / "jax"
    assert hits == 0 and any(Path(path).iterdir())  # written, although JAX compiled before
    path2, hits2 = _run(tmp_path, "b.npy")
    assert path2 == path and hits2 >= 1
    np.testing.assert_array_equal(np.load(tmp_path / "a.npy"), np.load(tmp_path / "b.npy"))


@pytest.mark.slow
def test_opt_out_and_the_users_own_directory_are_respected(tmp_path) -> None:
    path, _ = _run(tmp_path, "c.npy", PHILC_COMPILATION_CACHE="0")  # a trial compiles: no cache
    assert path == "None" and not (tmp_path / "xdg").exists()
    own = tmp_path / "mine"
    path, _ = _run(tmp_path, None, JAX_COMPILATION_CACHE_DIR=str(own))
    assert Path(path) == own  # (JAX's 1 s threshold applies to the user's own cache)
    path, _ = _run(tmp_path, None, PHILC_COMPILATION_CACHE=str(tmp_path / "named"))
    assert Path(path) == tmp_path / "named"


def test_unwritable_directory_warns_and_runs_without_cache(tmp_path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    script = (
        "import warnings, philc\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        f"    print(philc.enable_compilation_cache({str(blocker / 'jax')!r}))\n"
        "print(any('no compilation cache' in str(x.message) for x in w))\n"
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_COMPILATION", "PHILC_"))}
    res = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["None", "True"]


def test_enabled_before_jax_loads_it_imports_no_jax_and_jax_takes_the_settings(tmp_path) -> None:
    """A sweep's client enables the cache without paying JAX's import: JAX, loaded later,
    reads the directory, philc's 0.05 s threshold and 1 GiB cap from its own variables; a
    user's own threshold is kept."""
    script = (
        "import sys\n"
        "from philc.compile_cache import enable_compilation_cache, active_compilation_cache\n"
        f"path = enable_compilation_cache({str(tmp_path / 'cc')!r})\n"
        "assert 'jax' not in sys.modules\n"
        "assert active_compilation_cache() == path\n"
        "import jax\n"
        "c = jax.config\n"
        "print(c.jax_compilation_cache_dir, c.jax_persistent_cache_min_compile_time_secs, "
        "c.jax_compilation_cache_max_size, active_compilation_cache())\n"
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_", "PHILC_"))}
    for extra, threshold in (
        ({}, "0.05"),
        ({"JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "2"}, "2.0"),
    ):
        res = subprocess.run(
            [sys.executable, "-c", script],
            env={**env, **extra},
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert res.returncode == 0, res.stderr
        directory, secs, cap, active = res.stdout.split()
        assert directory == active == str(tmp_path / "cc")
        assert secs == threshold and cap == str(1 << 30)


def test_a_worker_environment_needs_a_directory() -> None:
    from philc.compile_cache import worker_environment
    from philc.errors import InvalidArgumentError

    for bad in (None, ""):
        with pytest.raises(InvalidArgumentError, match="`cache` must be a directory"):
            worker_environment(bad)
    assert worker_environment("/tmp/x")["JAX_COMPILATION_CACHE_DIR"] == "/tmp/x"

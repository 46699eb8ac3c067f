"""Shared programs kept on disk (philc._program_cache): read back in place of tracing, with the
same results bit for bit; a torn file traced again; nothing kept without a cache."""

import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from philc import _program_cache as pc


def _fn(th: dict, x: jax.Array) -> dict:
    return {"y": jnp.sin(th["a"] * x) + jnp.cumsum(x, axis=0) * th["b"], "n": jnp.sum(x**2)}


TH = {"a": np.array([1.5, 0.5]), "b": np.array(0.25)}


@pytest.fixture
def store(tmp_path, monkeypatch) -> Path:
    folder = tmp_path / "programs"
    monkeypatch.setattr(pc, "program_directory", lambda: folder)
    return folder


def _no_export(monkeypatch) -> None:
    from jax import export

    def refuse(*a, **k):
        raise AssertionError("traced and exported again")

    monkeypatch.setattr(export, "export", refuse)


def test_a_program_is_read_back_instead_of_traced_with_the_same_results(store, monkeypatch):
    x = np.linspace(0.0, 1.0, 2 * 7).reshape(7, 2)
    first = pc.persistent(_fn, "test-key")(TH, x)
    files = list(store.glob("*.jaxexport"))
    assert len(files) == 1
    _no_export(monkeypatch)  # a new process: nothing in memory, the file on disk
    again = pc.persistent(_fn, "test-key")(TH, x)
    assert list(store.glob("*.jaxexport")) == files
    for k in first:
        np.testing.assert_array_equal(np.asarray(first[k]), np.asarray(again[k]))
    # the exported program computes what jax.jit computes (XLA inlines the exported call)
    ref = jax.jit(_fn)(TH, x)
    for k in first:
        np.testing.assert_array_equal(np.asarray(first[k]), np.asarray(ref[k]))


def test_the_key_separates_shapes_names_and_code(store, monkeypatch):
    x = np.ones((5, 2))
    pc.persistent(_fn, "k1")(TH, x)
    pc.persistent(_fn, "k1")(TH, np.ones((6, 2)))  # another shape
    pc.persistent(_fn, "k2")(TH, x)  # another name
    monkeypatch.setattr(pc, "_code_digest", lambda: "edited philc")
    pc.persistent(_fn, "k1")(TH, x)  # another philc
    assert len(list(store.glob("*.jaxexport"))) == 4


def test_a_torn_file_is_traced_again_and_replaced(store):
    x = np.ones((4, 2))
    ref = pc.persistent(_fn, "torn")(TH, x)
    (path,) = store.glob("*.jaxexport")
    path.write_bytes(path.read_bytes()[:50])
    out = pc.persistent(_fn, "torn")(TH, x)
    np.testing.assert_array_equal(np.asarray(out["y"]), np.asarray(ref["y"]))
    assert path.stat().st_size > 50  # written whole again


def test_nothing_is_kept_without_a_cache_or_for_a_program_that_cannot_be_exported(
    store, monkeypatch
):
    def with_callback(th: dict, x: jax.Array) -> jax.Array:
        shape = jax.ShapeDtypeStruct(x.shape, x.dtype)
        return jax.pure_callback(lambda v: np.asarray(v) * 2.0, shape, x) + th["b"]

    x = np.ones((3, 2))
    np.testing.assert_array_equal(
        np.asarray(pc.persistent(with_callback, "cb")(TH, x)), 2.0 * x + 0.25
    )
    assert not list(store.glob("*.jaxexport"))
    monkeypatch.setattr(pc, "program_directory", lambda: None)
    assert float(pc.persistent(_fn, "off")(TH, x)["n"]) == 6.0
    assert not list(store.glob("*.jaxexport"))


def test_the_store_keeps_at_most_max_files(store, monkeypatch):
    monkeypatch.setattr(pc, "MAX_FILES", 2)
    for k in range(4):
        pc.persistent(_fn, f"many-{k}")(TH, np.ones((3, 2)))
    assert len(list(store.glob("*.jaxexport"))) == 2


SCRIPT = """
import sys, numpy as np, philc
from philc import linearize
if sys.argv[2] == "no-export":
    from jax import export
    def refuse(*a, **k):
        raise AssertionError("a program was traced although it is on disk")
    export.export = refuse
philc.enable_compilation_cache()
grid = philc.TimeGrid(1.0, 1e-2)
arm = philc.TwoLinkArm().closed_loop()
u = 0.3 * np.stack([np.sin(grid.t), np.cos(2 * grid.t)], -1)
sim = philc.simulate(arm, grid, u, np.zeros(4))
jac = linearize.step_jacobians(arm, grid, sim.x, u)
g = linearize.vjp(arm, grid, np.zeros(4), u, np.ones_like(u))
np.savez(sys.argv[1], A=jac.A, B1=jac.B1, D=jac.D, g=g)
"""


@pytest.mark.slow
def test_a_new_process_reads_the_arms_programs_and_gets_identical_numbers(tmp_path):
    """Two fresh processes on one cache: the second traces nothing (``export`` refuses) and
    its step Jacobians and model adjoint equal the first's bit for bit; with the cache off
    (``jax.jit``) they are the same numbers too."""

    def run(name: str, mode: str, **env: str) -> dict:
        full = {
            k: v for k, v in os.environ.items() if not k.startswith(("JAX_COMPILATION", "PHILC_"))
        }
        full.update(XDG_CACHE_HOME=str(tmp_path / "xdg"), **env)
        out = tmp_path / f"{name}.npz"
        res = subprocess.run(
            [sys.executable, "-c", SCRIPT, str(out), mode],
            env=full,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert res.returncode == 0, res.stderr
        return dict(np.load(out))

    first = run("a", "trace")
    assert any((tmp_path / "xdg" / "philc" / "jax" / "philc-programs").glob("*.jaxexport"))
    second = run("b", "no-export")
    off = run("c", "trace", PHILC_COMPILATION_CACHE="0")
    for k in first:
        np.testing.assert_array_equal(first[k], second[k])
        np.testing.assert_array_equal(first[k], off[k])

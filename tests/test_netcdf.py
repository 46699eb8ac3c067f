"""The run directory's netCDF files: philc's own writer and reader against xarray's."""

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from philc._netcdf import read_netcdf, write_netcdf
from philc.config import RunSpec
from philc.engine.runner import resume_run, run_spec
from philc.store import RunStore, open_run
from philc.store.records import _file_state, _read_file

CONFIG = """
name = "nc"
[grid]
L = 1.0
dt = 0.01
[cost.tracking]
reference = "rest-to-rest"
[law]
kind = "lbfgs"
gain = 1000.0
[scheduler]
periods = {periods}
"""


def _rewrite_with_xarray(path: Path) -> None:
    """Replace a file by the one xarray's scipy backend writes from its contents (as philc
    before 0.2 wrote every run file)."""
    with xr.open_dataset(path, engine="scipy") as ds:
        ds = ds.load()
    path.unlink()
    ds.to_netcdf(path, engine="scipy")


def test_files_match_xarray_both_ways(tmp_path):
    rng = np.random.default_rng(0)
    u, t = rng.standard_normal((11, 2)), np.linspace(0.0, 1.0, 11)
    sat = np.array([1, 2], dtype=np.int32)
    attrs = {"index": 3, "kind": "probe", "t0": 1.25, "cost": 1e-300, "empty": "", "j": '{"a": 1}'}
    ours, theirs = tmp_path / "ours.nc", tmp_path / "theirs.nc"
    variables = {"u": (("time", "channel"), u), "s": (("channel",), sat), "time": (("time",), t)}
    write_netcdf(ours, variables, attrs)
    xr.Dataset(
        {"u": (("time", "channel"), u), "s": (("channel",), sat)}, coords={"time": t}, attrs=attrs
    ).to_netcdf(theirs, engine="scipy")
    for path in (ours, theirs):
        arrays, got = read_netcdf(path)
        assert got == attrs and sorted(arrays) == ["s", "u"]  # the coordinate is left out
        np.testing.assert_array_equal(arrays["u"], u)
        assert arrays["u"].dtype == np.float64 and arrays["s"].dtype == np.int32
        assert arrays["u"].dtype.isnative
        with xr.open_dataset(path, engine="scipy") as ds:
            np.testing.assert_array_equal(ds["u"].values, u)
            np.testing.assert_array_equal(ds["time"].values, t)
            assert {k: ds.attrs[k] for k in attrs} == attrs


def test_bad_contents_are_refused_by_name(tmp_path):
    path = tmp_path / "x.nc"
    with pytest.raises(ValueError, match="'big'.*int32"):
        write_netcdf(path, {}, {"big": 2**40})
    with pytest.raises(TypeError, match="'obj'.*list"):
        write_netcdf(path, {}, {"obj": [1, 2]})
    with pytest.raises(TypeError, match="'c'.*dtype"):
        write_netcdf(path, {"c": (("n",), np.array([1j]))}, {})
    with pytest.raises(ValueError, match="'i'.*int32"):
        write_netcdf(path, {"i": (("n",), np.array([2**40]))}, {})
    with pytest.raises(ValueError, match="dimension 'n'"):
        write_netcdf(path, {"a": (("n",), np.zeros(2)), "b": (("n",), np.zeros(3))}, {})
    with pytest.raises(ValueError, match="dimension 'k' has length 0"):
        write_netcdf(path, {"a": (("k", "c"), np.zeros((0, 2)))}, {})


def test_a_run_written_by_xarray_reads_and_resumes_identically(tmp_path):
    cfg = tmp_path / "nc.toml"
    cfg.write_text(CONFIG.format(periods=6))
    full = run_spec(RunSpec.from_toml(cfg), tmp_path / "full", progress=False)
    cfg.write_text(CONFIG.format(periods=3))
    run_spec(RunSpec.from_toml(cfg), tmp_path / "old", progress=False)
    store = RunStore(tmp_path / "old")
    for path in [*store.trial_files(), *store.state_files(), tmp_path / "old" / "final_input.nc"]:
        _rewrite_with_xarray(path)
    # the checksums and the law states' digests verify on the files xarray wrote
    for path in store.state_files():
        _file_state(_read_file(path))
    # and the run continues bit for bit
    resumed = resume_run(tmp_path / "old", periods=6, progress=False)
    for a, b in zip(full.records, resumed.records, strict=True):
        np.testing.assert_array_equal(a.u, b.u)
        np.testing.assert_array_equal(a.y, b.y)
    assert open_run(tmp_path / "old").sizes["trial"] == 6


def _scipy_bytes(path: Path, variables: dict, attrs: dict) -> bytes:
    """The file ``scipy.io.netcdf_file`` writes from the same contents (philc's writer before
    0.3, and the layout of xarray's scipy backend)."""
    from scipy.io import netcdf_file

    from philc._netcdf import _attribute

    with netcdf_file(path, "w", version=2) as f:
        for dims, value in variables.values():
            for dim, n in zip(dims, np.shape(value), strict=True):
                if dim not in f.dimensions:
                    f.createDimension(dim, n)
        for key, value in attrs.items():
            setattr(f, key, _attribute(key, value))
        for name, (dims, value) in variables.items():
            arr = np.asarray(value)
            arr = arr.astype(np.int32) if arr.dtype.kind in "iub" else arr.astype(np.float64)
            f.createVariable(name, arr.dtype.char, dims)[...] = arr
    return path.read_bytes()


@pytest.mark.parametrize("case", ["trial", "state", "empty text", "no attributes", "ties"])
def test_the_writer_gives_scipys_bytes(tmp_path, case):
    """philc encodes the file itself; its bytes are scipy's, byte for byte: a run's own trial
    and state files, text with non-ASCII and empty values, int and float attributes, no
    attributes, variables of equal shapes (scipy's order: by shape, largest first, stable)."""
    from philc.store.records import _record_file, _state_file

    rng = np.random.default_rng(3)
    if case in ("trial", "state"):
        cfg = tmp_path / "nc.toml"
        cfg.write_text(CONFIG.format(periods=3))
        h = run_spec(RunSpec.from_toml(cfg), progress=False)
        rec = h.records[-1]
        variables, attrs = (
            _record_file(rec, h.grid) if case == "trial" else _state_file(rec.law_state)
        )
    elif case == "empty text":
        variables = {"u": (("time", "channel"), rng.standard_normal((5, 3)))}
        attrs = {"note": "", "who": "Fujimoto & Satoh — ü", "n": 7, "ok": True, "x": -1.5e-300}
    elif case == "no attributes":
        variables = {"k": (("i",), np.arange(3, dtype=np.int64))}
        attrs = {}
    else:
        variables = {
            name: (("a", "b"), rng.standard_normal((4, 2))) for name in ("p", "q", "r")
        } | {"s": (("c",), rng.standard_normal(9)), "t": (("a",), np.arange(4.0))}
        attrs = {"f": float("nan")}
    write_netcdf(tmp_path / "philc.nc", variables, attrs)
    assert (tmp_path / "philc.nc").read_bytes() == _scipy_bytes(
        tmp_path / "scipy.nc", variables, attrs
    )

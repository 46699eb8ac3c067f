"""References as data: CSV/NPZ/netCDF files and waypoint generators, refused when malformed."""

import numpy as np
import pytest
import xarray as xr

import philc
from philc.config import ConfigError, RunSpec, build
from philc.engine.runner import resume_run, run_spec
from philc.reference_files import waypoint_reference
from philc.references import tracking_reference

BASE = '[grid]\ndt = 0.001\n[cost.tracking]\nreference = "{ref}"\n[scheduler]\nperiods = 2\n'


def _spec(tmp_path, ref, text=None):
    path = tmp_path / "run.toml"
    path.write_text(text or BASE.format(ref=ref))
    return RunSpec.from_toml(path)


def _write_csv(path, t, y, names=("theta1", "theta2")):
    rows = ["t," + ",".join(names)] + [
        ",".join(f"{float(v)!r}" for v in (ti, *yi)) for ti, yi in zip(t, y, strict=True)
    ]
    path.write_text("\n".join(rows) + "\n")


def test_a_reference_file_round_trips_to_the_built_in_one(tmp_path):
    g = philc.TimeGrid(4.0, 1e-3)
    want = tracking_reference(g.t, 4.0, "rest-to-rest")
    _write_csv(tmp_path / "ref.csv", g.t, want)
    np.savez(tmp_path / "ref.npz", t=g.t, y=want)
    xr.Dataset({"y": (("t", "channel"), want)}, coords={"t": g.t, "channel": ["a", "b"]}).to_netcdf(
        tmp_path / "ref.nc", engine="scipy"
    )
    for name in ("ref.csv", "ref.npz", "ref.nc"):
        got = np.asarray(build(_spec(tmp_path, name)).cost.terms[0].reference)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=name)
    # a coarser table is interpolated linearly onto the grid
    coarse = g.t[::10]
    _write_csv(tmp_path / "coarse.csv", coarse, want[::10])
    got = np.asarray(build(_spec(tmp_path, "coarse.csv")).cost.terms[0].reference)
    np.testing.assert_allclose(got[::10], want[::10], rtol=0, atol=1e-15)
    assert np.max(np.abs(got - want)) < 1e-4


@pytest.mark.parametrize(
    "content, match",
    [
        ("", "empty file"),
        ("time,a,b\n0,0,0\n4,0,0\n", "row 1: the header must be"),
        ("t,a,b\n0,0,0\n1,0,0\n1,0,0\n4,0,0\n", r"t = 1.0 \(data row 3\) repeats"),
        ("t,a,b\n0,0,0\n2,0,0\n1,0,0\n4,0,0\n", r"t = 1.0 \(data row 3\) goes back from t = 2.0"),
        ("t,a,b\n0,0,0\n3,0,0\n", r"cover \[0, 3\] but must cover the period \[0, 4\]"),
        ("t,a,b\n0,0,0\n4,nan,0\n", "row 3, column 'a': not finite"),
        ("t,a,b\n0,0,x\n4,0,0\n", "row 2, column 'b': not a number: 'x'"),
        ("t,a,b,c\n0,0,0,0\n4,0,0,0\n", "3 value columns, but the plant has 2 outputs"),
        ("t,a,b\n0,0,0\n4,0\n", "row 3: 2 columns, but the header has 3"),
    ],
)
def test_malformed_reference_files_are_refused_before_anything_runs(tmp_path, content, match):
    (tmp_path / "bad.csv").write_text(content)
    with pytest.raises(ConfigError, match=match) as info:
        _spec(tmp_path, "bad.csv")
    assert "bad.csv" in str(info.value) and "[cost.tracking] reference" in str(info.value)


def test_a_missing_reference_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match="no such reference file"):
        _spec(tmp_path, "nowhere.csv")


def test_an_edited_reference_file_stops_resume(tmp_path):
    g = philc.TimeGrid(4.0, 1e-3)
    _write_csv(
        tmp_path / "ref.csv", g.t[::100], tracking_reference(g.t[::100], 4.0, "rest-to-rest")
    )
    out = tmp_path / "run"
    run_spec(_spec(tmp_path, "ref.csv"), out, progress=False)
    _write_csv(
        tmp_path / "ref.csv", g.t[::100], 0.5 * tracking_reference(g.t[::100], 4.0, "rest-to-rest")
    )
    with pytest.raises(ConfigError, match="changed since"):
        resume_run(out, periods=4, progress=False)


def test_waypoints_are_rest_to_rest_for_any_number_of_joints(tmp_path):
    t = np.linspace(0.0, 4.0, 4001)
    times, values = [0.5, 2.0, 3.5], [[0.0, 0.0, 0.0], [1.0, -0.5, 0.2], [0.0, 0.0, 0.0]]
    for shape in ("minimum-jerk", "cosine"):
        y = waypoint_reference(t, times, values, shape)
        for ti, vi in zip(times, values, strict=True):
            k = int(round(ti * 1000))
            np.testing.assert_allclose(y[k], vi, atol=1e-12)
            v = (y[k + 1] - y[k - 1]) / 2e-3
            assert np.max(np.abs(v)) < 1e-2, (shape, ti, v)  # at rest at each waypoint
        assert np.all(y[t < 0.5] == 0.0) and np.all(y[t > 3.5] == 0.0)
    text = (
        '[plant]\nmodel = "mass-spring-damper"\nmasses = [1.0, 1.0, 1.0]\nstiffnesses = [4.0, 4.0, 4.0]\n'
        "dampings = [0.5, 0.5, 0.5]\n[feedback]\nKP = [1.0, 1.0, 1.0]\nKD = [1.0, 1.0, 1.0]\n"
        "[grid]\ndt = 0.01\n[cost.tracking.waypoints]\ntimes = [0.5, 2.0, 3.5]\n"
        "values = [[0.0, 0.0, 0.0], [1.0, -0.5, 0.2], [0.0, 0.0, 0.0]]\n[law]\ngain = 2.0\n"
        "[scheduler]\nperiods = 6\n"
    )
    spec = _spec(tmp_path, None, text)
    assert spec.term("tracking")["waypoints"]["shape"] == "minimum-jerk"
    h = run_spec(spec, progress=False)
    assert np.all(np.diff(h.nominal_costs) < 0), h.nominal_costs
    with pytest.raises(ConfigError, match="one of `reference` or `waypoints`"):
        _spec(
            tmp_path,
            None,
            text.replace(
                "[cost.tracking.waypoints]",
                "[cost.tracking]\nreference = { t = [0.0, 4.0], values = [[0, 0, 0], [0, 0, 0]] }\n"
                "[cost.tracking.waypoints]",
            ),
        )
    with pytest.raises(ConfigError, match="must have 3 entries"):
        _spec(tmp_path, None, text.replace("[1.0, -0.5, 0.2]", "[1.0, -0.5]"))

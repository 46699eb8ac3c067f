"""A user's robot: rest points, Step 0, stops, joint limits, the integrator check, the automatic
first step, and learning with one configuration on arms other than the paper's."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import philc
from philc.config import ConfigError, RunSpec, build
from philc.engine.runner import run_spec
from philc.errors import DivergenceError, PhilcWarning, RestNotReachedError

ROBOTS = Path(__file__).parents[1] / "examples" / "robots"


def _pendulum(**over: object) -> dict:
    cfg = {
        "plant": {
            "model": "planar-arm",
            "lengths": [1.0],
            "masses": [1.0],
            "inertias": [0.1],
            "gravity": 9.81,
        },
        "feedback": {"KP": [10.0], "KD": [3.0]},
        "grid": {"L": 1.0, "dt": 0.005},
        "cost": {
            "tracking": {
                "waypoints": {
                    "times": [0.0, 0.5, 1.0],
                    "values": [[0.0], [0.3], [0.0]],
                    "relative": True,
                }
            }
        },
        "law": {"kind": "lbfgs"},
        "scheduler": {"periods": 4, "max_wait": 2.0},
    }
    for key, value in over.items():
        table, _, name = key.partition(".")
        cfg.setdefault(table, {})[name] = value
    return cfg


def test_rest_point_is_the_gravity_equilibrium_and_the_reference_starts_there() -> None:
    setup = build(RunSpec.from_dict(_pendulum()))
    q = setup.rest_point[0]
    assert abs(10.0 * q + 9.81 * 0.5 * np.cos(q)) < 1e-12  # KP q + m g c cos q = 0
    ref = setup.cost.terms[0].reference
    assert ref[0, 0] == pytest.approx(q, abs=1e-15) and ref[-1, 0] == pytest.approx(q, abs=1e-15)
    assert ref[len(ref) // 2, 0] == pytest.approx(q + 0.3, abs=1e-12)


def test_rest_point_given_by_the_user_that_is_not_the_equilibrium_stops_with_advice() -> None:
    # the old behaviour (ball around x0 = 0) under gravity: every wait runs to max_wait
    cfg = _pendulum(**{"scheduler.rest_point": [0.0, 0.0], "plant.x0": [0.0, 0.0]})
    with pytest.warns(PhilcWarning, match="not an equilibrium.*rests at x\\* = \\[-0.44"):
        with pytest.raises(
            RestNotReachedError, match="last 3 periods.*gravity_compensation"
        ) as info:
            run_spec(cfg, progress=False)
    assert "x* = [0.0, 0.0]" in str(info.value)


def test_step_zero_stops_when_the_plant_cannot_reach_the_rest_point() -> None:
    cfg = _pendulum(**{"scheduler.rest_point": [0.0, 0.0], "plant.x0": [-0.44, 0.0]})
    with pytest.warns(PhilcWarning, match="not an equilibrium"):
        with pytest.raises(RestNotReachedError, match="Step 0: the plant starts 0.44"):
            run_spec(cfg, progress=False)


def test_step_zero_waits_for_a_plant_that_starts_away_from_rest() -> None:
    cfg = _pendulum(**{"plant.x0": [0.2, 0.0]})
    h = run_spec(cfg, periods=2, progress=False)
    setup = build(RunSpec.from_dict(cfg))
    first = h.records[0]
    assert first.t0 > 0  # the Step 0 wait happened before the first trial
    assert np.linalg.norm(first.x_start - setup.rest_point) <= 0.05


def test_unreached_waits_stop_the_run_after_k_in_a_row() -> None:
    # b below what the loop reaches in max_wait = 0.05 s: every wait ends at max_wait
    cfg = _pendulum(**{"scheduler.b": 1e-3, "scheduler.max_wait": 0.05, "scheduler.periods": 10})
    with pytest.raises(RestNotReachedError, match="last 3 periods") as info:
        run_spec(cfg, progress=False)
    reached = [r.reached for r in info.value.history.records]
    assert len(reached) < 10 and reached[-3:] == [False] * 3
    cfg["scheduler"]["stop_unreached"] = 0
    h = run_spec(cfg, periods=5, progress=False)
    assert len(h) == 5 and sum(not r.reached for r in h.records) >= 4


def test_rising_cost_stops_the_run() -> None:
    # a gain far above the stability bound of the plain law: the cost grows every update
    cfg = _pendulum(
        **{"law.kind": "variational-symmetry", "law.gain": 400.0, "scheduler.periods": 40}
    )
    with pytest.raises(DivergenceError, match="exceed 10 × the best") as info:
        run_spec(cfg, progress=False)
    costs = info.value.history.nominal_costs
    assert np.all(costs[-3:] > 10 * costs.min())


def test_too_large_a_step_is_refused_before_any_trial() -> None:
    cfg = {
        "plant": {
            "model": "planar-arm",
            "lengths": [0.5, 0.4, 0.3],
            "masses": [2.0, 1.5, 1.0],
            "inertias": [0.04, 0.02, 0.01],
        },
        "feedback": {"KP": [60.0, 40.0, 20.0], "KD": [8.0, 5.0, 2.0]},
        "grid": {"L": 1.0, "dt": 0.01},
        "cost": {
            "tracking": {"waypoints": {"times": [0.0, 1.0], "values": [[0, 0, 0], [0, 0, 0]]}}
        },
    }
    with pytest.raises(ConfigError, match=r"dt = 0.01 s is too large.*dt ≤ 0.00"):
        run_spec(cfg, progress=False)


def test_joint_limits_near_the_rest_point_or_reference_warn() -> None:
    cfg = _pendulum(**{"plant.limits": [[-1.5, 1.0]]})  # rest point q* = -0.44
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_spec(cfg, periods=1, progress=False)
    assert not [w for w in caught if issubclass(w.category, PhilcWarning)]
    cfg = _pendulum(**{"plant.limits": [[-1.5, -0.2]]})  # the reference reaches q* + 0.3
    with pytest.warns(PhilcWarning, match="reference takes joint 'q1'"):
        run_spec(cfg, periods=1, progress=False)


def test_mujoco_joint_limits_come_from_the_model() -> None:
    pytest.importorskip("gymnasium")
    spec = RunSpec.from_toml(ROBOTS / "pusher.toml")
    limits = build(spec).joint_limits
    assert limits.shape == (7, 2) and limits[3, 1] == 0.0  # the elbow's range ends at 0
    from philc.config.preflight import preflight

    with pytest.warns(PhilcWarning, match="rest point puts joint 'r_elbow_flex_joint' at 0"):
        preflight(build(spec.with_({"feedback.setpoint": None})))


def test_automatic_first_step_is_the_exact_step_for_a_static_gain() -> None:
    # y = k u (no dynamics): kappa = k^2, so K0 = 1/k^2 and the first candidate is the optimum
    k = 3.0
    grid = philc.TimeGrid(1.0, 0.01)
    ref = np.sin(2 * np.pi * grid.t)[:, None]
    cost = philc.Cost(philc.Tracking(ref))
    law = philc.laws.LBFGSLaw(cost, grid)
    state = law.init(grid.zeros(1))
    for _ in range(3):  # nominal, probe, candidate
        req = law.request(state)
        trial = philc.Trial(0.0, grid.t, req.u, k * req.u, None)
        state, outcome = law.update(state, trial)
        if outcome.kind == "probe":
            assert outcome.info["k0"] == pytest.approx(1 / k**2, rel=1e-12)
    assert outcome.kind == "nominal" and outcome.updated
    np.testing.assert_allclose(state.u, ref / k, atol=1e-12)


@pytest.mark.parametrize("name, periods", [("three_link_uncompensated", 30), ("reacher", 30)])
def test_one_configuration_learns_on_other_robots(name: str, periods: int) -> None:
    """The shipped robot configurations (lbfgs without a gain, with the tail), shortened:
    1000x within 30 periods (measured: periods 14 and 11), accepted costs never rise."""
    if name == "reacher":
        pytest.importorskip("gymnasium")
    h = run_spec(ROBOTS / f"{name}.toml", periods=periods, progress=False)
    c = h.nominal_costs
    assert c[0] / c[-1] >= 1000
    assert np.all(np.diff(c) <= 0)
    assert all(r.saturated is None or not np.any(r.saturated) for r in h.records)
    assert h.delta_t[-1] <= 0.05

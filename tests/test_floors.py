"""What limits a run: the floors estimated from its own trials, and the one that binds."""

import json

import numpy as np
import pytest

import philc
from philc.laws import LBFGSLaw
from philc.schedulers.floors import FACTOR, binding_floor, floors

GRID = philc.TimeGrid(L=2.0, dt=0.01)
COST = philc.Cost(philc.Tracking(0.25 * np.sin(np.pi * GRID.t / 2.0)[:, None] ** 2))


def _spring(b, periods=40):
    plant = philc.SimulatedPlant(philc.mass_spring_damper(1.0, 4.0, 3.0), GRID)
    return philc.run_repetitive(plant, LBFGSLaw(COST, GRID), COST, periods, b=b)


def test_the_start_state_ball_is_measured_from_repeats_and_binds_when_reached():
    """L-BFGS restarts measure the accepted input again: from a ball b = 0.01 the two costs
    differ by 73 % (one repeat), a floor of 1.8e-5 that the learned 2.5e-5 is within 3x of, so
    it binds and the sentence names b; a noise-free simulation reports no sensor noise."""
    h = _spring(0.01)
    found = {f.name: f for f in floors(h, 0.01)}
    assert "sensor noise" not in found
    ball = found["the start-state ball b = 0.01"]
    pairs = [
        (a.cost, c.cost)
        for a, c in zip(h.nominal, h.nominal[1:], strict=False)
        if np.array_equal(a.u, c.u)
    ]
    # less what the noise explains: nothing measurable in a noise-free simulation
    assert pairs and ball.value == pytest.approx(
        np.median([abs(a - c) for a, c in pairs]), rel=1e-9
    )
    bound = binding_floor(h, 0.01)
    assert bound == ball and h.learned.cost <= FACTOR * ball.value
    assert bound.sentence().startswith("limited by the start-state ball b = 0.01: the same input")


def test_stop_at_floor_ends_the_run_at_the_start_state_ball():
    """stop_at_floor = 3 ends the b = 0.01 run of the test above once its last 3 accepted
    costs are within 3x of the start-state ball's floor (period 27 of 40), and `stopped`
    names the floor. Stopping there gives up at most the rule's factor 3 against the full
    run's end, since below the floor no measurement can tell an update from the start's
    draw (measured 3.4e-5 against 2.5e-5, 1.34x)."""
    plant = philc.SimulatedPlant(philc.mass_spring_damper(1.0, 4.0, 3.0), GRID)
    h = philc.run_repetitive(plant, LBFGSLaw(COST, GRID), COST, 40, b=0.01, stop_at_floor=3.0)
    assert h.stopped is not None and "floor of the start-state ball reached" in h.stopped
    assert len(h) < 40
    ball = next(f for f in floors(h) if f.name.startswith("the start-state ball"))
    assert all(c <= 3.0 * ball.value for c in h.nominal_costs[-3:])
    assert h.learned.cost <= 3.0 * _spring(0.01).learned.cost


def test_no_floor_binds_while_the_cost_is_far_above_them():
    h = _spring(0.1, periods=12)
    assert all(f.value is None or h.learned.cost > FACTOR * f.value for f in floors(h, 0.1))
    assert binding_floor(h, 0.1) is None


def test_sensor_noise_binds_on_a_noisy_rig(tmp_path):
    """The shipped noisy rig (σ ≈ 1–1.6 mrad): after 60 periods the learned cost is within 3x
    of the noise floor, and summary.json, report.md and `philc status` say so in one line."""
    from philc.engine.runner import run_spec
    from philc.experiments.examples import examples_directory
    from philc.experiments.status import status_text

    run = tmp_path / "run"
    h = run_spec(
        examples_directory() / "noisy_rig.toml",
        run,
        periods=60,
        progress=False,
        report=True,
        figures=False,
        gifs=False,
    )
    bound = binding_floor(h)
    assert bound is not None and bound.name == "sensor noise"
    summary = json.loads((run / "summary.json").read_text())
    assert summary["binding_floor"]["name"] == "sensor noise"
    assert "limited by sensor noise" in (run / "report.md").read_text()
    assert "limited by sensor noise: σ = " in status_text(run)
    from philc.watch.feed import RunFeed
    from philc.watch.pages import _header

    assert "limited by sensor noise: σ = " in _header(RunFeed(run))  # philc watch's header


def test_actuator_limits_are_a_condition_named_with_their_samples():
    xml = (
        philc.plants.paper_arm_mjcf()
        .read_text()
        .replace('ctrlrange="-200 200"', 'ctrlrange="-2 2"')
    )
    grid = philc.TimeGrid(1.0, 1e-3)
    arm = philc.TwoLinkArm()
    plant = philc.plants.MujocoPlant(
        xml, grid, ["tau1", "tau2"], ["theta1", "theta2"], arm.KP, arm.KD
    )
    cost = philc.Cost(philc.Tracking(np.tile([0.5, -0.5], (grid.n_nodes, 1))))
    h = philc.run_repetitive(plant, LBFGSLaw(cost, grid), cost, 12, b=0.05, max_wait=5.0)
    limits = [f for f in floors(h) if f.name == "actuator limits"]
    assert limits and limits[0].value is None and "clipped at the actuators" in limits[0].detail
    # whether the steps point into the limits: each accepted input's first measurement clipped
    # more samples than the one before (0, 2200, 2807 by period 10; 2647 at period 12)
    firsts = {}
    for r in h.nominal:
        firsts.setdefault(r.iteration, int(np.sum(r.saturated)))
    counts = list(firsts.values())
    growing = philc.History(grid, records=[r for r in h.records if r.iteration <= 2])
    detail = next(f.detail for f in floors(growing) if f.name == "actuator limits")
    assert counts[0] < counts[1] < counts[2] and counts[3] < counts[2], counts
    assert "the last 2 updates each clipped more than the input before" in detail, detail
    assert "point into the limits" not in limits[0].detail  # the last step clipped less

import json

import numpy as np
import pytest

import philc
from philc.errors import DivergenceError, InvalidArgumentError, SimulationError
from philc.experiments import optimal_problem, tracking_problem


@pytest.fixture(scope="module")
def tracking_history():
    return tracking_problem().run(200)


@pytest.fixture(scope="module")
def optimal_history():
    return optimal_problem().run(100)


def test_tracking_law_9_repetitive_200_periods(tracking_history):
    h = tracking_history
    c = h.nominal_costs
    assert len(h) == 200 and c.size == 100
    assert c[0] == pytest.approx(1.35, abs=0.01)
    assert np.all(np.diff(c) < 0), "the nominal cost must decrease at every update"
    assert c[-1] <= 5e-5


def test_repetitive_timing_is_consistent(tracking_history):
    """t0(i+1) = t0(i) + L + dt(i), and each trial starts where the last wait ended."""
    h = tracking_history
    L = h.grid.L
    t0 = np.array([r.t0 for r in h.records])
    np.testing.assert_allclose(np.diff(t0), L + h.delta_t[:-1], rtol=0, atol=1e-9)
    assert h.records[0].t0 == 0.0 and h.records[0].delta_t >= 0
    for r in h.records[1:]:
        assert np.linalg.norm(r.x_start) <= 0.05 + 1e-12  # started inside the b-ball
    # continuous reading of theta2_d does not end at rest: the arm needs a long settling wait
    assert np.median(h.delta_t[-20:]) > 1.0


def test_optimal_control_law_12_repetitive_100_periods(optimal_history):
    h = optimal_history
    c = h.nominal_costs
    assert np.all(np.diff(c) < 0)
    assert c[-1] <= 0.30
    y = h.nominal[-1].y
    assert np.max(np.abs(y - y[::-1])) <= 0.02  # time-symmetric
    g = h.grid
    mid = np.abs(g.t - g.L / 2) <= 0.1
    # passes the via-point: both joints within 0.03 rad at one instant of its window
    assert np.min(np.max(np.abs(y[mid] - [1.0, 1.0]), axis=1)) <= 0.03


def test_ilc_resets_every_trial():
    p = tracking_problem(dt=1e-2).with_(scheduler="ilc")
    h = p.run(6)
    for r in h.records:
        np.testing.assert_array_equal(r.x_start, np.zeros(4))
        assert r.delta_t == 0.0 and r.t0 == 0.0
    assert np.all(np.diff(h.nominal_costs) < 0)


def test_gain_above_stability_limit_is_detected():
    p = tracking_problem(dt=1e-2, gain=5000.0)
    with pytest.raises((DivergenceError, SimulationError)) as info:
        p.run(60)
    err = info.value
    assert err.trial is not None and err.history is not None
    assert len(err.history) == err.trial - (0 if isinstance(err, DivergenceError) else 1)
    assert "period" in str(err)


def test_non_finite_state_reports_trial_and_time_and_keeps_history():
    sys_ = philc.PortHamiltonianSystem(
        lambda x, u: -0.25 * x[0] ** 4 + 0.5 * x[1] ** 2 - x[0] * u[0],
        np.array([[0.0, 1.0], [-1.0, 0.0]]),
        np.zeros((2, 2)),
        2,
        1,
    )
    g = philc.TimeGrid(1.0, 1e-3)
    plant = philc.SimulatedPlant(sys_, g)
    cost = philc.Cost(philc.Tracking(g.zeros(1)))

    class Growing(philc.Law):  # u = 0, 0.5, 100: q'' = q^3 + u blows up in the third trial
        def request(self, state):
            level = [0.0, 0.5, 100.0, 0.0, 0.0][state.trials]
            return philc.Request(np.full((g.n_nodes, 1), level), "nominal")

        def update(self, state, trial):
            return self.advance(state, philc.Outcome("nominal"))

    with pytest.raises(
        SimulationError, match=r"period 3 \(nominal trial.*non-finite at t = "
    ) as info:
        philc.run_ilc(plant, Growing(cost, g), cost, 5, divergence_factor=1e300)
    assert info.value.trial == 3 and len(info.value.history) == 2 and info.value.time > 0


def test_scheduler_arguments_are_checked():
    p = tracking_problem(dt=1e-2)
    plant, law = p.plant(), p.law()
    with pytest.raises(InvalidArgumentError, match="`b` must be positive"):
        philc.run_repetitive(plant, law, p.cost, 2, b=0.0)
    with pytest.raises(InvalidArgumentError, match="`max_wait` must be positive"):
        philc.run_repetitive(plant, law, p.cost, 2, b=0.1, max_wait=-1.0)
    with pytest.raises(InvalidArgumentError, match="`periods` must be a positive integer"):
        philc.run_repetitive(plant, law, p.cost, 0, b=0.1)
    with pytest.raises(InvalidArgumentError, match="`plant` must implement"):
        philc.run_repetitive(object(), law, p.cost, 2, b=0.1)
    with pytest.raises(InvalidArgumentError, match=r"\[scheduler\] b: must be positive"):
        tracking_problem(b=-1.0)


def test_on_record_sees_every_period_in_order():
    p = tracking_problem(dt=1e-2)
    seen = []
    h = p.run(4, on_record=seen.append)
    assert [r.index for r in seen] == [1, 2, 3, 4] and seen == h.records
    assert h.final_input is not None and h.final_input.shape == (p.grid.n_nodes, 2)


def test_an_error_that_is_not_a_simulation_error_keeps_the_periods():
    """A gain schedule returning NaN at update 1 (the second update): the exception carries the
    completed periods and says where the run stopped."""
    p = tracking_problem(dt=1e-2)
    law = philc.VariationalSymmetryLaw(p.cost, p.grid, lambda i: float("nan") if i == 1 else 120.0)
    with pytest.raises(InvalidArgumentError, match=r"`gain\(1\)`") as info:
        philc.run_repetitive(p.plant(), law, p.cost, 10, p.b)
    err = info.value
    assert len(err.history) == 3 and err.history.final_state.iteration == 1
    assert any("stopped in period 4" in n for n in err.__notes__)


def _spec(**changes):
    from philc.experiments.reproduce import paper_spec

    return paper_spec("tracking").with_({"grid.dt": 0.01, **changes})


def test_after_an_error_every_completed_period_is_on_disk(tmp_path):
    """The refusal table's row: a diverging run and a Ctrl-C leave every completed period in
    the run directory, the exception carries them (.history) and names where it stopped."""
    from philc.engine.runner import run_spec
    from philc.store import RunStore, open_run

    out = tmp_path / "diverged"
    with pytest.raises((DivergenceError, SimulationError)) as info:
        run_spec(_spec(**{"law.gain": 5000.0, "scheduler.periods": 60}), out, progress=False)
    err = info.value
    kept = len(err.history)
    assert kept >= 2 and len(RunStore(out).trial_files()) == kept
    assert f"period {err.trial}" in str(err)
    ds = open_run(out)
    np.testing.assert_array_equal(ds["cost"].values, [r.cost for r in err.history.records])
    np.testing.assert_array_equal(ds["t0"].values, [r.t0 for r in err.history.records])
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "failed" and meta["completed_periods"] == kept

    def interrupt(record):  # Ctrl-C once period 3 is stored
        if record.index == 3:
            raise KeyboardInterrupt

    out = tmp_path / "interrupted"
    with pytest.raises(KeyboardInterrupt) as info:
        run_spec(_spec(**{"scheduler.periods": 10}), out, progress=False, on_record=interrupt)
    assert len(info.value.history) == 3 and len(RunStore(out).trial_files()) == 3
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "interrupted" and meta["completed_periods"] == 3


def test_a_stalled_wait_widens_the_ball_to_b_stalled_for_the_rest_of_the_run():
    """b = 1e-9 is out of reach of a 0.2 s wait on the spring: without b_stalled the run stops
    after 3 such waits; with b_stalled = 1 (always reached) the first wait that ends at
    max_wait is the only one, the run completes with a warning, and a run continued from its
    first 3 periods gives the same 6 records (a resumed run widens as it had)."""
    grid = philc.TimeGrid(L=2.0, dt=0.01)
    cost = philc.Cost(philc.Tracking(0.25 * np.sin(np.pi * grid.t / 2.0)[:, None] ** 2))

    def run(periods, **kw):
        plant = philc.SimulatedPlant(philc.mass_spring_damper(1.0, 4.0, 3.0), grid)
        law = philc.VariationalSymmetryLaw(cost, grid, 20.0)
        return philc.run_repetitive(plant, law, cost, periods, b=1e-9, max_wait=0.2, **kw), plant

    with pytest.raises(philc.errors.RestNotReachedError):
        run(6)
    with pytest.warns(philc.errors.PhilcWarning, match="the ball is b_stalled = 1 from now on"):
        whole, _ = run(6, b_stalled=1.0)
    # the first period's zero input leaves the spring at rest; the probe's wait is the stall
    assert [r.reached for r in whole.records] == [True, False, True, True, True, True]
    with pytest.warns(philc.errors.PhilcWarning):
        first, plant = run(3, b_stalled=1.0)
    law = philc.VariationalSymmetryLaw(cost, grid, 20.0)
    rest = philc.run_repetitive(
        plant, law, cost, 3, b=1e-9, max_wait=0.2, b_stalled=1.0, history=first,
        state=first.final_state,
    )  # fmt: skip
    assert [r.cost for r in rest.records] == [r.cost for r in whole.records]
    assert [r.delta_t for r in rest.records] == [r.delta_t for r in whole.records]
    with pytest.raises(philc.errors.InvalidArgumentError, match="larger than b"):
        philc.Repetitive(b=0.1, b_stalled=0.05)

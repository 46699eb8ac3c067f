"""The observation tail and the accelerated laws: Δt(i) -> 0 on the rest-to-rest reference."""

import numpy as np
import pytest

import philc
from philc.experiments import optimal_problem, tracking_problem, tracking_reference
from philc.laws import LBFGSLaw
from philc.optimum_casadi import solve_optimum_casadi
from philc.tail import ObservationTail, extend

TAIL = ObservationTail(duration=2.0, weight=1.0)


def _first_settled(history, level=0.05):
    """First period from which every nominal period's Δt is <= level (None if never)."""
    nom = history.nominal
    dts = np.array([r.delta_t for r in nom])
    for k, r in enumerate(nom):
        if np.all(dts[k:] <= level):
            return r.index
    return None


def _tailed(problem):
    ext, cost, support = extend(problem.cost, problem.grid, TAIL)
    return ext, cost, support, philc.SimulatedPlant(problem.arm.closed_loop(), ext)


@pytest.fixture(scope="module")
def r2r():
    return tracking_problem(variant="rest-to-rest")


@pytest.fixture(scope="module")
def lbfgs_r2r(r2r):
    ext, cost, support, plant = _tailed(r2r)
    law = LBFGSLaw(cost, ext, 120.0, eps=1.0, support=support)
    return law, philc.run_repetitive(plant, law, cost, 200, 0.05)


def test_extended_adjoint_identity_along_a_converged_trajectory(r2r):
    """Experiment adjoint on [0, L + T] (reversal over the extended window) against the model."""
    ext, cost, support, _ = _tailed(r2r)
    g = r2r.grid
    yd = tracking_reference(g.t, g.L, "rest-to-rest")
    qd = np.gradient(yd, g.dt, axis=0, edge_order=2)
    u = np.zeros((ext.n_nodes, 2))
    u[:support] = r2r.arm.inverse_dynamics(yd, qd, np.gradient(qd, g.dt, axis=0, edge_order=2))
    sys_ = r2r.arm.closed_loop()
    y = philc.simulate(sys_, ext, u, np.zeros(4)).y
    w = cost.grad_y(ext, u, y)
    w = w + 0.1 * np.abs(w).max() * np.sin(np.pi * ext.t / ext.L)[:, None]
    model = philc.model_adjoint(sys_, ext, np.zeros(4), u, w)
    meas = philc.experiment_adjoint(
        lambda uu: philc.simulate(sys_, ext, uu, np.zeros(4)).y, u, w, eps=1e-4, y=y
    )
    cos = np.sum(meas * model) / (np.linalg.norm(meas) * np.linalg.norm(model))
    assert cos >= 0.98, cos


@pytest.fixture(scope="module")
def paper_law_runs(r2r):
    """The paper's law on the rest-to-rest reference, 200 periods, with the tail and without."""
    ext, cost, support, plant = _tailed(r2r)
    law = philc.VariationalSymmetryLaw(cost, ext, 120.0, eps=1.0, support=support)
    tailed = philc.run_repetitive(plant, law, cost, 200, 0.05)
    law = philc.VariationalSymmetryLaw(r2r.cost, r2r.grid, 120.0, eps=1.0)
    plant = philc.SimulatedPlant(r2r.arm.closed_loop(), r2r.grid)
    return tailed, philc.run_repetitive(plant, law, r2r.cost, 200, 0.05), support


def test_paper_law_with_tail_is_monotone_and_dt_goes_to_zero(paper_law_runs):
    """Theorem 3 with the tail: Δt(i) -> 0 once the learned trajectory ends at rest. The wait is
    exactly 0 over at least the second half of the run (measured: from period 43 on; the
    figures are `benchmarks/bench_learning.py`'s), every update lowers the cost, and the cost
    falls by more than 1e4 (measured 1.3e5)."""
    h, _, support = paper_law_runs
    assert np.all(np.diff(h.nominal_costs) < 0)  # strictly, at every update
    dts = np.array([r.delta_t for r in h.nominal])
    assert np.all(dts[len(dts) // 2 :] == 0), dts
    assert h.final_cost <= 1e-4 * h.nominal_costs[0]
    assert np.all(h.final_input[support:] == 0)  # the input stays zero on the tail


def test_paper_law_without_tail_never_learns_to_stop(paper_law_runs):
    """The row the tail is measured against: without it the period ends in motion and the wait
    stays at the arm's free settling time (measured 2.27 s over the last 10 of 200 periods):
    it does not shrink, at least 1 s in every one of the last 10 nominal periods and within 10 %
    of its value 100 periods earlier."""
    _, h, _ = paper_law_runs
    dts = np.array([r.delta_t for r in h.nominal])
    assert np.all(dts[-10:] >= 1.0), dts[-10:]
    assert np.median(dts[-10:]) >= 0.9 * np.median(dts[-60:-50]), dts


def test_lbfgs_with_tail_meets_the_targets(lbfgs_r2r):
    law, h = lbfgs_r2r
    assert h.monotone  # accepted costs never increase
    assert h.final_cost <= 1e-6  # measured 1.4e-7 (v0.2: 7.8e-8)
    settled = _first_settled(h)
    assert settled is not None and settled <= 40, settled  # measured 17
    assert "rejected" in h.kinds and len(h) == 200


def test_freeze_repeats_with_period_exactly_L(r2r, lbfgs_r2r):
    law, h = lbfgs_r2r
    plant = philc.SimulatedPlant(r2r.arm.closed_loop(), r2r.grid, x0=h.records[-1].x_after)
    frozen = philc.run_frozen(plant, h.final_input, r2r.cost, 5, 0.05)
    assert np.all(frozen.delta_t == 0.0)
    np.testing.assert_allclose(
        np.diff([r.t0 for r in frozen.records]), r2r.grid.L, rtol=0, atol=1e-12
    )
    assert frozen.final_cost <= 1e-6 and frozen.kinds == ["nominal"] * 5


def test_lbfgs_with_tail_on_optimal_control():
    p = optimal_problem()
    _, _, optimum = solve_optimum_casadi(p.arm, p.grid, p.cost)
    ext, cost, support, plant = _tailed(p)
    law = LBFGSLaw(cost, ext, 2.0, eps=0.1, support=support)
    h = philc.run_repetitive(plant, law, cost, 100, 0.02)
    ratio = {r.index: (r.cost - r.parts["tail"]) / optimum for r in h.nominal}
    assert min(v for k, v in ratio.items() if k <= 30) <= 1.01  # measured 1.0029 by period 30
    assert ratio[max(ratio)] <= 1.002  # measured 1.00092 at period 100 (v0.2: 1.00087)
    assert _rises_only_at_remeasures(h)
    # measured 20 (bench_learning.py); v0.2's halving on a stale reference spent 28: the bound
    # keeps below that with room for accept/reject decisions that rounding may tip
    assert h.kinds.count("rejected") <= 24


def _rises_only_at_remeasures(h):
    """Accepted costs fall, except at a restart's new measurement of the same input from another
    start state of the b-ball (the repetitive scheme's own variation), and, after one, by less
    than the tolerance that the spread of such repeated measurements gives (no noise here)."""
    nominal = h.nominal
    restarted = False
    for a, b in zip(nominal, nominal[1:], strict=False):
        remeasure = b.requested == "nominal" and not b.updated
        restarted |= remeasure
        if b.cost > a.cost and not remeasure:
            if not (restarted and b.cost - a.cost <= b.info.get("tolerance", 0.0)):
                return False
    return True


@pytest.mark.parametrize("K0", [12.0, 1200.0])
def test_lbfgs_with_tail_needs_no_stability_bound(r2r, K0):
    """K0 a tenth and ten times the paper's K = 120 (measured 1.5e-7 and 1.4e-7; settled by 17, 16;
    5 % and 8.5 % of the trials rejected). Accepted costs only fall, except where a restart
    measures the accepted input again from another start state."""
    ext, cost, support, plant = _tailed(r2r)
    law = LBFGSLaw(cost, ext, K0, eps=1.0, support=support)
    h = philc.run_repetitive(plant, law, cost, 200, 0.05)
    assert h.final_cost <= 1e-6
    assert (_first_settled(h) or 999) <= 40
    assert np.mean([k == "rejected" for k in h.kinds]) <= 0.10
    assert _rises_only_at_remeasures(h)

"""The optimum with the true model: two independent solvers and, for tracking, inverse dynamics."""

import numpy as np
import pytest

import philc
from philc.experiments import optimal_problem, tracking_problem, tracking_reference
from philc.optimum import solve_optimum
from philc.optimum_casadi import solve_optimum_casadi


@pytest.fixture(scope="module")
def optimal_optimum():
    p = optimal_problem()
    return p, solve_optimum(p.arm.closed_loop(), p.grid, p.cost)


def test_lbfgs_and_ipopt_agree_on_optimal_control(optimal_optimum):
    """Same discretised problem, two solvers (and two implementations of the arm): 1e-9 relative."""
    p, lbfgs = optimal_optimum
    u, y, value = solve_optimum_casadi(p.arm, p.grid, p.cost)
    assert value == pytest.approx(lbfgs.cost.total, rel=1e-9)
    # the CasADi input, simulated by philc's JAX model, gives the same cost
    y_jax = philc.simulate(p.arm.closed_loop(), p.grid, u, np.zeros(4)).y
    assert p.cost.value(p.grid, u, y_jax).total == pytest.approx(value, rel=1e-9)
    assert np.max(np.abs(u - lbfgs.u)) < 1e-3 * np.max(np.abs(u))


def test_paper_law_reaches_within_2_percent_of_the_optimum(optimal_optimum):
    p, opt = optimal_optimum
    h = p.run(100)
    gap = h.final_cost / opt.cost.total - 1
    assert 0 <= gap <= 0.02, gap  # measured 1.2 %


def test_tracking_optimum_is_zero_by_three_checks():
    p = tracking_problem(dt=1e-2)
    lbfgs = solve_optimum(p.arm.closed_loop(), p.grid, p.cost, cost_target=1e-7)
    _, _, ipopt = solve_optimum_casadi(p.arm, p.grid, p.cost)
    assert lbfgs.cost.total <= 1e-6 and ipopt <= 1e-6
    # inverse dynamics of the reference, on the paper's 1 ms grid
    g = philc.TimeGrid(4.0, 1e-3)
    yd = tracking_reference(g.t)
    qd = np.gradient(yd, g.dt, axis=0, edge_order=2)
    u = p.arm.inverse_dynamics(yd, qd, np.gradient(qd, g.dt, axis=0, edge_order=2))
    y = philc.simulate(p.arm.closed_loop(), g, u, np.zeros(4)).y
    assert philc.Cost(philc.Tracking(yd)).value(g, u, y).total <= 1e-6

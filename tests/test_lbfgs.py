"""L-BFGS and BB steps on experiment gradients (groundwork for the accelerated laws)."""

import numpy as np
import pytest

import philc
from philc.errors import InvalidArgumentError
from philc.experiments import tracking_problem
from philc.laws import LBFGSLaw

P = tracking_problem(variant="rest-to-rest", dt=1e-2)


@pytest.mark.parametrize("method, bound", [("lbfgs", 1e-5), ("bb", 2e-5)])
@pytest.mark.parametrize("K0", [12.0, 120.0, 1200.0])
def test_accelerated_laws_need_no_stability_bound(method, bound, K0):
    """Reset-based ILC, 100 trials: accepted costs never increase, for K0 over two orders of
    magnitude (measured: L-BFGS 2.2e-6 to 2.5e-6, BB 7.1e-6 to 9.7e-6; the paper's law with
    K = 120 reaches 9.4e-5 in the same 100 trials)."""
    law = LBFGSLaw(P.cost, P.grid, K0, eps=1.0, method=method)
    h = philc.run_ilc(P.plant(), law, P.cost, 100)
    assert h.monotone and h.final_cost <= bound
    assert h.kinds.count("rejected") == h.final_state["rejected"]
    assert len(h) == 100  # rejected candidates are periods too


def test_lbfgs_beats_the_plain_law_at_equal_trials():
    paper = philc.run_ilc(P.plant(), P.law(), P.cost, 100).final_cost
    law = LBFGSLaw(P.cost, P.grid, 120.0)
    assert philc.run_ilc(P.plant(), law, P.cost, 100).final_cost * 10 <= paper


def test_lbfgs_arguments_are_checked():
    with pytest.raises(InvalidArgumentError, match="`method`"):
        LBFGSLaw(P.cost, P.grid, 1.0, method="newton")
    with pytest.raises(InvalidArgumentError, match="`gain` must be positive"):
        LBFGSLaw(P.cost, P.grid, 0.0)
    assert np.all(LBFGSLaw(P.cost, P.grid, 1.0).init(P.grid.zeros(2)).u == 0)


def _two_stiffnesses():
    """Two uncoupled mass-spring-dampers, springs 1 and 100: static gains 1 and 0.01, so the
    cost's curvature along the two inputs differs by about 1e4."""
    Q = np.diag([1.0, 1.0, 100.0, 1.0])  # x = (q1, p1, q2, p2), unit masses
    J = np.array([[0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1], [0, 0, -1, 0]], dtype=float)
    R = np.diag([0.0, 2.0, 0.0, 20.0])
    G = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    return philc.linear_port_hamiltonian(Q, J, R, G, name="two stiffnesses")


def test_channel_scaling_is_each_channels_rayleigh_quotient():
    """``scaling = "channels"``: D_c = 1/κ_c with κ_c = ⟨w_c, w_c⟩/⟨p_c, p_c⟩ for a tracking
    cost, w the plant's answer to the probe p. Reference: each channel's answer simulated on
    its own, one mass-spring-damper at a time (the plant is linear and uncoupled, so the probe's
    finite difference is exact to rounding; measured agreement 8e-16, bound 1e-9)."""
    grid = philc.TimeGrid(L=4.0, dt=0.01)
    ref = np.stack(
        [0.3 * np.sin(np.pi * grid.t / 4.0) ** 2, 0.01 * np.sin(np.pi * grid.t / 4.0) ** 2], 1
    )
    cost = philc.Cost(philc.Tracking(ref))
    system = _two_stiffnesses()
    law = LBFGSLaw(cost, grid, scaling="channels")
    h = philc.run_ilc(philc.SimulatedPlant(system, grid), law, cost, 2)
    p = philc.reverse(cost.grad_y(grid, h.records[0].u, h.records[0].y))
    D = h.final_state["scale"]
    for c, (k, d) in enumerate([(1.0, 2.0), (100.0, 20.0)]):
        alone = philc.SimulatedPlant(philc.mass_spring_damper(1.0, k, d), grid)
        w = alone.run(p[:, [c]]).y[:, 0]  # zero input gives zero output: the answer itself
        kappa = philc.inner(grid, w, w) / philc.inner(grid, p[:, c], p[:, c])
        assert D[c] == pytest.approx(1.0 / kappa, rel=1e-9)
    assert D[1] / D[0] > 1e3  # the stiff channel (k = 100) takes a far larger step


def test_channel_scaling_learns_an_ill_scaled_plant_in_fewer_trials():
    """Same plant, reset ILC: trials to 1e3x below the first cost, one K0 against one per
    channel (measured 36 and 13 trials; bounds 15 and twice the channels' count)."""
    grid = philc.TimeGrid(L=4.0, dt=0.01)
    ref = np.stack(
        [0.3 * np.sin(np.pi * grid.t / 4.0) ** 2, 0.01 * np.sin(np.pi * grid.t / 4.0) ** 2], 1
    )
    cost = philc.Cost(philc.Tracking(ref))
    trials = {}
    for scaling in ("scalar", "channels"):
        law = LBFGSLaw(cost, grid, scaling=scaling)
        h = philc.run_ilc(philc.SimulatedPlant(_two_stiffnesses(), grid), law, cost, 60)
        c0 = h.nominal_costs[0]
        trials[scaling] = next((r.index for r in h.nominal if r.cost <= c0 / 1e3), None)
    assert trials["channels"] is not None and trials["channels"] <= 15, trials
    assert trials["scalar"] is None or trials["scalar"] >= 2 * trials["channels"], trials


def test_probe_min_holds_the_probes_largest_sample():
    """``probe_min``: every probe's largest sample (probe input less the accepted input) is at
    least the largest entry, however small the error (here it falls 1e4x and the plain probe
    with eps = 1 ends far below)."""
    grid = philc.TimeGrid(L=4.0, dt=0.01)
    ref = np.stack(
        [0.3 * np.sin(np.pi * grid.t / 4.0) ** 2, 0.01 * np.sin(np.pi * grid.t / 4.0) ** 2], 1
    )
    cost = philc.Cost(philc.Tracking(ref))
    peaks = {}
    for floor in (0.0, [0.05, 0.2]):
        law = LBFGSLaw(cost, grid, scaling="channels", probe_min=floor)
        h = philc.run_ilc(philc.SimulatedPlant(_two_stiffnesses(), grid), law, cost, 40)
        recs = h.records
        peaks[str(floor)] = [
            float(np.max(np.abs(r.u - recs[i - 1].u)))
            for i, r in enumerate(recs)
            if r.kind == "probe"
        ]
        assert h.nominal_costs[-1] <= h.nominal_costs[0] / 1e4
    assert min(peaks["[0.05, 0.2]"]) >= 0.2 * (1 - 1e-12)
    assert min(peaks["0.0"]) < 0.02
    with pytest.raises(InvalidArgumentError, match="`probe_min`"):
        LBFGSLaw(cost, grid, probe_min=-1.0)
    with pytest.raises(InvalidArgumentError, match="`scaling`"):
        LBFGSLaw(cost, grid, scaling="diagonal")


def test_a_candidate_does_not_widen_its_own_tolerance():
    """With a relative spread r̄ (the repeats' samples of r²), the tolerance is z·r̄·√2·Γ_acc,
    the spread of two measurements of the accepted cost, whatever the candidate's cost: a
    candidate 200x worse is rejected even where z·r̄ > 1 (r̄ = 0.6, z = 2). (Weighted by
    Γ_acc² + Γ_cand² instead, it would pass.)"""
    grid = P.grid
    law = LBFGSLaw(P.cost, grid, 1.0)
    state = law.init(grid.zeros(2)).evolve(
        data={"cost": 1e-3, "y": grid.zeros(2), "repeat_spread": np.array([0.36])}
    )
    sigma = np.zeros(2)
    for value in (1e-3, 0.2):
        tol = law._tolerance(state, grid.zeros(2), grid.zeros(2), value, sigma)
        assert tol == pytest.approx(2.0 * 0.6 * np.sqrt(2.0) * 1e-3, rel=1e-12)
    assert 0.2 > 1e-3 + tol


def test_a_channel_the_probe_does_not_lift_above_the_noise_keeps_the_scalar_step():
    """Under noise σ a channel's answer counts only when it is at least 3 × (the probe rule's
    SNR) the noise it carries, ν_c = 2σ_c²/ε² Σ_k w_k (Γ_yy 1)_kc: here channel 0 answers
    0.1 × its probe (κ_0 = 0.01 − ν_0/⟨p_0, p_0⟩), channel 1 an answer of twice its noise,
    so κ_1 = ν_1/⟨p_1, p_1⟩ > 0 would be a step ~1e4 times too long; it keeps K0. (On a zoo
    servo at σ = 1 mrad such a κ_c sent the arm against its limits.)"""
    grid = philc.TimeGrid(L=4.0, dt=0.01)
    cost = philc.Cost(philc.Tracking(np.zeros((grid.n_nodes, 2))))
    law = LBFGSLaw(cost, grid, scaling="channels")
    gy = np.stack([np.sin(np.pi * grid.t / 4.0), np.cos(np.pi * grid.t / 2.0)], 1)
    p = philc.reverse(gy)
    nu = 2.0 * 1e-6 * float(np.sum(grid.weights))
    pp = [philc.inner(grid, p[:, c], p[:, c]) for c in (0, 1)]
    dy = np.stack([0.1 * p[:, 0], np.sqrt(2.0 * nu / pp[1]) * p[:, 1]], 1)
    D = law._channel_scale(gy, dy, 1.0, np.array([1e-3, 1e-3]), 7.0)
    assert D[0] == pytest.approx(pp[0] / (0.01 * pp[0] - nu), rel=1e-12)
    assert D[1] == 7.0

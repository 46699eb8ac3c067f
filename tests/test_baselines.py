"""The baseline laws and the optimum, each on a case with a known answer."""

import numpy as np
import pytest

import philc
from philc import Cost, InputEnergy, Tracking
from philc.errors import DivergenceError, InvalidArgumentError
from philc.laws import (
    HuoModelFreeLaw,
    ModelGradientLaw,
    NormOptimalLaw,
    PTypeLaw,
    VariationalSymmetryLaw,
)

J0 = np.zeros((1, 1))


def _ref(g):
    return (np.sin(np.pi * g.t / g.L) ** 2)[:, None]  # starts at y(0) = x0 = 0


def _first_order_feedthrough(k=1.0, r=2.0, d=1.0):
    """x' = -r (k x - u), y = x + d u: first order with direct feedthrough d (H = kx^2/2 - xu - du^2/2)."""
    return philc.PortHamiltonianSystem(
        lambda x, u: 0.5 * k * x[0] ** 2 - x[0] * u[0] - 0.5 * d * u[0] ** 2, J0, [[r]], 1, 1
    )


@pytest.mark.parametrize("gamma, converges", [(0.5, True), (1.5, True), (2.5, False), (3.0, False)])
def test_ptype_converges_iff_one_minus_gamma_g_below_one(gamma, converges):
    """Arimoto: P-type ILC on a plant with feedthrough G = d converges iff |1 - gamma G| < 1."""
    sys_, g = _first_order_feedthrough(), philc.TimeGrid(1.0, 0.01)
    G = -sys_.hessian_at([0.0], [0.0])[1, 1]  # the feedthrough d = -d2H/du2
    assert G == pytest.approx(1.0)
    assert (abs(1 - gamma * G) < 1) == converges
    cost = Cost(Tracking(_ref(g)))
    plant, law = philc.SimulatedPlant(sys_, g), PTypeLaw(cost, g, gamma)
    if converges:
        h = philc.run_ilc(plant, law, cost, 60)
        assert h.nominal_costs[-1] <= 1e-12 * h.nominal_costs[0]
    else:
        with pytest.raises(DivergenceError):
            philc.run_ilc(plant, law, cost, 60)


def test_ptype_q_filter_is_zero_phase_low_pass():
    g = philc.TimeGrid(4.0, 1e-3)
    cost = Cost(Tracking(g.zeros(1)))
    slow = np.sin(2 * np.pi * 0.25 * g.t)[:, None]
    fast = np.sin(2 * np.pi * 50 * g.t)[:, None]
    law = PTypeLaw(cost, g, 0.0, cutoff=2.0)
    s0 = law.init(slow + fast)
    s1, _ = law.update(s0, philc.Trial(0.0, g.t, s0.u, g.zeros(1)))
    mid = slice(500, -500)  # away from the filter's edge transients
    assert np.max(np.abs(s1.u[mid] - slow[mid])) < 1e-3  # slow part kept, in phase; fast part gone
    with pytest.raises(InvalidArgumentError, match="Nyquist"):
        PTypeLaw(cost, g, 1.0, cutoff=600.0)


def test_norm_optimal_converges_monotonically_on_msd():
    sys_ = philc.mass_spring_damper(1.0, 4.0, 0.5)
    g = philc.TimeGrid(2.0, 1e-2)
    cost = Cost(Tracking(_ref(g)), InputEnergy(1e-6))
    law = NormOptimalLaw(cost, g, sys_, input_weight=1e-3, rtol=1e-12, maxiter=500)
    h = philc.run_ilc(philc.SimulatedPlant(sys_, g), law, cost, 8)
    c = h.nominal_costs
    assert np.all(np.diff(c) < 0) and c[-1] < 1e-3 * c[0]


def test_model_gradient_equals_experiment_gradient_on_linear_plant():
    sys_ = philc.mass_spring_damper(1.0, 4.0, 0.5)
    g = philc.TimeGrid(4.0, 1e-3)
    cost = Cost(Tracking(_ref(g)), InputEnergy(1e-2))
    u0 = 0.5 * np.sin(3 * g.t)[:, None]
    exp_law = VariationalSymmetryLaw(cost, g, 1.0, eps=1.0)
    h = philc.run_ilc(philc.SimulatedPlant(sys_, g), exp_law, cost, 2, state=exp_law.init(u0))
    model_law = ModelGradientLaw(cost, g, sys_, 1.0)
    y = philc.simulate(sys_, g, u0, np.zeros(2)).y
    grad = model_law.gradient(model_law.init(u0), philc.Trial(0.0, g.t, u0, y))
    rel = np.linalg.norm(h.final_state["gradient"] - grad) / np.linalg.norm(grad)
    assert rel <= 1e-6, rel


def test_huo_gradient_is_exact_for_a_linear_plant():
    """For an LTI plant the linearisation at the mean input is the same: Huo's step = the gradient."""
    sys_ = philc.mass_spring_damper(1.0, 4.0, 0.5)
    g = philc.TimeGrid(4.0, 1e-3)
    cost = Cost(Tracking(_ref(g)))
    u0 = 0.5 * np.sin(3 * g.t)[:, None]
    huo = HuoModelFreeLaw(cost, g, 1.0, alpha=0.3)
    h = philc.run_ilc(philc.SimulatedPlant(sys_, g), huo, cost, 3, state=huo.init(u0))
    assert h.kinds == ["nominal", "probe", "probe"] and h.final_state.iteration == 1
    y = h.records[0].y
    model = ModelGradientLaw(cost, g, sys_, 1.0)
    grad = model.gradient(model.init(u0), philc.Trial(0.0, g.t, u0, y))
    np.testing.assert_allclose(u0 - h.final_input, grad, rtol=0, atol=1e-6 * np.abs(grad).max())


def test_model_laws_check_their_model():
    g = philc.TimeGrid(1.0, 0.1)
    cost = Cost(Tracking(g.zeros(2)))
    with pytest.raises(InvalidArgumentError, match="`model` must be a PortHamiltonianSystem"):
        ModelGradientLaw(cost, g, "arm", 1.0)
    with pytest.raises(InvalidArgumentError, match="`model` has 1 inputs"):
        ModelGradientLaw(cost, g, philc.mass_spring_damper(), 1.0).init(g.zeros(2))
    with pytest.raises(InvalidArgumentError, match="`input_weight` must be positive"):
        NormOptimalLaw(cost, g, philc.TwoLinkArm().closed_loop(), 0.0)
    with pytest.raises(InvalidArgumentError, match="`alpha` must be positive"):
        HuoModelFreeLaw(cost, g, 1.0, alpha=0.0)

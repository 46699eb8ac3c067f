import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import smooth_signal
from hypothesis import given, settings
from hypothesis import strategies as st

import philc
from philc.errors import InvalidArgumentError
from philc.experiments import tracking_reference
from philc.simulation import rollout


def _rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def _cos(a, b):
    return float(np.sum(a * b) / (np.linalg.norm(a) * np.linalg.norm(b)))


def _runner(system, grid, x0):
    return lambda u: philc.simulate(system, grid, u, x0).y


def test_theorem1_mechanical_T(arm_system):
    T = philc.mechanical_T(2)
    at_rest = philc.theorem1_defects(arm_system, T, np.array([0.3, -0.4, 0.0, 0.0]), np.ones(2))
    assert at_rest.J == 0.0 and at_rest.R == 0.0
    assert at_rest.max_relative_hessian <= 1e-15 and at_rest.satisfied()
    moving = philc.theorem1_defects(arm_system, T, np.array([0.3, -0.4, 1.0, 0.5]), np.ones(2))
    assert moving.max_relative_hessian > 1e-2 and not moving.satisfied()  # q-p coupling
    # a wrong T breaks the J condition
    assert philc.theorem1_defects(arm_system, np.eye(4), np.zeros(4), np.zeros(2)).J > 1.0


def test_theorem1_along_a_trajectory(arm_system, grid):
    traj = philc.simulate(arm_system, grid, np.ones((grid.n_nodes, 2)), np.zeros(4))
    d = philc.theorem1_defects(arm_system, philc.mechanical_T(2), traj.x, traj.u)
    assert d.hessian.shape == (grid.n_nodes,)
    assert d.hessian[0] == 0.0 and np.max(d.hessian) > 0.0


def test_theorem1_rejects_singular_T(arm_system):
    with pytest.raises(InvalidArgumentError, match="`T` must be nonsingular"):
        philc.theorem1_defects(arm_system, np.zeros((4, 4)), np.zeros(4), np.zeros(2))


def test_msd_satisfies_theorem1_everywhere(rng):
    sys_ = philc.mass_spring_damper_chain([1.0, 2.0], [3.0, 1.0], [0.2, 0.1])
    d = philc.theorem1_defects(
        sys_, philc.mechanical_T(2), rng.normal(size=(5, 4)), rng.normal(size=(5, 2))
    )
    assert d.satisfied(1e-14)


@pytest.mark.parametrize(
    "system",
    [
        philc.mass_spring_damper(1.0, 4.0, 0.3),
        philc.mass_spring_damper_chain([1.0, 0.5, 2.0], [2.0, 1.0, 3.0], [0.1, 0.3, 0.2]),
    ],
    ids=["single", "chain3"],
)
def test_experiment_adjoint_is_exact_for_msd(system, rng):
    """Linear and symmetric: R(Sigma(u + eps R w) - Sigma(u))/eps = dSigma^* w, any u, w, eps."""
    g = philc.TimeGrid(4.0, 1e-3)
    m = system.n_inputs
    u, w = 5.0 * smooth_signal(g, rng, m), smooth_signal(g, rng, m, 6)
    x0 = np.zeros(system.n_states)
    model = philc.model_adjoint(system, g, x0, u, w)
    for eps in (1.0, 1e-3):
        meas = philc.experiment_adjoint(_runner(system, g, x0), u, w, eps=eps)
        assert _rel(meas, model) <= 1e-5  # measured 4.8e-7 (single) at dt = 1 ms


def _symmetric_motion(grid, amp=(0.8, 0.6)):
    """q(t) = a (1 - cos(2 pi t / L)) / 2: q(L - t) = q(t), at rest at both ends."""
    a = np.array(amp)[None, :]
    w = 2.0 * np.pi / grid.L
    t = grid.t[:, None]
    return a * (1 - np.cos(w * t)) / 2, a * w * np.sin(w * t) / 2, a * w**2 * np.cos(w * t) / 2


def test_experiment_adjoint_along_time_symmetric_trajectory(arm, arm_system, grid, rng):
    q, qd, qdd = _symmetric_motion(grid)
    u = arm.inverse_dynamics(q, qd, qdd)
    traj = philc.simulate(arm_system, grid, u, np.zeros(4))
    assert np.max(np.abs(traj.y - traj.y[::-1])) < 1e-6  # the nominal trajectory is symmetric
    w = smooth_signal(grid, rng, 2, 6)
    model = philc.model_adjoint(arm_system, grid, np.zeros(4), u, w)
    meas = philc.experiment_adjoint(
        _runner(arm_system, grid, np.zeros(4)), u, w, eps=1e-5, y=traj.y
    )
    assert _rel(meas, model) <= 1e-4


def test_experiment_adjoint_along_tracking_reference(arm, arm_system, grid, rng):
    """Not time-symmetric: the adjoint by experiment is only close (NOTES: a few per cent)."""
    yd = tracking_reference(grid.t)
    qd = np.gradient(yd, grid.dt, axis=0, edge_order=2)
    qdd = np.gradient(qd, grid.dt, axis=0, edge_order=2)
    u = arm.inverse_dynamics(yd, qd, qdd)
    traj = philc.simulate(arm_system, grid, u, np.zeros(4))
    w = traj.y - yd + 0.1 * smooth_signal(grid, rng, 2)
    model = philc.model_adjoint(arm_system, grid, np.zeros(4), u, w)
    meas = philc.experiment_adjoint(
        _runner(arm_system, grid, np.zeros(4)), u, w, eps=1e-4, y=traj.y
    )
    print(
        f"tracking reference: cosine {_cos(meas, model):.5f}, relative error {_rel(meas, model):.4f}"
    )
    # measured: cosine 0.99929, relative error 3.96 % (the claim: 0.9993, 4.0 %); bounds with
    # a margin of a tenth of the error: cosine >= 0.9992, relative error <= 4.4 %
    assert _cos(meas, model) >= 0.9992
    assert _rel(meas, model) <= 0.044


_ARM = philc.TwoLinkArm()
_G = philc.TimeGrid(2.0, 1e-2)


@jax.jit
def _jvp(x0, u, v):
    sys_ = _ARM.closed_loop()  # built (and cached) before the first trace, see below
    return jax.jvp(lambda uu: rollout(sys_, _G.dt, x0, uu)[1], (u,), (v,))[1]


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from(["piecewise-linear", "trapezoid"]))
def test_model_adjoint_identity(seed, product):
    """<dSigma v, w>_W = <v, dSigma^* w> on the grid (JVP against the adjoint), to rounding."""
    _ARM.closed_loop()
    rng = np.random.default_rng(seed)
    u, v, w = (smooth_signal(_G, rng, 2) for _ in range(3))
    x0 = 0.1 * rng.normal(size=4)
    dy = np.asarray(_jvp(jnp.asarray(x0), jnp.asarray(u), jnp.asarray(v)))
    lhs = philc.inner(_G, dy, w)
    adj = philc.model_adjoint(_ARM.closed_loop(), _G, x0, u, w, input_product=product)
    rhs = philc.inner(_G, v, adj, rule=product)
    assert abs(lhs - rhs) <= 1e-10 * (abs(lhs) + abs(rhs) + 1e-3)


def test_trapezoid_adjoint_differs_at_the_first_node_only(rng):
    """The lumped adjoint's O(dt) defect sits at t = 0; elsewhere it matches the experiment."""
    sys_ = philc.mass_spring_damper(1.0, 4.0, 0.3)
    g = philc.TimeGrid(4.0, 1e-3)
    u, w = smooth_signal(g, rng, 1), smooth_signal(g, rng, 1, 6)
    meas = philc.experiment_adjoint(_runner(sys_, g, np.zeros(2)), u, w)
    trap = philc.model_adjoint(sys_, g, np.zeros(2), u, w, input_product="trapezoid")
    assert _rel(meas[1:-1], trap[1:-1]) <= 1e-7
    assert abs(meas[0, 0] - trap[0, 0]) > 1e2 * np.max(np.abs(meas[1:-1] - trap[1:-1]))


def test_experiment_adjoint_rejects_bad_arguments():
    with pytest.raises(InvalidArgumentError, match="`eps` must be positive"):
        philc.experiment_adjoint(lambda u: u, np.zeros((5, 1)), np.zeros((5, 1)), eps=0.0)
    with pytest.raises(InvalidArgumentError, match=r"`w` must have shape \(5, 1\)"):
        philc.experiment_adjoint(lambda u: u, np.zeros((5, 1)), np.zeros((4, 1)))
    g = philc.TimeGrid(1.0, 0.1)
    with pytest.raises(InvalidArgumentError, match="`input_product`"):
        philc.model_adjoint(
            _ARM.closed_loop(), g, np.zeros(4), g.zeros(2), g.zeros(2), input_product="l2"
        )

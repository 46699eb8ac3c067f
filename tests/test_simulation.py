import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import simpson, solve_ivp

import philc
from philc.errors import InvalidArgumentError, SimulationError


def _smooth_input(t):
    return np.stack(
        [
            2.0 * np.sin(1.3 * t) + 1.0 * np.cos(0.4 * t),
            1.5 * np.cos(2.1 * t) - 0.5 * np.sin(0.7 * t),
        ],
        axis=-1,
    )


def _piecewise_reference(f, u_of, kinks, x0, t_eval, rtol):  # noqa: ANN001, ANN202
    """DOP853 restarted at every kink of a piecewise-linear input (smooth on each piece, so the
    error control holds), evaluated at ``t_eval`` directly (no dense-output interpolant)."""
    out, x = [x0], np.asarray(x0, float)
    for a, b in zip(kinks[:-1], kinks[1:], strict=True):
        inside = t_eval[(t_eval > a + 1e-12) & (t_eval <= b + 1e-12)]
        sol = solve_ivp(
            lambda t, x: np.asarray(f(x, u_of(t))), (a, b), x, method="DOP853",
            t_eval=inside, rtol=rtol, atol=rtol * 1e-2,
        )  # fmt: skip
        assert sol.success, sol.message
        out.extend(sol.y.T)
        x = sol.y[:, -1]
    return np.array(out)


def test_rk4_is_fourth_order_on_the_arm(arm_system):
    """The integrator's own error, against DOP853 with the same input: a piecewise-linear input
    with its kinks on the 8 ms grid, which every step size here resolves exactly (so the input's
    interpolation adds nothing). Halving the step divides the error by 2^p with p = 4 for RK4:
    measured p = 4.06, 4.03 and 1.7e-10 at 1 ms; bound 3.7 <= p <= 4.3 and <= 1e-9 (Heun's
    second-order method measured p = 2.06, 2.03 and 5.4e-6: it fails both).

    The reference is DOP853 restarted at each kink (rtol 1e-12). Its own error, bounded by its
    distance to the same at rtol 1e-10 (measured 3.5e-13; against rtol 1e-14, 1.1e-13), is
    asserted below 1e-2 of the error at 1 ms, so it moves a measured order by at most 0.03.
    One DOP853 run through the kinks, read through its dense output, has a floor near 1.5e-10
    on some machines, which made the order at 1 ms come out as 3.1."""
    L, coarse = 1.0, 0.008
    tc = np.linspace(0.0, L, round(L / coarse) + 1)
    uc = _smooth_input(tc)

    def u_of(t):  # noqa: ANN001, ANN202
        return np.stack([np.interp(t, tc, uc[:, j]) for j in range(2)], axis=-1)

    f = jax.jit(arm_system.dynamics)
    x0 = np.array([0.1, -0.2, 0.0, 0.0])
    fine = philc.TimeGrid(L, 0.001)
    ref = _piecewise_reference(f, u_of, tc, x0, fine.t, rtol=1e-12)
    looser = _piecewise_reference(f, u_of, tc, x0, fine.t, rtol=1e-10)
    ref_error = np.max(np.abs(ref - looser))  # an upper estimate of the reference's own error
    errors = []
    for dt in (0.004, 0.002, 0.001):
        g = philc.TimeGrid(L, dt)
        traj = philc.simulate(arm_system, g, u_of(g.t), x0)
        errors.append(np.max(np.abs(traj.x - ref[:: round(dt / 0.001)])))
    assert ref_error <= 1e-2 * errors[-1], (ref_error, errors)
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders >= 3.7) & (orders <= 4.3)), (errors, orders)
    assert errors[-1] <= 1e-9, errors


def test_rk4_matches_dop853_on_the_arm(arm_system, grid):
    """RK4 at 1 ms against DOP853 (rtol 1e-10) with the same smooth input: max error <= 1e-5 rad."""
    x0 = np.array([0.1, -0.2, 0.0, 0.0])
    traj = philc.simulate(arm_system, grid, _smooth_input(grid.t), x0)
    f = jax.jit(arm_system.dynamics)
    sol = solve_ivp(
        lambda t, x: np.asarray(f(x, _smooth_input(t))),
        (0, grid.L),
        x0,
        method="DOP853",
        rtol=1e-10,
        atol=1e-12,
        t_eval=grid.t,
    )
    assert sol.success
    err = np.max(np.abs(traj.y - sol.y[:2].T))
    assert np.max(np.abs(traj.y)) > 0.05  # the test moves the arm
    assert err <= 1e-5, err


def test_energy_balance_of_the_closed_loop_arm(arm_system, grid):
    r"""S(x(L)) - S(x(0)) = \int y'^T u dt - \int grad S^T R grad S dt, S = H(x, 0).

    For H = S(x) - q^T u: dS/dt = q'^T u - grad_x H^T R grad_x H (exactly, pointwise), so the
    balance holds to the accuracy of RK4 and of the quadrature. The simulated input is
    piecewise linear (kinks at the nodes), so Simpson's rule is O(dt^2) here: ~1e-7 relative at
    1 ms (measured 1.3e-7); the tolerance 1e-6 of the gross energy flow leaves a factor 7.
    """
    u = _smooth_input(grid.t)
    traj = philc.simulate(arm_system, grid, u, np.zeros(4))
    gradH = jax.jit(jax.vmap(jax.grad(arm_system.hamiltonian)))(traj.x, traj.u)
    qdot = np.asarray(gradH)[:, 2:]  # q' = dH/dp
    gH = np.asarray(gradH)
    supplied = simpson(np.sum(qdot * u, axis=1), x=grid.t)
    dissipated = simpson(np.einsum("ki,ij,kj->k", gH, arm_system.R, gH), x=grid.t)
    S = jax.jit(lambda x: arm_system.hamiltonian(x, jnp.zeros(2)))
    dS = float(S(traj.x[-1]) - S(traj.x[0]))
    assert supplied > 0.1 and dissipated > 0.1
    assert abs(dS - (supplied - dissipated)) <= 1e-6 * (supplied + dissipated)


def test_batch_equals_single_runs(arm_system, rng):
    g = philc.TimeGrid(1.0, 1e-2)
    U = rng.normal(size=(3, g.n_nodes, 2))
    X0 = rng.normal(size=(3, 4)) * 0.1
    batch = philc.simulate_batch(arm_system, g, U, X0)
    for b in range(3):
        one = philc.simulate(arm_system, g, U[b], X0[b])
        np.testing.assert_allclose(batch.y[b], one.y, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(batch.x[b], one.x, rtol=1e-13, atol=1e-13)
    shared = philc.simulate_batch(arm_system, g, U, np.zeros(4))
    assert shared.x.shape == (3, g.n_nodes, 4)


def test_batch_split_over_threads_equals_one_call(arm_system, rng):
    g = philc.TimeGrid(1.0, 1e-2)
    U = rng.normal(size=(7, g.n_nodes, 2))  # 7 trials on 3 threads: chunks of 3, 2 padded
    X0 = rng.normal(size=(7, 4)) * 0.1
    one = philc.simulate_batch(arm_system, g, U, X0, threads=1)
    split = philc.simulate_batch(arm_system, g, U, X0, threads=3)
    assert split.x.shape == one.x.shape == (7, g.n_nodes, 4)
    np.testing.assert_allclose(split.x, one.x, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(split.y, one.y, rtol=1e-13, atol=1e-13)
    with pytest.raises(philc.errors.InvalidArgumentError, match="threads"):
        philc.simulate_batch(arm_system, g, U, X0, threads=0)


def test_linear_msd_matches_matrix_exponential():
    """The msd step response: RK4 at 1 ms is within 1e-9 of the exact solution (expm)."""
    from scipy.linalg import expm

    sys_ = philc.mass_spring_damper(1.0, 4.0, 0.4)
    g = philc.TimeGrid(2.0, 1e-3)
    u = np.ones((g.n_nodes, 1))
    traj = philc.simulate(sys_, g, u, np.zeros(2))
    # H = 1/2 x^T Q x - q u  =>  x' = A x + b u, A = (J - R) Q, b = -(J - R) e1
    A = (sys_.J - sys_.R) @ np.diag([4.0, 1.0])
    b = -(sys_.J - sys_.R) @ np.array([1.0, 0.0])
    exact = np.array([np.linalg.solve(A, (expm(A * t) - np.eye(2)) @ b)[0] for t in g.t])
    np.testing.assert_allclose(traj.y[:, 0], exact, atol=1e-9)


def test_simulate_rejects_bad_input(arm_system, grid):
    with pytest.raises(InvalidArgumentError, match=r"`u` must be a signal of shape"):
        philc.simulate(arm_system, grid, np.zeros((grid.n_nodes, 3)), np.zeros(4))
    with pytest.raises(InvalidArgumentError, match=r"`x0` must have shape \(4\)"):
        philc.simulate(arm_system, grid, grid.zeros(2), np.zeros(2))
    u = grid.zeros(2)
    u[10, 0] = np.nan
    with pytest.raises(InvalidArgumentError, match="`u` must be finite"):
        philc.simulate(arm_system, grid, u, np.zeros(4))
    with pytest.raises(InvalidArgumentError, match="`system` must be a PortHamiltonianSystem"):
        philc.simulate("arm", grid, grid.zeros(2), np.zeros(4))


def _unstable():
    # H = -q^4 / 4 + p^2/2 - q u: q'' = q^3 blows up in finite time from q0 = 1 at t = sqrt(2)... ish
    return philc.PortHamiltonianSystem(
        lambda x, u: -0.25 * x[0] ** 4 + 0.5 * x[1] ** 2 - x[0] * u[0],
        np.array([[0.0, 1.0], [-1.0, 0.0]]),
        np.zeros((2, 2)),
        2,
        1,
        name="blow-up",
    )


def test_non_finite_state_raises_with_time():
    g = philc.TimeGrid(4.0, 1e-3)
    with pytest.raises(SimulationError, match=r"became non-finite at t = ") as info:
        philc.simulate(_unstable(), g, g.zeros(1), np.array([1.0, 0.0]))
    # exact blow-up time of q'' = q^3, q(0) = 1, q'(0) = 0: int_1^inf dq / sqrt((q^4 - 1)/2) = 1.854
    assert 1.5 < info.value.time < 2.0


def test_without_a_compiler_trials_and_batches_run_in_xla(monkeypatch, rng):
    """The fall-back a machine without a C compiler takes (the C tests skip there): single
    trials and batches in XLA, a batch split into chunks with the last one padded (B = 5 on
    2 threads), every trial of it equal to that trial alone to rounding (the batched program
    orders some operations otherwise: measured 1.1e-16 of states of size ~1; bound 1e-13)."""
    from philc import _ckernel

    monkeypatch.setattr(_ckernel, "_compiler", lambda: None)
    system = philc.TwoLinkArm().closed_loop()
    assert philc.trial_backend(system) == "XLA: no C compiler found ($CC, cc or gcc)"
    grid = philc.TimeGrid(1.0, 1e-2)
    B = 5
    u = 0.5 * rng.normal(size=(B, grid.n_nodes, 2))
    x0 = 0.1 * rng.normal(size=(B, 4))
    batch = philc.simulate_batch(system, grid, u, x0, threads=2)
    assert batch.y.shape == (B, grid.n_nodes, 2)
    for b in range(B):
        one = philc.simulate(system, grid, u[b], x0[b])
        scale = np.max(np.abs(one.x))
        np.testing.assert_allclose(batch.x[b], one.x, rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(batch.y[b], one.y, rtol=0, atol=1e-13 * scale)

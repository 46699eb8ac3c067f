import jax
import jax.numpy as jnp
import numpy as np
import pytest

import philc
from philc.errors import InvalidArgumentError, StructureError
from philc.systems import PortHamiltonianSystem, pd_feedback

J2 = np.array([[0.0, 1.0], [-1.0, 0.0]])


def quad(x, u):
    return 0.5 * x @ x - x[0] * u[0]


def test_structure_checks_name_the_fault():
    with pytest.raises(StructureError, match="`J` must be skew-symmetric"):
        PortHamiltonianSystem(quad, np.eye(2), np.zeros((2, 2)), 2, 1)
    with pytest.raises(StructureError, match="`R` must be symmetric"):
        PortHamiltonianSystem(quad, J2, np.array([[0.0, 1.0], [0.0, 0.0]]), 2, 1)
    with pytest.raises(StructureError, match="positive semi-definite.*-1"):
        PortHamiltonianSystem(quad, J2, np.diag([0.0, -1.0]), 2, 1)
    with pytest.raises(StructureError, match=r"`J` must have shape .*\(3, 3\); got \(2, 2\)"):
        PortHamiltonianSystem(quad, J2, np.zeros((2, 2)), 3, 1)
    with pytest.raises(StructureError, match=r"`R` must have shape"):
        PortHamiltonianSystem(quad, J2, np.zeros((3, 3)), 2, 1)
    # StructureError is a ValueError for users who catch builtins
    with pytest.raises(ValueError):
        PortHamiltonianSystem(quad, np.eye(2), np.zeros((2, 2)), 2, 1)


def test_structure_tolerance_admits_rounding():
    J = J2 + 1e-14
    PortHamiltonianSystem(quad, J - np.diag(np.diag(J)) + 0.0, np.zeros((2, 2)), 2, 1)


def test_hamiltonian_shape_errors():
    with pytest.raises(InvalidArgumentError, match="must return a scalar"):
        PortHamiltonianSystem(lambda x, u: x * u[0], J2, np.zeros((2, 2)), 2, 1)
    with pytest.raises(
        InvalidArgumentError, match=r"failed on x of shape \(2,\) and u of shape \(3,\)"
    ):
        PortHamiltonianSystem(lambda x, u: x @ u, J2, np.zeros((2, 2)), 2, 3)
    with pytest.raises(InvalidArgumentError, match="`n_inputs` must be a positive integer"):
        PortHamiltonianSystem(quad, J2, np.zeros((2, 2)), 2, 0)
    with pytest.raises(InvalidArgumentError, match="callable"):
        PortHamiltonianSystem("H", J2, np.zeros((2, 2)), 2, 1)


def test_numpy_helpers_validate_shapes(arm_system):
    with pytest.raises(InvalidArgumentError, match=r"`x` must have shape \(4\)"):
        arm_system.dynamics_at(np.zeros(3), np.zeros(2))
    with pytest.raises(InvalidArgumentError, match="`u` must be finite"):
        arm_system.dynamics_at(np.zeros(4), np.array([np.nan, 0.0]))


def _mass(arm, q):
    c = np.cos(q[1])
    return np.array(
        [[arm.b1 + arm.b2 + 2 * arm.b3 * c, arm.b2 + arm.b3 * c], [arm.b2 + arm.b3 * c, arm.b2]]
    )


def test_arm_dynamics_match_newton_euler_form(arm, rng):
    """Closed loop: q' = v, M v' + C v + (D+KD) v + KP q = u-bar (analytic Coriolis)."""
    sys_ = arm.closed_loop()
    for _ in range(5):
        q, v, ub = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        M = _mass(arm, q)
        x = np.concatenate([q, M @ v])
        f = sys_.dynamics_at(x, ub)
        np.testing.assert_allclose(f[:2], v, rtol=1e-12, atol=1e-12)
        # p' = -dT/dq|_p - (D+KD) v - KP q + u-bar; dT/dq|_p = -1/2 v^T dM/dq v
        s = np.sin(q[1])
        dMdq2 = np.array([[-2 * arm.b3 * s, -arm.b3 * s], [-arm.b3 * s, 0.0]])
        pdot = (
            0.5 * np.array([0.0, v @ dMdq2 @ v])
            - (np.array(arm.friction) + arm.KD) * v
            - np.array(arm.KP) * q
            + ub
        )
        np.testing.assert_allclose(f[2:], pdot, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(sys_.output_at(x, ub), q, rtol=0, atol=0)


def test_arm_inverse_dynamics_inverts_dynamics(arm, rng):
    sys_ = arm.closed_loop()
    q, v, a = rng.normal(size=(3, 6, 2))
    ub = arm.inverse_dynamics(q, v, a)
    for k in range(6):
        x = arm.state(q[k], v[k])
        f = sys_.dynamics_at(x, ub[k])
        # p' = d/dt (M v) = M a + (dM/dt) v
        s = np.sin(q[k, 1])
        Mdot = np.array([[-2 * arm.b3 * s, -arm.b3 * s], [-arm.b3 * s, 0.0]]) * v[k, 1]
        np.testing.assert_allclose(
            f[2:], _mass(arm, q[k]) @ a[k] + Mdot @ v[k], rtol=1e-10, atol=1e-10
        )


def test_pd_feedback_equals_explicit_feedback(arm, rng):
    open_ = arm.open_loop()
    closed = arm.closed_loop()
    KP, KD = np.array(arm.KP), np.array(arm.KD)
    for _ in range(5):
        x, ub = rng.normal(size=4), rng.normal(size=2)
        qdot = open_.dynamics_at(x, np.zeros(2))[:2]
        u = ub - KP * x[:2] - KD * qdot
        np.testing.assert_allclose(
            closed.dynamics_at(x, ub), open_.dynamics_at(x, u), rtol=1e-12, atol=1e-12
        )


def test_pd_feedback_full_matrix_gains_and_potential(arm, rng):
    KP = np.array([[20.0, 2.0], [2.0, 10.0]])
    KD = np.array([[12.0, 1.0], [1.0, 3.5]])
    V = lambda q: 3.0 * jnp.cos(q[0])  # noqa: E731  a stand-in potential, cancelled by -V
    closed = pd_feedback(arm.open_loop(), KP, KD, potential=V)
    x, ub = rng.normal(size=4), rng.normal(size=2)
    qdot = arm.open_loop().dynamics_at(x, np.zeros(2))[:2]
    dV = np.array([-3.0 * np.sin(x[0]), 0.0])
    u = ub - KP @ x[:2] - KD @ qdot + dV
    np.testing.assert_allclose(
        closed.dynamics_at(x, ub), arm.open_loop().dynamics_at(x, u), rtol=1e-12, atol=1e-12
    )


def test_the_arms_closed_loops_are_pd_feedback_of_their_open_loops_bit_for_bit(rng):
    """The arms close their loops from their own Hamiltonian, J and R without building and
    checking the open loop (a plant then traces one Hamiltonian, not two): the system is
    `pd_feedback`'s of `open_loop()`, its vector field, output and Hessian bit for bit."""
    two = philc.TwoLinkArm(b1=2.7, b2=0.55, b3=0.8, friction=(0.3, 0.6), KP=(25, 9), KD=(11, 4))
    planar = philc.PlanarArm(
        (1.0, 0.8, 0.5), (2.0, 1.5, 1.1), (0.3, 0.2, 0.1), friction=(0.5,) * 3, gravity=9.81
    )
    gains = dict(KP=[30.0, 20.0, 10.0], KD=[8.0, 5.0, 2.0], setpoint=[0.1, -0.2, 0.3])
    potential = planar.potential
    pairs = [
        (two.closed_loop(), pd_feedback(two.open_loop(), two.KP, two.KD)),
        (
            two.closed_loop(setpoint=[0.3, -0.4]),
            pd_feedback(two.open_loop(), two.KP, two.KD, setpoint=[0.3, -0.4]),
        ),
        (planar.closed_loop(**gains), pd_feedback(planar.open_loop(), **gains)),
        (
            planar.closed_loop(**gains, gravity_compensation=True),
            pd_feedback(planar.open_loop(), **gains, potential=potential),
        ),
    ]
    for fast, checked in pairs:
        assert fast.name == checked.name and (fast.n_states, fast.n_inputs) == (
            checked.n_states,
            checked.n_inputs,
        )
        np.testing.assert_array_equal(fast.J, checked.J)
        np.testing.assert_array_equal(fast.R, checked.R)
        for _ in range(3):
            x = rng.normal(size=fast.n_states)
            u = rng.normal(size=fast.n_inputs)
            for what in ("dynamics_at", "output_at", "hessian_at", "energy_at"):
                np.testing.assert_array_equal(
                    getattr(fast, what)(x, u), getattr(checked, what)(x, u)
                )


def test_pd_feedback_rejects_bad_gains_and_structure(arm):
    with pytest.raises(InvalidArgumentError, match="`KP` must be non-negative"):
        pd_feedback(arm.open_loop(), [-1.0, 1.0], [1.0, 1.0])
    with pytest.raises(InvalidArgumentError, match="`KD` must have 2 diagonal entries"):
        pd_feedback(arm.open_loop(), 1.0, [1.0, 1.0, 1.0])
    msd = philc.linear_port_hamiltonian(np.eye(2), J2, np.zeros((2, 2)), np.array([[0.0], [1.0]]))
    with pytest.raises(StructureError, match="generalised force"):
        pd_feedback(msd, 1.0, 1.0)
    with pytest.raises(InvalidArgumentError, match="`KD` must be non-negative"):
        philc.TwoLinkArm(KD=(1.0, -2.0))
    with pytest.raises(InvalidArgumentError, match="positive definite"):
        philc.TwoLinkArm(b3=2.0)


def test_arm_hessian_by_autodiff_matches_finite_differences(arm_system, rng):
    x, u = rng.normal(size=4), rng.normal(size=2)
    H = arm_system.hessian_at(x, u)
    assert H.shape == (6, 6)
    np.testing.assert_allclose(H, H.T, atol=1e-12)
    g = jax.jit(jax.grad(lambda z: arm_system.hamiltonian(z[:4], z[4:])))
    z = np.concatenate([x, u])
    h = 1e-6
    fd = np.stack(
        [(np.asarray(g(z + h * e)) - np.asarray(g(z - h * e))) / (2 * h) for e in np.eye(6)]
    )
    np.testing.assert_allclose(H, fd, atol=1e-7)


def test_mass_spring_damper_chain_matches_matrix_form(rng):
    m, k, c = [1.0, 2.0, 0.5], [3.0, 1.0, 2.0], [0.1, 0.2, 0.3]
    sys_ = philc.mass_spring_damper_chain(m, k, c)
    x, u = rng.normal(size=6), rng.normal(size=3)
    q, p = x[:3], x[3:]
    v = p / np.array(m)
    spring = np.array(
        [
            k[0] * q[0] - k[1] * (q[1] - q[0]),
            k[1] * (q[1] - q[0]) - k[2] * (q[2] - q[1]),
            k[2] * (q[2] - q[1]),
        ]
    )
    want = np.concatenate([v, -spring - np.array(c) * v + u])
    np.testing.assert_allclose(sys_.dynamics_at(x, u), want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sys_.output_at(x, u), q, atol=0)


def test_chain_rejects_bad_parameters():
    with pytest.raises(InvalidArgumentError, match="one equal, non-zero length"):
        philc.mass_spring_damper_chain([1.0, 1.0], [1.0], [0.1, 0.1])
    with pytest.raises(InvalidArgumentError, match="`masses` must be positive"):
        philc.mass_spring_damper(mass=0.0)
    with pytest.raises(InvalidArgumentError, match="`actuated`"):
        philc.mass_spring_damper_chain([1.0], [1.0], [0.1], actuated=[1])

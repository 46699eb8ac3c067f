"""The linearised input-output map G: against finite differences, as a transpose pair, and the
linearise-once products against the one-shot JVP/VJP."""

import numpy as np
import pytest
from conftest import smooth_signal

import philc
from philc import linearize
from philc.errors import InvalidArgumentError


@pytest.fixture(scope="module")
def coarse() -> philc.TimeGrid:
    return philc.TimeGrid(L=2.0, dt=5e-3)


def test_jvp_matches_central_differences(arm_system, coarse, rng) -> None:
    x0 = np.zeros(4)
    u = 0.5 * smooth_signal(coarse, rng, 2)
    du = smooth_signal(coarse, rng, 2)
    h = 1e-5
    fd = (
        linearize.output(arm_system, coarse, x0, u + h * du)
        - linearize.output(arm_system, coarse, x0, u - h * du)
    ) / (2 * h)
    gdu = linearize.jvp(arm_system, coarse, x0, u, du)
    # central differences: error O(h^2 |y'''|) plus rounding 1e-16/h; 1e-8 of |G du| covers both
    assert np.max(np.abs(fd - gdu)) <= 1e-8 * np.max(np.abs(gdu))


def test_linearization_products_equal_one_shot_products(arm_system, coarse, rng) -> None:
    x0 = np.array([0.1, -0.2, 0.0, 0.3])
    u = 0.5 * smooth_signal(coarse, rng, 2)
    du, w = smooth_signal(coarse, rng, 2), smooth_signal(coarse, rng, 2)
    lin = linearize.linearization(arm_system, coarse, x0, u)
    np.testing.assert_allclose(lin.y, linearize.output(arm_system, coarse, x0, u), atol=1e-15)
    gdu, gtw = lin.jvp(du), lin.vjp(w)
    # the same floating-point operations in another order at most: rounding only
    scale = np.max(np.abs(gdu))
    assert np.max(np.abs(gdu - linearize.jvp(arm_system, coarse, x0, u, du))) <= 1e-13 * scale
    scale = np.max(np.abs(gtw))
    assert np.max(np.abs(gtw - linearize.vjp(arm_system, coarse, x0, u, w))) <= 1e-13 * scale
    # transpose pair: <w, G du> = <G^T w, du> (Euclidean) to rounding
    lhs, rhs = float(np.vdot(w, gdu)), float(np.vdot(gtw, du))
    assert abs(lhs - rhs) <= 1e-12 * max(abs(lhs), 1e-300)


def test_linearization_refuses_bad_shapes(arm_system, coarse) -> None:
    with pytest.raises(InvalidArgumentError, match="`u`"):
        linearize.linearization(arm_system, coarse, np.zeros(4), np.zeros((3, 2)))


def test_step_jacobian_recurrences_equal_the_jax_products(arm_system, coarse, rng) -> None:
    """StepJacobians.jvp / .vjp (the forward and adjoint recurrences through every step's
    Jacobians) against JAX's JVP and VJP of the rollout: the same chain rule in another order,
    so rounding only (measured 7.7e-16 and 6.8e-16 relative; bound 1e-12). With dx0, the free
    response against the rollout from a start 2e-4 away: second order in the change (measured
    5.9e-6 relative; bound 1e-3)."""
    x0 = np.array([0.1, -0.2, 0.0, 0.3])
    u = 0.5 * smooth_signal(coarse, rng, 2)
    du, w = smooth_signal(coarse, rng, 2), smooth_signal(coarse, rng, 2)
    x = philc.simulate(arm_system, coarse, u, x0).x
    jac = linearize.step_jacobians(arm_system, coarse, x, u)
    want = linearize.jvp(arm_system, coarse, x0, u, du)
    assert np.max(np.abs(jac.jvp(du) - want)) <= 1e-12 * np.max(np.abs(want))
    want = linearize.vjp(arm_system, coarse, x0, u, w)
    assert np.max(np.abs(jac.vjp(w) - want)) <= 1e-12 * np.max(np.abs(want))
    dx = np.array([1e-4, -2e-4, 1e-4, 0.0])
    moved = linearize.output(arm_system, coarse, x0 + dx, u) - linearize.output(
        arm_system, coarse, x0, u
    )
    free = jac.jvp(None, dx)
    assert np.max(np.abs(moved - free)) <= 1e-3 * np.max(np.abs(moved))

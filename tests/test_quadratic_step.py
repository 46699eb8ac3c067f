"""The exact linearised quadratic step (norm-optimal ILC's direct solver): the cost Hessians as
sparse matrices, the step Jacobians against the dense G of JAX, the KKT solve against a dense
solve of the normal equation, and the law's two solvers against each other."""

from dataclasses import dataclass, field

import numpy as np
import pytest
import scipy.sparse as sp
from conftest import smooth_signal

import philc
from philc import Cost, InputEnergy, TimeSymmetry, Tracking, ViaPoints, linearize, quadratic_step
from philc.errors import InvalidArgumentError
from philc.laws import NormOptimalLaw
from philc.quadratic_step import minimize_linearized


@dataclass(frozen=True, eq=False)
class _Smoothness:
    """A user's term without matrices: 1/2 k |D y|^2, D the forward difference (probed)."""

    k: float = 3.0
    name: str = field(default="smooth", init=False)

    def value(self, grid, u, y):
        return 0.5 * self.k * float(np.sum(np.diff(y, axis=0) ** 2))

    def grad_y(self, grid, u, y):
        return self.hess_y(y) / grid.weights[:, None]

    def grad_u(self, grid, u, y):
        return np.zeros_like(u)

    def hess_y(self, v):
        d = np.diff(v, axis=0)
        out = np.zeros_like(v)
        out[:-1] -= d
        out[1:] += d
        return self.k * out

    def hess_u(self, v):
        return np.zeros_like(v)


def _terms(g):
    ref = np.stack([np.sin(g.t), np.cos(g.t)], axis=1)
    F = philc.signals.window(g, [0.3 * g.L, 0.7 * g.L], 0.05)
    return [Tracking(ref, 2.0), ViaPoints(ref, F, 50.0), TimeSymmetry(7.0), InputEnergy(0.3)]


def test_hessian_matrices_apply_as_hess_y_and_hess_u(rng):
    g = philc.TimeGrid(1.0, 0.05)
    cost = Cost(*_terms(g), _Smoothness())
    hy, hu = cost.hess_matrices(g.n_nodes, 2)
    for _ in range(3):
        v = rng.standard_normal((g.n_nodes, 2))
        # the same products (sums of at most three terms per entry): rounding only
        np.testing.assert_allclose((hy @ v.ravel()).reshape(v.shape), cost.hess_y(v), atol=1e-12)
        np.testing.assert_allclose((hu @ v.ravel()).reshape(v.shape), cost.hess_u(v), atol=1e-12)
    for term in _terms(g):  # each term's own matrix is the one probing its action gives
        own = Cost(term).hess_matrices(g.n_nodes, 2)
        probed = philc.costs.cost._probe_matrix(term.hess_y, g.n_nodes, 2)
        np.testing.assert_array_equal(own[0].toarray(), probed.toarray())
    with pytest.raises(InvalidArgumentError, match="`n_nodes` must be a positive integer"):
        cost.hess_matrices(0, 2)


def _dense_G(system, g, x0, u):
    """G column by column from JAX's tangent pass through the XLA rollout."""
    lin = linearize.linearization(system, g, x0, u)
    cols = []
    for j in range(u.size):
        e = np.zeros(u.size)
        e[j] = 1.0
        cols.append(lin.jvp(e.reshape(u.shape)).ravel())
    return np.stack(cols, axis=1)


def _G_from_steps(jac):
    """G from the step Jacobians by the recursion of their definition (a dense reference)."""
    steps, n, _ = jac.A.shape
    nodes, m = jac.C.shape[:2]
    T = np.zeros((n, nodes * m))  # d x_k / d u
    G = np.zeros((nodes * m, nodes * m))
    for k in range(nodes):
        G[k * m : (k + 1) * m] = jac.C[k] @ T
        G[k * m : (k + 1) * m, k * m : (k + 1) * m] += jac.D[k]
        if k < steps:
            T = jac.A[k] @ T
            T[:, k * m : (k + 1) * m] += jac.B0[k]
            T[:, (k + 1) * m : (k + 2) * m] += jac.B1[k]
    return G


def test_step_jacobians_give_jaxs_G(arm_system, rng):
    g = philc.TimeGrid(1.0, 0.02)
    x0 = np.array([0.1, -0.2, 0.0, 0.3])
    u = 0.5 * smooth_signal(g, rng, 2)
    x = philc.simulate(arm_system, g, u, x0).x
    jac = linearize.step_jacobians(arm_system, g, x, u)
    assert jac.A.shape == (g.n_steps, 4, 4) and jac.D.shape == (g.n_nodes, 2, 2)
    G = _G_from_steps(jac)
    ref = _dense_G(arm_system, g, x0, u)
    # the chain rule of the same RK4 step, in another order (and the trajectory from C, not
    # XLA, which agree to rounding): 1e-11 of G's largest entry
    assert np.max(np.abs(G - ref)) <= 1e-11 * np.max(np.abs(ref))


@pytest.mark.parametrize("case", ["tracking", "via-points + symmetry + energy"])
def test_kkt_solve_is_the_dense_normal_equations_solution(arm_system, rng, case):
    g = philc.TimeGrid(1.0, 0.02)
    x0 = np.zeros(4)
    u = 0.3 * smooth_signal(g, rng, 2)
    terms = _terms(g)
    cost = Cost(terms[0]) if case == "tracking" else Cost(*terms[1:], _Smoothness())
    x = philc.simulate(arm_system, g, u, x0).x
    y = philc.simulate(arm_system, g, u, x0).y
    jac = linearize.step_jacobians(arm_system, g, x, u)
    hy, hu = cost.hess_matrices(g.n_nodes, 2)
    w = np.repeat(g.weights, 2)
    r = 1e-3
    P = np.diag(w) @ hy.toarray()  # W H_y
    S = np.diag(w) @ hu.toarray() + r * np.diag(w)
    W = g.weights[:, None]
    py, pu = W * cost.grad_y(g, u, y), W * cost.grad_u(g, u, y)
    du = minimize_linearized(jac, sp.csr_matrix(P), sp.csr_matrix(S), py, pu)
    G = _dense_G(arm_system, g, x0, u)
    M = G.T @ P @ G + S
    ref = np.linalg.solve(M, -(G.T @ py.ravel() + pu.ravel())).reshape(u.shape)
    # both solve M du = b to rounding amplified by M's condition number (measured ~1e4-1e5):
    # 1e-9 of |du|
    assert np.linalg.norm(du - ref) <= 1e-9 * np.linalg.norm(ref)
    blocks = quadratic_step._node_blocks(sp.csr_matrix(P), g.n_nodes, 2)
    assert (blocks is not None) == (case == "tracking")  # the band of node blocks, or sparse
    split = quadratic_step.node_blocks(sp.csr_matrix(P), sp.csr_matrix(S), g.n_nodes, 2)
    again = minimize_linearized(jac, sp.csr_matrix(P), sp.csr_matrix(S), py, pu, blocks=split)
    np.testing.assert_array_equal(again, du)  # split once by the caller: the same step
    general = quadratic_step._minimize_sparse(jac, sp.csr_matrix(P), sp.csr_matrix(S), py, pu)
    assert np.linalg.norm(general - ref) <= 1e-9 * np.linalg.norm(ref)


def test_norm_optimal_direct_and_cg_take_the_same_step(arm_system, rng):
    g = philc.TimeGrid(1.0, 0.02)
    ref = 0.3 * smooth_signal(g, rng, 2)
    cost = Cost(Tracking(ref), TimeSymmetry(2.0))
    u = 0.3 * smooth_signal(g, rng, 2)
    x0 = np.zeros(4)
    y = philc.simulate(arm_system, g, u, x0).y
    trial = philc.Trial(0.0, g.t, u, y)
    direct = NormOptimalLaw(cost, g, arm_system, 1e-4, x0)
    cg = NormOptimalLaw(cost, g, arm_system, 1e-4, x0, rtol=1e-13, maxiter=5000, solver="cg")
    du_direct, it, ok = direct.solve(direct.init(u), trial)
    du_cg, it_cg, ok_cg = cg.solve(cg.init(u), trial)
    assert (it, ok) == (0, True) and ok_cg and it_cg > 10
    # CG to rtol 1e-13 of the residual; the step to ~cond * 1e-13: 1e-8 of |du|
    assert np.linalg.norm(du_direct - du_cg) <= 1e-8 * np.linalg.norm(du_cg)
    with pytest.raises(InvalidArgumentError, match='`solver` must be "direct" or "cg"'):
        NormOptimalLaw(cost, g, arm_system, 1e-4, x0, solver="lu")

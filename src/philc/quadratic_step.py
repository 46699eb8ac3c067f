r"""The exact minimiser of a quadratic cost of the linearised model, by one sparse solve.

For the linearisation :math:`\delta y = G\,\delta u` of a model along a trajectory (its step
Jacobians, :class:`philc.linearize.StepJacobians`) and a quadratic

.. math::

    q(\delta u) = \tfrac12\,\delta y^\top P\,\delta y + p_y^\top \delta y
                + \tfrac12\,\delta u^\top S\,\delta u + p_u^\top \delta u,

the minimiser solves :math:`(G^\top P G + S)\,\delta u = -(G^\top p_y + p_u)`. G is dense and
lower block triangular ((N + 1)m square), but the problem is sparse in the states: with
:math:`z = (\delta x_k, \delta u_k)_{k = 0..N}` and the step equations as constraints,
:math:`E z = 0` (:math:`\delta x_0 = 0`,
:math:`\delta x_{k+1} - A_k\delta x_k - B^0_k\delta u_k - B^1_k\delta u_{k+1} = 0`), it is the
equality-constrained quadratic programme with the KKT system

.. math::

    \begin{pmatrix} Q & E^\top \\ E & 0 \end{pmatrix}
    \begin{pmatrix} z \\ \lambda \end{pmatrix}
    = -\begin{pmatrix} g \\ 0 \end{pmatrix},
    \qquad Q = J^\top P J + \Pi^\top S\,\Pi,\quad g = J^\top p_y + \Pi^\top p_u,

J the output map :math:`\delta y_k = C_k\delta x_k + D_k\delta u_k` and Π the selection of
the inputs. Its unknowns are ordered in time (:math:`\delta x_k, \delta u_k, \lambda_k` node by
node), so its matrix has :math:`O(N(2n + m)^2)` non-zeros in a band of :math:`2(2n + m) - 1`
diagonals, plus P's couplings across time (the time-symmetry term couples node k with node
N − k). A band of at most :data:`BAND_LIMIT` diagonals is factorised by LAPACK's band LU with
partial pivoting (:func:`scipy.linalg.solve_banded`), a wider matrix by SuperLU with the COLAMD
ordering (:func:`scipy.sparse.linalg.splu`). Eliminating z and λ gives the equation above, so
the result is the exact minimiser (to the rounding of the factorisation), where a
matrix-free conjugate-gradient solve of the same equation stops at its tolerance.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.linalg import solve_banded
from scipy.sparse.linalg import splu

from .errors import SimulationError
from .linearize import StepJacobians

__all__ = ["minimize_linearized"]


def _blocks(rows: np.ndarray, cols: np.ndarray, vals: np.ndarray) -> tuple:
    """COO triplets of a stack of dense blocks: ``vals[i]`` at row offsets ``rows[i]`` and
    column offsets ``cols[i]``."""
    k, r, c = vals.shape
    ri = np.broadcast_to(rows[:, None, None] + np.arange(r)[None, :, None], (k, r, c))
    ci = np.broadcast_to(cols[:, None, None] + np.arange(c)[None, None, :], (k, r, c))
    return ri.ravel(), ci.ravel(), vals.ravel()


def _matrix(parts: list[tuple], shape: tuple[int, int]) -> sp.csr_matrix:
    rows, cols, vals = (np.concatenate(a) for a in zip(*parts, strict=True))
    return sp.csr_matrix((vals, (rows, cols)), shape=shape)


def minimize_linearized(
    jac: StepJacobians,
    P: sp.spmatrix,
    S: sp.spmatrix,
    p_y: np.ndarray,
    p_u: np.ndarray,
) -> np.ndarray:
    r"""The :math:`\delta u` that minimises the quadratic q above, exactly.

    Parameters
    ----------
    jac : StepJacobians
        The linearisation (N steps, n states, m inputs).
    P, S : sparse matrices ((N + 1)m square)
        The quadratic's Hessians in :math:`\delta y` and :math:`\delta u`, on signals
        flattened node-major (entry k m + c is node k, channel c); symmetric, with
        :math:`G^\top P G + S` positive definite.
    p_y, p_u : ndarray (N + 1, m)
        The linear terms.

    Returns
    -------
    ndarray (N + 1, m)

    Raises
    ------
    SimulationError
        If the KKT matrix is singular (:math:`G^\top P G + S` is not positive definite).
    """
    A, B0, B1, C, D = jac.A, jac.B0, jac.B1, jac.C, jac.D
    steps, n, _ = A.shape
    nodes, m = C.shape[0], C.shape[1]
    nb = 2 * n + m  # unknowns per node, in time order: dx_k (n), du_k (m), lambda_k (n)
    size = nodes * nb
    k = np.arange(nodes)
    xu = (k[:, None] * nb + np.arange(n + m)).ravel()  # (dx_k, du_k) of every node
    ui = (k[:, None] * nb + n + np.arange(m)).ravel()  # du_k
    # J: dy_k = C_k dx_k + D_k du_k
    J = _matrix([_blocks(k * m, k * nb, np.concatenate([C, D], axis=2))], (nodes * m, size))
    pick = sp.csr_matrix((np.ones(nodes * m), (ui, np.arange(nodes * m))), shape=(size, nodes * m))
    Q = J.T @ sp.csr_matrix(P) @ J + pick @ sp.csr_matrix(S) @ pick.T
    g = J.T @ np.asarray(p_y, dtype=float).ravel() + pick @ np.asarray(p_u, dtype=float).ravel()
    # E (rows lambda_k): dx_0 = 0; dx_{k+1} - A_k dx_k - B0_k du_k - B1_k du_{k+1} = 0
    s = np.arange(steps)
    lam = n + m
    row = (s + 1) * nb + lam
    parts = [
        (lam + np.arange(n), np.arange(n), np.ones(n)),
        (
            (row[:, None] + np.arange(n)).ravel(),
            ((s + 1)[:, None] * nb + np.arange(n)).ravel(),
            np.ones(steps * n),
        ),
        _blocks(row, s * nb, -A),
        _blocks(row, s * nb + n, -B0),
        _blocks(row, (s + 1) * nb + n, -B1),
    ]
    E = _matrix(parts, (size, size))
    K = (Q + E + E.T).tocoo()
    rhs = np.zeros(size)
    rhs[xu] = -g[xu]
    z = _solve(K, rhs)
    return z[ui].reshape(nodes, m)


#: The widest band (sub- or super-diagonals) solved as a band; wider: sparse LU.
BAND_LIMIT = 64


def _solve(K: sp.coo_matrix, rhs: np.ndarray) -> np.ndarray:
    """``K z = rhs``: as a band matrix (LAPACK gbsv, partial pivoting) when its couplings are
    local in time (the unknowns are in time order, so a cost without couplings across time
    — tracking, via-points, input energy — gives a band of 2(2n + m) - 1), else by SuperLU."""
    keep = K.data != 0
    r, c, v = K.row[keep], K.col[keep], K.data[keep]
    lower = int(np.max(r - c, initial=0))
    upper = int(np.max(c - r, initial=0))
    try:
        if max(lower, upper) <= BAND_LIMIT:
            ab = np.zeros((lower + upper + 1, K.shape[0]))
            np.add.at(ab, (upper + r - c, c), v)
            return solve_banded((lower, upper), ab, rhs, check_finite=False)
        return splu(sp.csc_matrix((v, (r, c)), shape=K.shape), permc_spec="COLAMD").solve(rhs)
    except (RuntimeError, np.linalg.LinAlgError) as exc:  # "exactly singular"
        raise SimulationError(f"the linearised quadratic has no unique minimiser ({exc})") from None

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
the inputs. Its matrix has :math:`O(N(n + m)^2)` non-zeros (a band, plus P's couplings: the
time-symmetry term's node k with node N − k) and is factorised by SuperLU with the COLAMD
ordering (:func:`scipy.sparse.linalg.splu`). Eliminating z and λ gives the equation above, so
the result is the exact minimiser (to the rounding of the factorisation), where a
matrix-free conjugate-gradient solve of the same equation stops at its tolerance.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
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
    nv = n + m  # variables per node: (dx_k, du_k)
    size = nodes * nv
    k = np.arange(nodes)
    # J: dy_k = C_k dx_k + D_k du_k
    J = _matrix([_blocks(k * m, k * nv, np.concatenate([C, D], axis=2))], (nodes * m, size))
    pick = sp.csr_matrix(
        (np.ones(nodes * m), ((k[:, None] * nv + n + np.arange(m)).ravel(), np.arange(nodes * m))),
        shape=(size, nodes * m),
    )
    Q = J.T @ sp.csr_matrix(P) @ J + pick @ sp.csr_matrix(S) @ pick.T
    g = J.T @ np.asarray(p_y, dtype=float).ravel() + pick @ np.asarray(p_u, dtype=float).ravel()
    # E: dx_0 = 0; dx_{k+1} - A_k dx_k - B0_k du_k - B1_k du_{k+1} = 0 (rows n + k n)
    s = np.arange(steps)
    row = n + s * n
    parts = [
        (np.arange(n), np.arange(n), np.ones(n)),
        (
            (row[:, None] + np.arange(n)).ravel(),
            ((s + 1)[:, None] * nv + np.arange(n)).ravel(),
            np.ones(steps * n),
        ),
        _blocks(row, s * nv, -A),
        _blocks(row, s * nv + n, -B0),
        _blocks(row, (s + 1) * nv + n, -B1),
    ]
    E = _matrix(parts, (nodes * n, size))
    K = sp.bmat([[Q, E.T], [E, None]], format="csc")
    rhs = np.concatenate([-g, np.zeros(nodes * n)])
    try:
        z = splu(K, permc_spec="COLAMD").solve(rhs)
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise SimulationError(f"the linearised quadratic has no unique minimiser ({exc})") from None
    return z[:size].reshape(nodes, nv)[:, n:]

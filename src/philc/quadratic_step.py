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
the inputs. Its unknowns are ordered in time, so its matrix is a band plus P's couplings
across time (the time-symmetry term couples node k with node N − k):

* a quadratic without couplings across nodes (tracking, via-points, input energy: P and S
  block diagonal) is assembled block by block straight into LAPACK band storage, the unknowns
  ordered :math:`\lambda_0, (\delta x_k, \delta u_k, \lambda_{k+1})_k`, which gives a band of
  :math:`2n + m - 1` sub- and super-diagonals, and solved by band LU with partial pivoting
  (LAPACK's ``gbsv``, :func:`scipy.linalg.lapack.dgbsv`);
* any other is assembled as a sparse matrix and factorised by SuperLU with the COLAMD
  ordering (:func:`scipy.sparse.linalg.splu`).

Eliminating z and λ gives the equation above, so the result is the exact minimiser (to the
rounding of the factorisation), where a matrix-free conjugate-gradient solve of the same
equation stops at its tolerance.
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.sparse as sp
from scipy.linalg.lapack import dgbsv
from scipy.sparse.linalg import splu

from .errors import SimulationError
from .linearize import StepJacobians

__all__ = ["minimize_linearized", "node_blocks"]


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
    blocks: tuple[np.ndarray, np.ndarray] | None = None,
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
    p_y, p_u : ndarray (N + 1, m), or (k, N + 1, m) for k right-hand sides
        The linear terms (a stack of k: k minimisers from one factorisation).
    blocks : (Pb, Sb), optional
        :func:`node_blocks` of P and S, for a caller that solves with the same Hessians many
        times (split here when not given).

    Returns
    -------
    ndarray (N + 1, m), or (k, N + 1, m) for stacked linear terms

    Raises
    ------
    SimulationError
        If the KKT matrix is singular (:math:`G^\top P G + S` is not positive definite).
    """
    p_y, p_u = np.asarray(p_y, dtype=float), np.asarray(p_u, dtype=float)
    if p_u.ndim == 3 or p_y.ndim == 3:
        k = max(p_u.shape[0] if p_u.ndim == 3 else 1, p_y.shape[0] if p_y.ndim == 3 else 1)
        p_y = np.broadcast_to(p_y, (k, *p_y.shape[-2:]))
        p_u = np.broadcast_to(p_u, (k, *p_u.shape[-2:]))
    if blocks is None:
        blocks = node_blocks(P, S, jac.C.shape[0], jac.C.shape[1])
    if blocks is not None:
        return _minimize_blocks(jac, *blocks, p_y, p_u)
    return _minimize_sparse(jac, P, S, p_y, p_u)


def node_blocks(
    P: sp.spmatrix, S: sp.spmatrix, n_nodes: int, m: int
) -> tuple[np.ndarray, np.ndarray] | None:
    """P's and S's (m, m) diagonal blocks, each (n_nodes, m, m), when neither couples two
    nodes (the band path of :func:`minimize_linearized`); else None."""
    Pb, Sb = _node_blocks(P, n_nodes, m), _node_blocks(S, n_nodes, m)
    return None if Pb is None or Sb is None else (Pb, Sb)


def _node_blocks(M: sp.spmatrix, nodes: int, m: int) -> np.ndarray | None:
    """M's (m, m) diagonal blocks, (nodes, m, m), when it couples no two nodes; else None."""
    coo = sp.csr_matrix(M).tocoo()
    r, c = coo.row, coo.col
    if np.any(r // m != c // m):
        return None
    blocks = np.zeros((nodes, m, m))
    blocks[r // m, r % m, c % m] = coo.data
    return blocks


@functools.lru_cache(maxsize=16)
def _band_indices(nodes: int, n: int, m: int) -> tuple[np.ndarray, ...]:
    r"""The order of the unknowns and where the KKT matrix's entries go in band storage.

    Order: :math:`\lambda_0`, then node by node :math:`(\delta x_k, \delta u_k,
    \lambda_{k+1})` (no :math:`\lambda_{N+1}`): every coupling is within a node's block or
    between :math:`\lambda_{k+1}` and node k + 1's first n + m unknowns, so the band has
    :math:`2n + m - 1` sub- and super-diagonals. Returned: the flat positions, in ``gbsv``'s
    band array (Fortran order), of the blocks Q_k (node k's (dx, du) square), of
    :math:`\lambda_{k+1}` against node k's (dx, du) and against node k + 1's (each also
    mirrored), of :math:`\lambda_0` against dx_0, and the positions of (dx_k, du_k) and of
    du_k in the solution.
    """
    nb, nxu = 2 * n + m, n + m
    band = nb - 1
    off = n + np.arange(nodes) * nb  # where node k's dx_k starts
    lam = off[:-1] + nxu  # lambda_{k+1}, k < N
    i, j = np.meshgrid(np.arange(nxu), np.arange(nxu), indexing="ij")
    q = (off[:, None, None] + i, off[:, None, None] + j)
    li, lj = np.meshgrid(np.arange(n), np.arange(nxu), indexing="ij")
    own = (lam[:, None, None] + li, off[:-1, None, None] + lj)  # lambda_{k+1} x (dx_k, du_k)
    nxt = (lam[:, None, None] + li, off[1:, None, None] + lj)  # lambda_{k+1} x node k + 1
    first = (np.arange(n), n + np.arange(n))  # lambda_0 x dx_0

    shape = (3 * band + 1, nodes * nb)  # gbsv's layout: kl spare rows on top, Fortran order

    def at(rc: tuple) -> np.ndarray:  # flat positions in that array
        r, c = (np.ravel(x) for x in rc)
        return np.ravel_multi_index((2 * band + r - c, c), shape, order="F")

    xu = (off[:, None] + np.arange(nxu)).ravel()
    ui = (off[:, None] + n + np.arange(m)).ravel()
    parts = [at(q), at(own), at(own[::-1]), at(nxt), at(nxt[::-1]), at(first), at(first[::-1])]
    return (*parts, xu, ui)


def _minimize_blocks(
    jac: StepJacobians, Pb: np.ndarray, Sb: np.ndarray, p_y: np.ndarray, p_u: np.ndarray
) -> np.ndarray:
    """The KKT system of a quadratic without couplings across nodes, assembled block by
    block straight into band storage (no sparse matrices), in the order of
    :func:`_band_indices`."""
    A, B0, B1, C, D = jac.A, jac.B0, jac.B1, jac.C, jac.D
    steps, n, _ = A.shape
    nodes, m = C.shape[0], C.shape[1]
    nb = 2 * n + m
    band = nb - 1
    Mk = np.concatenate([C, D], axis=2)  # (nodes, m, n + m): dy_k = M_k (dx_k, du_k)
    Q = np.matmul(Mk.transpose(0, 2, 1), np.matmul(Pb, Mk))  # M_k^T P_k M_k
    Q[:, n:, n:] += Sb
    own = -np.concatenate([A, B0], axis=2)  # lambda_{k+1}: -A_k dx_k - B0_k du_k ...
    nxt = np.concatenate(
        [np.broadcast_to(np.eye(n), (steps, n, n)), -B1], axis=2
    )  # + dx_{k+1} - B1_k du_{k+1}
    idx = _band_indices(nodes, n, m)
    ab = np.zeros((3 * band + 1, nodes * nb), order="F")  # LAPACK's layout: no copy
    flat = ab.reshape(-1, order="F")  # a view
    values = [Q, own, own, nxt, nxt, np.ones(n), np.ones(n)]  # each coupling and its mirror
    for where, v in zip(idx[:-2], values, strict=True):
        flat[where] = np.ravel(v)
    xu, ui = idx[-2], idx[-1]
    batch = p_u.ndim == 3
    py, pu = p_y.reshape(-1, nodes, m), p_u.reshape(-1, nodes, m)
    g = np.einsum("kai,bka->bki", Mk, py)
    g[:, :, n:] += pu
    rhs = np.zeros((nodes * nb, g.shape[0]), order="F")
    rhs[xu] = -g.reshape(g.shape[0], -1).T
    # LAPACK's band LU (gbsv) itself: scipy's solve_banded copies the band into this layout
    # and took 3.0 ms where the call takes 1.1 ms (4010 unknowns, measured)
    _, _, z, info = dgbsv(band, band, ab, rhs, overwrite_ab=True, overwrite_b=True)
    if info > 0:
        raise SimulationError(
            "the linearised quadratic has no unique minimiser (its KKT matrix is singular)"
        )
    out = z[ui].T.reshape(-1, nodes, m)
    return out if batch else out[0]


def _minimize_sparse(
    jac: StepJacobians, P: sp.spmatrix, S: sp.spmatrix, p_y: np.ndarray, p_u: np.ndarray
) -> np.ndarray:
    """The KKT system assembled as a sparse matrix (any couplings across nodes), for SuperLU."""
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
    batch = p_u.ndim == 3
    py, pu = p_y.reshape(-1, nodes * m).T, p_u.reshape(-1, nodes * m).T
    g = J.T @ py + pick @ pu  # (size, k)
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
    rhs = np.zeros_like(g)
    rhs[xu] = -g[xu]
    z = _solve(K, rhs)
    out = z[ui].T.reshape(-1, nodes, m)
    return out if batch else out[0]


def _solve(K: sp.coo_matrix, rhs: np.ndarray) -> np.ndarray:
    """``K z = rhs`` by SuperLU with the COLAMD ordering."""
    try:
        return splu(K.tocsc(), permc_spec="COLAMD").solve(rhs)
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise SimulationError(f"the linearised quadratic has no unique minimiser ({exc})") from None

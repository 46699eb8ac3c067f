r"""PD pre-feedback as a generalised canonical transformation.

For a mechanical port-Hamiltonian system with :math:`x = (q, p)`,
:math:`J = \begin{pmatrix} 0 & I \\ -I & 0 \end{pmatrix}`, dissipation only on p, and the input
entering as a generalised force (:math:`H(x, u) = H_0(x) - q^\top u`), the pre-feedback

.. math:: u = \bar u - K_P (q - q_r) - K_D \dot q + \partial V/\partial q^\top

(setpoint :math:`q_r`, zero by default; the last term is gravity compensation) gives again a
port-Hamiltonian system in the new input :math:`\bar u`:

.. math::

    H_{cl}(x, \bar u) = H(x, \bar u) + \tfrac12 (q - q_r)^\top K_P (q - q_r) - V(q), \qquad
    R_{cl} = R + \begin{pmatrix} 0 & 0 \\ 0 & K_D \end{pmatrix},

with the same J and the same output y = q (Section IV of the paper). :math:`K_D` enters R because
:math:`\dot q = \partial H / \partial p^\top`.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError, StructureError
from .porthamiltonian import STRUCTURE_RTOL, PortHamiltonianSystem

__all__ = ["pd_feedback", "gain_matrix"]


def gain_matrix(name: str, value: object, n: int) -> np.ndarray:
    """A symmetric PSD gain as an (n, n) matrix from a scalar, a vector (diagonal) or a matrix."""
    arr = v.finite_array(name, value)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.ndim == 1:
        if arr.shape != (n,):
            raise InvalidArgumentError(
                f"`{name}` must have {n} diagonal entries; got {arr.shape[0]}"
            )
        arr = np.diag(arr)
    if arr.shape != (n, n):
        raise InvalidArgumentError(
            f"`{name}` must be a scalar, a vector of {n} or an ({n}, {n}) matrix; got shape {arr.shape}"
        )
    if np.max(np.abs(arr - arr.T)) > STRUCTURE_RTOL * max(1.0, np.max(np.abs(arr))):
        raise InvalidArgumentError(f"`{name}` must be symmetric")
    if np.min(np.linalg.eigvalsh(arr)) < -STRUCTURE_RTOL * max(1.0, np.max(np.abs(arr))):
        raise InvalidArgumentError(
            f"`{name}` must be non-negative (positive semi-definite); got eigenvalues "
            f"{np.linalg.eigvalsh(arr).round(6).tolist()}"
        )
    return arr


def _check_mechanical(system: PortHamiltonianSystem) -> int:
    n, m = system.n_states, system.n_inputs
    if n != 2 * m:
        raise StructureError(
            f"PD pre-feedback needs x = (q, p) with one input per q: n_states = 2 n_inputs; "
            f"got n_states={n}, n_inputs={m}"
        )
    canonical = np.block([[np.zeros((m, m)), np.eye(m)], [-np.eye(m), np.zeros((m, m))]])
    if np.max(np.abs(system.J - canonical)) > STRUCTURE_RTOL:
        raise StructureError("PD pre-feedback needs the canonical J = [[0, I], [-I, 0]]")
    if np.max(np.abs(system.R[:m, :])) > STRUCTURE_RTOL:
        raise StructureError("PD pre-feedback needs dissipation on p only (R[:m, :] = 0)")
    # The input must be a generalised force on q: d2H/du dx = [-I, 0], d2H/du2 = 0.
    rng = np.random.default_rng(0)
    for x, u in ((np.zeros(n), np.zeros(m)), (rng.normal(size=n), rng.normal(size=m))):
        hess = system.hessian_at(x, u)
        coupling = hess[n:, :n]
        want = np.hstack([-np.eye(m), np.zeros((m, m))])
        if np.max(np.abs(coupling - want)) > 1e-8 or np.max(np.abs(hess[n:, n:])) > 1e-8:
            raise StructureError(
                "PD pre-feedback needs the input to enter as a generalised force, "
                "H(x, u) = H0(x) - q^T u"
            )
    return m


def pd_feedback(
    system: PortHamiltonianSystem,
    KP: object,
    KD: object,
    potential: Callable[[jax.Array], jax.Array] | None = None,
    setpoint: object | None = None,
) -> PortHamiltonianSystem:
    r"""Close the loop :math:`u = \bar u - K_P (q - q_r) - K_D \dot q + \partial V / \partial q^\top`.

    Parameters
    ----------
    system : PortHamiltonianSystem
        A mechanical system (see the module docstring for the structure it must have).
    KP, KD : float, array_like (n_dof,) or (n_dof, n_dof)
        Symmetric positive semi-definite stiffness and damping gains.
    potential : callable, optional
        The potential energy V(q) to cancel (gravity compensation); None for none.
    setpoint : array_like (n_dof,), optional
        The PD setpoint :math:`q_r` (zero when None): with K_P > 0 and no other potential,
        the closed loop rests at q = q_r.

    Returns
    -------
    PortHamiltonianSystem
        The closed loop with :math:`H_{cl} = H + \tfrac12 (q - q_r)^\top K_P (q - q_r) - V(q)` and
        :math:`R_{cl} = R + \operatorname{diag}(0, K_D)`, input :math:`\bar u`, output y = q.

    Examples
    --------
    >>> arm = TwoLinkArm()
    >>> closed = pd_feedback(arm.open_loop(), KP=[20.0, 10.0], KD=[12.0, 3.5])
    >>> closed.n_states, closed.n_inputs
    (4, 2)
    >>> x = np.array([0.1, -0.2, 0.3, 0.0])
    >>> bool(np.allclose(closed.dynamics(x, np.zeros(2)), arm.closed_loop().dynamics(x, np.zeros(2))))
    True
    """
    _check_mechanical(system)
    return _closed_loop(
        system.hamiltonian, system.J, system.R, system.name, KP, KD, potential, setpoint
    )


def _closed_loop(  # noqa: PLR0913
    base: Callable[[jax.Array, jax.Array], jax.Array],
    J: np.ndarray,
    R: np.ndarray,
    name: str,
    KP: object,
    KD: object,
    potential: Callable[[jax.Array], jax.Array] | None = None,
    setpoint: object | None = None,
) -> PortHamiltonianSystem:
    """:func:`pd_feedback` of the mechanical system (``base`` = H(x, u), J, R) without
    building and checking it: for a model whose structure is known (philc's arms), so that a
    new plant traces only its closed loop's Hamiltonian. The closed loop is the same system,
    its numbers the same bit for bit."""
    m = J.shape[0] // 2
    kp = gain_matrix("KP", KP, m)
    kd = gain_matrix("KD", KD, m)
    diagonal = bool(np.all(kp == np.diag(np.diag(kp))))
    kp_diag = np.diag(kp).copy()
    qr = np.zeros(m) if setpoint is None else v.finite_array("setpoint", setpoint, (m,))
    shifted = bool(np.any(qr != 0.0))

    def stiffness(q: jax.Array) -> jax.Array:
        # elementwise for a diagonal KP: one fused kernel instead of two small dots
        return 0.5 * jnp.sum(kp_diag * q * q) if diagonal else 0.5 * q @ (kp @ q)

    def hamiltonian(x: jax.Array, u: jax.Array) -> jax.Array:
        q = x[:m]
        h = base(x, u) + stiffness(q - qr if shifted else q)
        return h - potential(q) if potential is not None else h

    R_cl = R + np.block([[np.zeros((m, m)), np.zeros((m, m))], [np.zeros((m, m)), kd]])
    return PortHamiltonianSystem(hamiltonian, J, R_cl, 2 * m, m, name=f"{name} + PD")

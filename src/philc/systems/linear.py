r"""Linear port-Hamiltonian systems: :math:`H(x, u) = \tfrac12 x^\top Q x - u^\top G^\top x`.

Then :math:`\dot x = (J - R)(Q x - G u)` and :math:`y = G^\top x`. Mass–spring–damper systems
have :math:`x = (q, p)`, :math:`Q = \operatorname{diag}(K, M^{-1})`, :math:`G = (B; 0)`, so they
satisfy Theorem 1 with :math:`T = \operatorname{diag}(I, -I)` at every state: their
gradient-by-experiment is exact.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError, StructureError
from .porthamiltonian import STRUCTURE_RTOL, PortHamiltonianSystem

__all__ = ["linear_port_hamiltonian", "mass_spring_damper", "mass_spring_damper_chain"]


def linear_port_hamiltonian(
    Q: object, J: object, R: object, G: object, name: str = "linear port-Hamiltonian system"
) -> PortHamiltonianSystem:
    r"""The linear system with :math:`H = \tfrac12 x^\top Q x - u^\top G^\top x`.

    Parameters
    ----------
    Q : array_like (n, n)
        Symmetric energy matrix.
    J, R : array_like (n, n)
        Structure and dissipation matrices.
    G : array_like (n, m)
        Input matrix; the output is :math:`y = G^\top x`.

    Examples
    --------
    >>> system = linear_port_hamiltonian(
    ...     Q=np.diag([4.0, 1.0]), J=[[0.0, 1.0], [-1.0, 0.0]], R=np.diag([0.0, 0.5]), G=[[1.0], [0.0]]
    ... )
    >>> system.n_states, system.n_inputs
    (2, 1)
    >>> np.asarray(system.output(np.array([0.2, 0.0]), np.zeros(1)))   # y = G^T Q x
    array([0.2])
    """
    Qa = v.finite_array("Q", Q, (None, None))
    Ga = v.finite_array("G", G, (None, None))
    n, m = Ga.shape
    if Qa.shape != (n, n):
        raise StructureError(
            f"`Q` must have shape ({n}, {n}) to match `G` {Ga.shape}; got {Qa.shape}"
        )
    if np.max(np.abs(Qa - Qa.T)) > STRUCTURE_RTOL * max(1.0, np.max(np.abs(Qa))):
        raise StructureError("`Q` must be symmetric")
    Qj, Gj = jnp.asarray(Qa), jnp.asarray(Ga)

    def hamiltonian(x: jax.Array, u: jax.Array) -> jax.Array:
        return 0.5 * x @ Qj @ x - u @ (Gj.T @ x)

    return PortHamiltonianSystem(hamiltonian, np.asarray(J), np.asarray(R), n, m, name=name)


def mass_spring_damper(
    mass: float = 1.0, stiffness: float = 1.0, damping: float = 0.1
) -> PortHamiltonianSystem:
    r"""One mass on a spring and a damper to ground, force input, position output.

    :math:`x = (q, p)`, :math:`H = p^2 / 2m + k q^2 / 2 - q u`,
    :math:`J = \begin{pmatrix} 0 & 1 \\ -1 & 0 \end{pmatrix}`, :math:`R = \operatorname{diag}(0, c)`.

    Examples
    --------
    >>> system = mass_spring_damper(mass=2.0, stiffness=8.0, damping=0.4)
    >>> system.n_states, system.n_inputs
    (2, 1)
    >>> float(system.hamiltonian(np.array([0.5, 0.0]), np.zeros(1)))   # 1/2 k q^2
    1.0
    """
    return mass_spring_damper_chain([mass], [stiffness], [damping])


def mass_spring_damper_chain(
    masses: Sequence[float],
    stiffnesses: Sequence[float],
    dampings: Sequence[float],
    actuated: Sequence[int] | None = None,
) -> PortHamiltonianSystem:
    r"""A chain of n masses: wall –k1– m1 –k2– m2 – … –kn– mn, each damped to ground.

    Parameters
    ----------
    masses : sequence of n floats > 0
    stiffnesses : sequence of n floats >= 0
        Spring i joins mass i-1 (the wall for i = 1) to mass i.
    dampings : sequence of n floats >= 0
        Viscous damping of mass i to ground.
    actuated : sequence of int, optional
        Indices of the masses that receive a force input (and whose positions are the
        outputs); all masses by default.

    Returns
    -------
    PortHamiltonianSystem
        x = (q_1..q_n, p_1..p_n), :math:`H = \tfrac12 p^\top M^{-1} p + \tfrac12 q^\top K q - (B u)^\top q`.

    Examples
    --------
    >>> chain = mass_spring_damper_chain([1.0, 2.0, 0.5], [3.0, 1.0, 2.0], [0.1, 0.2, 0.3])
    >>> chain.n_states, chain.n_inputs
    (6, 3)
    """
    ms = v.finite_array("masses", masses, (None,))
    ks = v.finite_array("stiffnesses", stiffnesses, (None,))
    cs = v.finite_array("dampings", dampings, (None,))
    n = ms.size
    if n == 0 or ks.size != n or cs.size != n:
        raise InvalidArgumentError(
            f"`masses`, `stiffnesses` and `dampings` must have one equal, non-zero length; "
            f"got {ms.size}, {ks.size}, {cs.size}"
        )
    if np.any(ms <= 0):
        raise InvalidArgumentError(f"`masses` must be positive; got {ms.tolist()}")
    if np.any(ks < 0) or np.any(cs < 0):
        raise InvalidArgumentError("`stiffnesses` and `dampings` must be non-negative")
    idx = list(range(n)) if actuated is None else [int(i) for i in actuated]
    if not idx or any(i < 0 or i >= n for i in idx) or len(set(idx)) != len(idx):
        raise InvalidArgumentError(f"`actuated` must be distinct indices in [0, {n}); got {idx}")
    K = np.zeros((n, n))
    for i in range(n):
        K[i, i] += ks[i]
        if i > 0:
            K[i - 1, i - 1] += ks[i]
            K[i - 1, i] -= ks[i]
            K[i, i - 1] -= ks[i]
    Z = np.zeros((n, n))
    Q = np.block([[K, Z], [Z, np.diag(1.0 / ms)]])
    J = np.block([[Z, np.eye(n)], [-np.eye(n), Z]])
    R = np.block([[Z, Z], [Z, np.diag(cs)]])
    G = np.zeros((2 * n, len(idx)))
    for col, i in enumerate(idx):
        G[i, col] = 1.0
    label = "mass-spring-damper" if n == 1 else f"mass-spring-damper chain ({n} masses)"
    return linear_port_hamiltonian(Q, J, R, G, name=label)

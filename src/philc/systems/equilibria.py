r"""The rest point of a closed loop: the stationary state the waiting step returns to.

With :math:`\bar u = 0` a port-Hamiltonian system is at rest where
:math:`(J - R)\,\partial H/\partial x^\top = 0`; for nonsingular J − R (every mechanical system
with :math:`J = \begin{pmatrix} 0 & I \\ -I & 0 \end{pmatrix}`) that is
:math:`\partial H(x, 0)/\partial x = 0`, a critical point of the energy, and a stable one when the
Hessian there is positive definite. For a PD loop under gravity, :math:`p_* = 0` and
:math:`K_P (q_* - q_r) + \partial V/\partial q(q_*) = 0`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import _validate as v
from ..errors import SimulationError
from .porthamiltonian import PortHamiltonianSystem

__all__ = ["equilibrium", "EQUILIBRIUM_TOL"]

#: A point is an equilibrium when :math:`\|\partial H/\partial x\|_\infty` there is at most this
#: (relative to the scale of the energy's Hessian); Newton's method reaches ~1e-15.
EQUILIBRIUM_TOL = 1e-10


def equilibrium(system: PortHamiltonianSystem, guess: object | None = None) -> np.ndarray:
    r"""The stable rest point :math:`x_*` with :math:`\partial H(x_*, 0)/\partial x = 0` near ``guess``.

    Newton's method on :math:`\nabla_x H` with the exact Hessian (JAX), from ``guess`` (zeros
    by default); a guess that already satisfies the condition is returned unchanged.

    Parameters
    ----------
    system : PortHamiltonianSystem
    guess : array_like (n_states,), optional

    Returns
    -------
    ndarray (n_states,)

    Raises
    ------
    SimulationError
        When Newton's method does not converge, or the point found is a saddle or maximum of
        the energy (an unstable rest point: the waiting step would never reach it).

    Examples
    --------
    >>> import jax.numpy as jnp
    >>> def H(x, u):                       # a spring whose rest length puts the mass at q = 0.5
    ...     return 0.5 * x[1]**2 + 0.5 * (x[0] - 0.5)**2 - x[0] * u[0]
    ...
    >>> system = PortHamiltonianSystem(H, [[0.0, 1.0], [-1.0, 0.0]], np.diag([0.0, 0.1]), 2, 1)
    >>> equilibrium(system).round(12)
    array([0.5, 0. ])
    """
    import jax
    import jax.numpy as jnp

    n = system.n_states
    x = np.zeros(n) if guess is None else v.finite_array("guess", guess, (n,)).copy()

    def grad_h0(s: Any, z: jax.Array) -> jax.Array:
        return jax.grad(lambda zz: s.hamiltonian(zz, jnp.zeros(s.n_inputs)))(z)

    def hess_h0(s: Any, z: jax.Array) -> jax.Array:
        return jax.hessian(lambda zz: s.hamiltonian(zz, jnp.zeros(s.n_inputs)))(z)

    grad = system._program("grad_H0", grad_h0)
    hess = system._program("hess_H0", hess_h0)
    g = np.asarray(grad(jnp.asarray(x)))
    if not np.any(g):  # exactly at rest (e.g. no gravity, setpoint 0): nothing to solve
        return x
    scale = max(1.0, float(np.max(np.abs(np.asarray(hess(jnp.asarray(x)))))))
    for _ in range(100):
        if np.max(np.abs(g)) <= EQUILIBRIUM_TOL * scale:
            break
        H = np.asarray(hess(jnp.asarray(x)))
        step = np.linalg.lstsq(H, g, rcond=None)[0]
        # damped Newton on the energy: halve until the gradient norm falls
        for _ in range(40):
            trial = x - step
            gt = np.asarray(grad(jnp.asarray(trial)))
            if np.all(np.isfinite(gt)) and np.linalg.norm(gt) < np.linalg.norm(g):
                break
            step = step / 2
        x, g = trial, gt
    else:
        raise SimulationError(
            f"could not find the closed loop's rest point from {np.round(x, 6).tolist()}: "
            f"|dH/dx| = {np.max(np.abs(g)):.3g} after 100 Newton steps; give "
            f"[scheduler] rest_point"
        )
    H = np.asarray(hess(jnp.asarray(x)))
    lam = np.linalg.eigvalsh(0.5 * (H + H.T))
    # lam = 0 is a neutral rest point (e.g. no stiffness: every q rests); accepted
    if lam[0] < -EQUILIBRIUM_TOL * scale:
        raise SimulationError(
            f"the closed loop's rest point x* = {np.round(x, 6).tolist()} is not stable (the "
            f"energy's Hessian there has eigenvalue {lam[0]:.3g} <= 0): raise KP, or compensate "
            f"gravity ([feedback] gravity_compensation = true)"
        )
    return x

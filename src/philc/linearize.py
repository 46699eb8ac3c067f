r"""The linearised input–output map of a model, :math:`G = \partial y / \partial u`, matrix-free.

:func:`jvp` gives :math:`G v` and :func:`vjp` gives :math:`G^\top w` (plain Euclidean transpose
of the discretised map; see :func:`philc.symmetry.model_adjoint` for the adjoint in the grid's
inner products). Both are JAX transformations of :func:`philc.simulation.rollout`, compiled once
per model structure and step (models that differ only in their numbers share the program) and
kept on disk while the compilation cache is on (``philc._program_cache``). They need the
model: they are what the model-based baselines and the oracles use, never the paper's law.

Each call of :func:`jvp` or :func:`vjp` integrates the nominal trajectory again. A solver that
applies G and Gᵀ many times at one input (norm-optimal ILC's conjugate gradients) uses
:func:`linearization`: the trajectory and the residuals of its linearisation are computed once
(:func:`jax.linearize`), then each product is a tangent or a transposed pass only (about half
of the cost of :func:`jvp` plus :func:`vjp` on the two-link arm; ``benchmarks/bench_noilc.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from . import _validate as v
from ._ckernel_jacobians import jacobian_kernel_for
from .signals import TimeGrid
from .simulation import rk4_step, rollout
from .systems.porthamiltonian import PortHamiltonianSystem

__all__ = [
    "jvp",
    "vjp",
    "output",
    "linearization",
    "Linearization",
    "step_jacobians",
    "StepJacobians",
]


def _prep(system: PortHamiltonianSystem, grid: TimeGrid, x0: object, u: object):  # noqa: ANN202
    return (v.finite_array("x0", x0, (system.n_states,)), grid.check("u", u, system.n_inputs))


def output(system: PortHamiltonianSystem, grid: TimeGrid, x0: object, u: object) -> np.ndarray:
    r""":math:`y = \Sigma(u)` of the model (no non-finite check; for optimisers)."""
    xa, ua = _prep(system, grid, x0, u)
    h = grid.dt

    def fn(s: PortHamiltonianSystem, x0_: jax.Array, u_: jax.Array) -> jax.Array:
        return rollout(s, h, x0_, u_)[1]

    return np.asarray(system._program(f"output-{h!r}", fn)(xa, ua))


def jvp(
    system: PortHamiltonianSystem, grid: TimeGrid, x0: object, u: object, du: object
) -> np.ndarray:
    r""":math:`G\,\delta u`: the output change of the linearised model along ``du``."""
    xa, ua = _prep(system, grid, x0, u)
    da = grid.check("du", du, system.n_inputs)
    h = grid.dt

    def fn(s: PortHamiltonianSystem, x0_: jax.Array, u_: jax.Array, d_: jax.Array) -> jax.Array:
        return jax.jvp(lambda uu: rollout(s, h, x0_, uu)[1], (u_,), (d_,))[1]

    return np.asarray(system._program(f"jvp-{h!r}", fn)(xa, ua, da))


def vjp(
    system: PortHamiltonianSystem, grid: TimeGrid, x0: object, u: object, w: object
) -> np.ndarray:
    r""":math:`G^\top w` (Euclidean): the pull-back of the output-space vector ``w``.

    By ``jax.vjp`` of the rollout in XLA: one backward pass, where the C path would first form
    every step's Jacobians (:func:`step_jacobians`)."""
    xa, ua = _prep(system, grid, x0, u)
    wa = grid.check("w", w, system.n_inputs)
    h = grid.dt

    def fn(s: PortHamiltonianSystem, x0_: jax.Array, u_: jax.Array, ct: jax.Array) -> jax.Array:
        _, pullback = jax.vjp(lambda uu: rollout(s, h, x0_, uu)[1], u_)
        return pullback(ct)[0]

    return np.asarray(system._program(f"vjp-{h!r}", fn)(xa, ua, wa))


@dataclass(frozen=True, eq=False)
class Linearization:
    r"""The model's output and its linearisation :math:`G` at one input, computed once.

    Attributes
    ----------
    y : ndarray (N + 1, m)
        :math:`y = \Sigma(u)`.
    """

    y: np.ndarray
    _linear: Any
    _u: jax.Array
    _apply: Any
    _transpose: Any

    def jvp(self, du: np.ndarray) -> np.ndarray:
        r""":math:`G\,\delta u` (shape (N + 1, m))."""
        # a NumPy argument takes jit's fast path (jnp.asarray costs more than the product)
        return np.asarray(self._apply(self._linear, np.asarray(du, dtype=self._u.dtype)))

    def vjp(self, w: np.ndarray) -> np.ndarray:
        r""":math:`G^\top w` (Euclidean; shape (N + 1, m))."""
        return np.asarray(
            self._transpose(self._linear, np.asarray(w, dtype=self._u.dtype), self._u)
        )


def linearization(
    system: PortHamiltonianSystem, grid: TimeGrid, x0: object, u: object
) -> Linearization:
    r"""Linearise the model's input–output map at ``u`` once, for many products with G and Gᵀ.

    Products agree with :func:`jvp` and :func:`vjp` to rounding (the same operations, without
    integrating the nominal trajectory again). The residuals are held in memory: a few arrays
    of the trajectory's size per RK4 stage.
    """
    xa, ua = _prep(system, grid, x0, u)
    key = ("linearize", grid.dt)
    if key not in system._cache:

        def lin(x0_: jax.Array, u_: jax.Array) -> tuple:
            return jax.linearize(lambda uu: rollout(system, grid.dt, x0_, uu)[1], u_)

        def transpose(f: Any, w: jax.Array, u_like: jax.Array) -> jax.Array:
            return jax.linear_transpose(f, u_like)(w)[0]

        system._cache[key] = (
            jax.jit(lin),
            jax.jit(lambda f, d: f(d)),
            jax.jit(transpose),
        )
    lin, apply, transpose = system._cache[key]
    u_dev = jnp.asarray(ua)
    y, f = lin(jnp.asarray(xa), u_dev)
    return Linearization(np.asarray(y), f, u_dev, apply, transpose)


@dataclass(frozen=True)
class StepJacobians:
    r"""The discretised model's Jacobians along a trajectory, one per RK4 step and node.

    With :math:`x_{k+1} = \Phi(x_k, u_k, u_{k+1})` (an RK4 step, u linear between nodes) and
    :math:`y_k = h(x_k, u_k)`, a variation of the input obeys

    .. math::

        \delta x_{k+1} = A_k\,\delta x_k + B^0_k\,\delta u_k + B^1_k\,\delta u_{k+1},
        \qquad \delta y_k = C_k\,\delta x_k + D_k\,\delta u_k, \qquad \delta x_0 = 0,

    which is :math:`\delta y = G\,\delta u` of :func:`jvp`, exactly (the chain rule of the
    same step).

    Attributes
    ----------
    A : ndarray (N, n, n)
    B0, B1 : ndarray (N, n, m)
    C : ndarray (N + 1, m, n)
    D : ndarray (N + 1, m, m)
    """

    A: np.ndarray
    B0: np.ndarray
    B1: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def jvp(self, du: object | None, dx0: object | None = None) -> np.ndarray:
        r""":math:`G\,\delta u` by the forward recurrence (shape (N + 1, m)); with ``dx0``,
        plus the free response :math:`\Phi\,\delta x_0` to a change of the first state (None:
        zero input or zero start change).

        Examples
        --------
        >>> one = np.ones((1, 1, 1))
        >>> jac = StepJacobians(0.5 * one, one, 0 * one, np.ones((2, 1, 1)), np.zeros((2, 1, 1)))
        >>> jac.jvp([[1.0], [0.0]]).ravel().tolist()
        [0.0, 1.0]
        """
        nodes, m = self.C.shape[0], self.D.shape[2]
        d = np.zeros((nodes, m)) if du is None else np.asarray(du, dtype=float)
        x = np.zeros(self.A.shape[1]) if dx0 is None else np.asarray(dx0, dtype=float).copy()
        out = np.empty((nodes, self.C.shape[1]))
        for k in range(self.A.shape[0]):
            out[k] = self.C[k] @ x + self.D[k] @ d[k]
            x = self.A[k] @ x + self.B0[k] @ d[k] + self.B1[k] @ d[k + 1]
        out[-1] = self.C[-1] @ x + self.D[-1] @ d[-1]
        return out

    def vjp(self, w: object) -> np.ndarray:
        r""":math:`G^\top w` (Euclidean) by the backward (adjoint) recurrence
        :math:`\mu_N = C_N^\top w_N`, :math:`\mu_k = A_k^\top\mu_{k+1} + C_k^\top w_k`,
        :math:`(G^\top w)_k = D_k^\top w_k + B^{0\top}_k\mu_{k+1} + B^{1\top}_{k-1}\mu_k`.
        """
        wa = np.asarray(w, dtype=float)
        steps = self.A.shape[0]
        out = np.einsum("kam,ka->km", self.D, wa)
        mu = self.C[-1].T @ wa[-1]
        for k in range(steps - 1, -1, -1):
            out[k + 1] += self.B1[k].T @ mu
            out[k] += self.B0[k].T @ mu
            mu = self.A[k].T @ mu + self.C[k].T @ wa[k]
        return out


def step_jacobians(
    system: PortHamiltonianSystem, grid: TimeGrid, x: object, u: object
) -> StepJacobians:
    r"""The Jacobians of each RK4 step and of the output along the trajectory ``x`` under ``u``.

    Parameters
    ----------
    x : array_like (N + 1, n)
        The model's states at the nodes under ``u`` (e.g. ``simulate(system, grid, u, x0).x``).
    u : array_like (N + 1, m)

    Computed in compiled C (``philc._ckernel_jacobians``: the chain rule through the four
    stages, one kernel per model structure) when the model translates to C as its trials do
    (same compiler and switch, ``PHILC_C_KERNELS``), else by one XLA program per model
    structure and step (``jax.jacfwd`` of the step, vectorised over the
    steps); the two agree to rounding. Both are shared by models that differ only in their
    numbers.
    """
    xa = grid.check("x", x, system.n_states)
    ua = grid.check("u", u, system.n_inputs)
    kernel = jacobian_kernel_for(system)
    if kernel is not None:
        return StepJacobians(*kernel.step_jacobians(xa, ua, grid.dt))
    return _step_jacobians_xla(system, grid, xa, ua)


def _step_jacobians_xla(
    system: PortHamiltonianSystem, grid: TimeGrid, xa: np.ndarray, ua: np.ndarray
) -> StepJacobians:
    """:func:`step_jacobians` by ``jax.jacfwd`` of the step (XLA)."""
    h = grid.dt

    def fn(s: PortHamiltonianSystem, xs: jax.Array, us: jax.Array) -> tuple:
        f = jax.jit(s.dynamics)

        def step(xk: jax.Array, a: jax.Array, b: jax.Array) -> jax.Array:
            return rk4_step(f, h, xk, a, b)

        a, b0, b1 = jax.vmap(jax.jacfwd(step, argnums=(0, 1, 2)))(xs[:-1], us[:-1], us[1:])
        c, d = jax.vmap(jax.jacfwd(s.output, argnums=(0, 1)))(xs, us)
        return a, b0, b1, c, d

    out = system._program(f"step-jacobians-{h!r}", fn)(xa, ua)
    return StepJacobians(*(np.asarray(a) for a in out))

r"""The optimum of a learning problem with the true model: the reference every law is judged by.

Minimises the discretised cost :math:`J(u) = \Gamma(u, \Sigma(u))` over the input nodes
:math:`u \in \mathbb{R}^{(N+1)\times m}` from a fixed initial state, with the exact gradient

.. math:: \nabla J = G^\top W\,\Gamma_y + W\,\Gamma_u

(one JAX VJP of the model, :mod:`philc.linearize`), by L-BFGS (``scipy.optimize.minimize``).
The optimiser works in the scaled variable :math:`z = W^{1/2} u`, in which the discrete
problem has the conditioning of the continuous one (plain node coordinates scale the gradient
by dt).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from . import _validate as v
from . import linearize
from .costs import Cost, CostValue
from .signals import TimeGrid
from .systems.porthamiltonian import PortHamiltonianSystem

__all__ = ["Optimum", "solve_optimum"]


@dataclass(frozen=True)
class Optimum:
    """The result of :func:`solve_optimum`.

    Attributes
    ----------
    u, y : ndarray (N + 1, m)
        The optimal input and the model's output under it.
    cost : CostValue
        Its cost and parts.
    gradient_norm : float
        :math:`\\|\\nabla J\\|` in the grid's L2 norm at the solution.
    iterations, evaluations : int
    message : str
        The optimiser's exit message.
    """

    u: np.ndarray
    y: np.ndarray
    cost: CostValue
    gradient_norm: float
    iterations: int
    evaluations: int
    message: str


def solve_optimum(
    system: PortHamiltonianSystem,
    grid: TimeGrid,
    cost: Cost,
    x0: object | None = None,
    u0: object | None = None,
    *,
    maxiter: int = 5000,
    gtol: float = 1e-10,
    ftol: float = 1e-15,
    memory: int = 30,
    cost_target: float | None = None,
) -> Optimum:
    """Minimise ``cost`` over the input with the true model ``system`` (L-BFGS, exact gradient).

    Parameters
    ----------
    system, grid, cost
    x0 : array_like (n,), optional
        Initial state (zeros by default).
    u0 : array_like (N + 1, m), optional
        Starting input (zeros by default).
    maxiter, gtol, ftol, memory
        L-BFGS-B options (``maxiter``, ``gtol``, ``ftol``, ``maxcor``).
    cost_target : float, optional
        Stop as soon as the cost is at or below this value.
    """
    m = system.n_inputs
    xa = np.zeros(system.n_states) if x0 is None else v.finite_array("x0", x0, (system.n_states,))
    ua = grid.zeros(m) if u0 is None else grid.check("u0", u0, m)
    W = grid.weights[:, None]
    s = np.sqrt(W)
    shape = ua.shape

    def fun(z: np.ndarray) -> tuple[float, np.ndarray]:
        u = z.reshape(shape) / s
        y = linearize.output(system, grid, xa, u)
        if not np.all(np.isfinite(y)):
            return np.inf, np.zeros_like(z)
        val = cost.value(grid, u, y).total
        g = linearize.vjp(system, grid, xa, u, W * cost.grad_y(grid, u, y)) + W * cost.grad_u(
            grid, u, y
        )
        return val, (g / s).ravel()

    def stop(intermediate_result):  # noqa: ANN001, ANN202 - scipy passes the result by this name
        if cost_target is not None and intermediate_result.fun <= cost_target:
            raise StopIteration

    res = minimize(
        fun,
        (s * ua).ravel(),
        jac=True,
        method="L-BFGS-B",
        callback=stop,
        options={
            "maxiter": v.positive_int("maxiter", maxiter),
            "gtol": gtol,
            "ftol": ftol,
            "maxcor": v.positive_int("memory", memory),
            "maxfun": 4 * maxiter,
        },
    )
    u = res.x.reshape(shape) / s
    y = linearize.output(system, grid, xa, u)
    _, g = fun(res.x)
    return Optimum(
        u,
        y,
        cost.value(grid, u, y),
        float(np.linalg.norm(g)),
        int(res.nit),
        int(res.nfev),
        str(res.message),
    )

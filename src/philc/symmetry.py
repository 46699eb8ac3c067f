r"""Variational symmetry (Theorem 1) and the two adjoints of the input–output map.

For the discretised map :math:`\Sigma: u \mapsto y` from a fixed :math:`x_0`, philc provides

* :func:`model_adjoint`: :math:`(d\Sigma(u))^* w`, the exact adjoint of the discretised
  linearisation :math:`G = \partial y/\partial u`, computed by a JAX VJP. It needs the model
  and is the test oracle.
* :func:`experiment_adjoint`: the same quantity measured by the plant itself, (4):

  .. math:: (d\Sigma(u))^* w \approx \mathcal{R}\big(\Sigma(u + \epsilon\mathcal{R} w) - \Sigma(u)\big)/\epsilon,

  exact for linear systems that satisfy Theorem 1 and first-order accurate in :math:`\epsilon`
  along time-symmetric trajectories of mechanical systems.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import jax
import numpy as np
from scipy.linalg import solve_banded

from . import _validate as v
from . import linearize
from .errors import InvalidArgumentError
from .signals import TimeGrid, mass_matrix_banded, reverse
from .systems.porthamiltonian import PortHamiltonianSystem

__all__ = [
    "SymmetryDefects",
    "mechanical_T",
    "theorem1_defects",
    "experiment_adjoint",
    "model_adjoint",
]


def mechanical_T(n_dof: int) -> np.ndarray:
    r"""The matrix :math:`T = \operatorname{diag}(I_{n}, -I_{n})` for x = (q, p).

    Examples
    --------
    >>> mechanical_T(1)
    array([[ 1.,  0.],
           [ 0., -1.]])
    """
    n = v.positive_int("n_dof", n_dof)
    return np.diag(np.concatenate([np.ones(n), -np.ones(n)]))


@dataclass(frozen=True)
class SymmetryDefects:
    r"""Sizes (Frobenius norms) of the residuals of Theorem 1's conditions (2).

    Attributes
    ----------
    J : float
        :math:`\|J + T J T^{-1}\|_F`.
    R : float
        :math:`\|R - T R T^{-1}\|_F`.
    hessian : ndarray
        :math:`\|\mathcal{H} - \hat T \mathcal{H} \hat T^{-1}\|_F` with
        :math:`\mathcal{H} = \partial^2 H/\partial(x,u)^2`, :math:`\hat T = \operatorname{diag}(T, I)`,
        one value per evaluated state (shape (K,); K = 1 for a single state).
    hessian_scale : ndarray
        :math:`\|\mathcal{H}\|_F` at the same states, to judge the defect relatively.

    Examples
    --------
    >>> d = theorem1_defects(TwoLinkArm().closed_loop(), mechanical_T(2), np.zeros(4), np.zeros(2))
    >>> d.J, d.R, float(np.max(d.hessian))
    (0.0, 0.0, 0.0)
    """

    J: float
    R: float
    hessian: np.ndarray
    hessian_scale: np.ndarray

    @property
    def max_relative_hessian(self) -> float:
        """max over states of hessian / max(hessian_scale, 1e-300)."""
        return float(np.max(self.hessian / np.maximum(self.hessian_scale, 1e-300)))

    def satisfied(self, rtol: float = 1e-9) -> bool:
        """Whether all three hold: J and R defects <= rtol (absolute), Hessian defect <= rtol relative."""
        return self.J <= rtol and self.R <= rtol and self.max_relative_hessian <= rtol


def theorem1_defects(
    system: PortHamiltonianSystem, T: object, x: object, u: object
) -> SymmetryDefects:
    r"""Evaluate Theorem 1's conditions (2) for a given T at one state or along a trajectory.

    Parameters
    ----------
    system : PortHamiltonianSystem
    T : array_like (n, n)
        Nonsingular candidate matrix.
    x : array_like (n,) or (K, n)
        State(s).
    u : array_like (m,) or (K, m)
        Input(s), matched to ``x``.

    Returns
    -------
    SymmetryDefects

    Examples
    --------
    >>> arm = TwoLinkArm().closed_loop()
    >>> x = np.array([0.3, -0.2, 0.1, 0.4])      # (q, p)
    >>> d = theorem1_defects(arm, mechanical_T(2), x, np.zeros(2))
    >>> d.J, d.R, np.round(d.hessian / d.hessian_scale, 3)   # relative sizes
    (0.0, 0.0, array([0.082]))
    """
    n, m = system.n_states, system.n_inputs
    Ta = v.finite_array("T", T, (n, n))
    if abs(np.linalg.det(Ta)) < 1e-12 * max(1.0, np.max(np.abs(Ta))) ** n:
        raise InvalidArgumentError("`T` must be nonsingular")
    Tinv = np.linalg.inv(Ta)
    xa = v.finite_array("x", x)
    ua = v.finite_array("u", u)
    xa = xa[None, :] if xa.ndim == 1 else xa
    ua = ua[None, :] if ua.ndim == 1 else ua
    if xa.ndim != 2 or xa.shape[1] != n or ua.shape != (xa.shape[0], m):
        raise InvalidArgumentError(
            f"`x` and `u` must have shapes (n,)/(m,) or (K, {n})/(K, {m}); got {xa.shape} and {ua.shape}"
        )
    dJ = float(np.linalg.norm(system.J + Ta @ system.J @ Tinv))
    dR = float(np.linalg.norm(system.R - Ta @ system.R @ Tinv))
    That = np.eye(n + m)
    That[:n, :n] = Ta
    Thinv = np.linalg.inv(That)
    key = ("hessian-batch",)
    if key not in system._cache:
        system._cache[key] = jax.jit(jax.vmap(system.hessian))
    Hs = np.asarray(system._cache[key](xa, ua))
    resid = Hs - That[None] @ Hs @ Thinv[None]
    return SymmetryDefects(
        dJ, dR, np.linalg.norm(resid, axis=(1, 2)), np.linalg.norm(Hs, axis=(1, 2))
    )


def experiment_adjoint(
    run: Callable[[np.ndarray], np.ndarray],
    u: object,
    w: object,
    eps: float = 1.0,
    y: np.ndarray | None = None,
) -> np.ndarray:
    r"""Measure :math:`(d\Sigma(u))^* w` by experiment: :math:`\mathcal{R}(\Sigma(u + \epsilon\mathcal{R}w) - \Sigma(u))/\epsilon`.

    Parameters
    ----------
    run : callable
        ``run(u) -> y``: one trial of the plant from the same initial state each time.
    u : array_like (N + 1, m)
        The nominal input.
    w : array_like (N + 1, m)
        The output-space direction (for a gradient, :math:`\partial\Gamma/\partial y`).
    eps : float
        Probe scale :math:`\epsilon > 0` (the paper's value is 1).
    y : ndarray, optional
        :math:`\Sigma(u)` if already measured; otherwise one extra trial is run.

    Returns
    -------
    ndarray (N + 1, m)

    Examples
    --------
    >>> grid = TimeGrid(L=2.0, dt=0.01)
    >>> system = mass_spring_damper(damping=0.5)
    >>> u, w = np.sin(np.pi * grid.t)[:, None], np.cos(np.pi * grid.t)[:, None]
    >>> def run(v):                                # one experiment: input in, output out
    ...     return simulate(system, grid, v, np.zeros(2)).y
    ...
    >>> measured = experiment_adjoint(run, u, w, eps=1e-3)
    >>> exact = model_adjoint(system, grid, np.zeros(2), u, w)
    >>> f"{float(np.max(np.abs(measured - exact)) / np.max(np.abs(exact))):.1e}"
    '1.6e-04'
    """
    e = v.positive("eps", eps)
    ua = v.finite_array("u", u, (None, None))
    wa = v.finite_array("w", w, ua.shape)
    y0 = np.asarray(run(ua)) if y is None else v.finite_array("y", y, ua.shape)
    y1 = np.asarray(run(ua + e * reverse(wa)))
    return reverse(y1 - y0) / e


def model_adjoint(
    system: PortHamiltonianSystem,
    grid: TimeGrid,
    x0: object,
    u: object,
    w: object,
    input_product: Literal["piecewise-linear", "trapezoid"] = "piecewise-linear",
) -> np.ndarray:
    r"""The exact adjoint of the discretised linearisation :math:`G = \partial y / \partial u`.

    Outputs are measured with the trapezoid product :math:`\langle a, b\rangle_W`; the input
    space's product is chosen by ``input_product``:

    .. math::

        \text{"piecewise-linear"}:\; (d\Sigma)^* w = M^{-1} G^\top W w, \qquad
        \text{"trapezoid"}:\; (d\Sigma)^* w = W^{-1} G^\top W w,

    so that :math:`\langle G v, w\rangle_W = \langle v, (d\Sigma)^* w\rangle` holds exactly on
    the grid (``inner(..., rule=input_product)``). :math:`G^\top W w` is one JAX VJP of
    :func:`~philc.simulation.rollout`.

    The default matches the input convention (inputs are piecewise linear, M is their exact
    Gram matrix) and approximates the continuous adjoint to :math:`O(\Delta t^2)` at every node,
    as the experiment adjoint does. "trapezoid" is the exact gradient of a trapezoid-rule cost
    for the lumped product; at the first node it differs from the continuous adjoint by
    :math:`O(\Delta t)` (the half-hat at t = 0 has its mass off-centre), elsewhere by
    :math:`O(\Delta t^2)`.

    Parameters
    ----------
    system, grid
    x0 : array_like (n,)
    u, w : array_like (N + 1, m)
    input_product : {"piecewise-linear", "trapezoid"}

    Returns
    -------
    ndarray (N + 1, m)

    Examples
    --------
    >>> grid = TimeGrid(L=2.0, dt=0.01)
    >>> system = mass_spring_damper(damping=0.5)
    >>> u, du, w = np.zeros((grid.n_nodes, 1)), np.sin(np.pi * grid.t)[:, None], np.cos(grid.t)[:, None]
    >>> Gdu = simulate(system, grid, u + du, np.zeros(2)).y - simulate(system, grid, u, np.zeros(2)).y
    >>> GTw = model_adjoint(system, grid, np.zeros(2), u, w)
    >>> f"{inner(grid, w, Gdu):.9f} {inner(grid, GTw, du, rule='piecewise-linear'):.9f}"
    '0.085976914 0.085976914'
    """
    if input_product not in ("piecewise-linear", "trapezoid"):
        raise InvalidArgumentError(
            f"`input_product` must be 'piecewise-linear' or 'trapezoid'; got {input_product!r}"
        )
    wa = grid.check("w", w, system.n_inputs)
    W = grid.weights[:, None]
    g = linearize.vjp(system, grid, x0, u, W * wa)
    if input_product == "trapezoid":
        return g / W
    return solve_banded((1, 1), mass_matrix_banded(grid), g)

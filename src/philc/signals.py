r"""Signals on a uniform time grid: time reversal, the L2 inner product, windows.

A signal on a :class:`TimeGrid` with N steps is a float64 array of shape ``(N + 1, m)``: its
values at the nodes :math:`t_k = k\,\Delta t`, :math:`k = 0, \dots, N`, with
:math:`N\,\Delta t = L`.

Input convention inside a step
------------------------------
Everywhere in philc a signal is **linearly interpolated between nodes**:
:math:`u(t_k + s\Delta t) = (1 - s)\,u_k + s\,u_{k+1}`, :math:`s \in [0, 1]`. This is the one
convention under which the time reversal of the nodes, ``u[::-1]``, is exactly the time reversal
:math:`\mathcal{R}` of the continuous signal (5); a zero-order hold is not reversal-symmetric.
The integrator (:mod:`philc.simulation`) evaluates the input at the half step as the mean of the
two neighbouring nodes.

Inner products
--------------
philc's inner product on signals is the trapezoid rule :math:`\langle a, b\rangle_W = a^\top W b`,
:math:`W = \operatorname{diag}(w_k)` (:attr:`TimeGrid.weights`): costs are measured with it and
their gradients are representers for it. For two piecewise-linear signals the exact integral of
the product is :math:`a^\top M b` with the tridiagonal Gram ("mass") matrix of the hat functions,
:math:`M = \tfrac{\Delta t}{6}\,\mathrm{tridiag}(1, 4, 1)` (2 instead of 4 at both ends); the
two agree to :math:`O(\Delta t^2)`. ``inner(..., rule="piecewise-linear")`` gives the exact one,
and :func:`philc.symmetry.model_adjoint` uses M for the input space by default (see there).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from . import _validate as v
from .errors import InvalidArgumentError

__all__ = ["TimeGrid", "reverse", "inner", "norm", "window", "mass_matrix_banded"]

_DIVIDE_RTOL = 1e-9


@dataclass(frozen=True)
class TimeGrid:
    r"""A uniform grid :math:`t_k = k\,\Delta t` on :math:`[0, L]`, with N + 1 nodes.

    Parameters
    ----------
    L : float
        The period length in seconds, > 0.
    dt : float
        The time step in seconds, > 0; it must divide L (to a relative 1e-9).

    Examples
    --------
    >>> grid = TimeGrid(L=4.0, dt=1e-3)
    >>> grid.n_steps, grid.n_nodes
    (4000, 4001)
    """

    L: float
    dt: float
    n_steps: int = field(init=False)

    def __post_init__(self) -> None:
        L = v.positive("L", self.L)
        dt = v.positive("dt", self.dt)
        ratio = L / dt
        n = int(round(ratio))
        if n < 1 or abs(ratio - n) > _DIVIDE_RTOL * max(1.0, ratio):
            raise InvalidArgumentError(
                f"`dt` must divide `L` into a whole number of steps; got L={L!r}, dt={dt!r} "
                f"(L/dt = {ratio!r})"
            )
        object.__setattr__(self, "L", L)
        object.__setattr__(self, "dt", L / n)
        object.__setattr__(self, "n_steps", n)

    @property
    def n_nodes(self) -> int:
        """Number of nodes, N + 1."""
        return self.n_steps + 1

    @cached_property
    def t(self) -> np.ndarray:
        """The node times, shape (N + 1,) (read-only, computed once)."""
        t = np.linspace(0.0, self.L, self.n_nodes)
        t.setflags(write=False)
        return t

    @cached_property
    def weights(self) -> np.ndarray:
        r"""Trapezoid weights :math:`w_k`: :math:`\Delta t`, halved at both ends. Shape (N + 1,)
        (read-only, computed once)."""
        w = np.full(self.n_nodes, self.dt)
        w[0] = w[-1] = 0.5 * self.dt
        w.setflags(write=False)
        return w

    def sample(
        self, f: Callable[[np.ndarray], np.ndarray], n_channels: int | None = None
    ) -> np.ndarray:
        """Sample ``f(t)`` (vectorised over t, returning (N+1,) or (N+1, m)) as a signal."""
        out = np.asarray(f(self.t), dtype=np.float64)
        if out.ndim == 1:
            out = out[:, None]
        if out.shape[0] != self.n_nodes or (n_channels is not None and out.shape[1] != n_channels):
            raise InvalidArgumentError(
                f"`f` must return an array of shape ({self.n_nodes}, m) on this grid; "
                f"got shape {out.shape}"
            )
        return out

    def zeros(self, n_channels: int) -> np.ndarray:
        """The zero signal with ``n_channels`` channels."""
        return np.zeros((self.n_nodes, v.positive_int("n_channels", n_channels)))

    def check(self, name: str, value: object, n_channels: int) -> np.ndarray:
        """Validate ``value`` as a finite signal on this grid and return it as float64."""
        return v.signal(name, value, self.n_nodes, n_channels)


def reverse(u: np.ndarray) -> np.ndarray:
    r"""Time reversal :math:`\mathcal{R}(u)(t) = u(L - t)` (5), on the nodes: ``u[::-1]``.

    :math:`\mathcal{R}` is an involution and is self-adjoint for :func:`inner`.

    Examples
    --------
    >>> reverse(np.array([[0.0], [1.0], [2.0]]))[:, 0]
    array([2., 1., 0.])
    """
    return np.asarray(u)[::-1]


def mass_matrix_banded(grid: TimeGrid) -> np.ndarray:
    r"""The hat-function Gram matrix M in the (3, N + 1) banded form of ``scipy.linalg.solve_banded``.

    :math:`M_{kk} = 4\Delta t/6` (:math:`2\Delta t/6` at both ends), :math:`M_{k,k\pm1} = \Delta t/6`,
    so that :math:`\int_0^L a^\top b\,dt = a^\top M b` exactly for piecewise-linear a, b.
    """
    n, dt = grid.n_nodes, grid.dt
    ab = np.zeros((3, n))
    ab[0, 1:] = dt / 6.0
    ab[2, :-1] = dt / 6.0
    ab[1, :] = 4.0 * dt / 6.0
    ab[1, 0] = ab[1, -1] = 2.0 * dt / 6.0
    return ab


def inner(grid: TimeGrid, a: np.ndarray, b: np.ndarray, rule: str = "trapezoid") -> float:
    r"""The L2 inner product :math:`\langle a, b\rangle = \int_0^L a(t)^\top b(t)\,dt` on the grid.

    Parameters
    ----------
    grid : TimeGrid
    a, b : ndarray (N + 1,) or (N + 1, m)
    rule : {"trapezoid", "piecewise-linear"}
        "trapezoid" (default, philc's inner product): :math:`a^\top W b`, exact when the
        integrand is piecewise linear, :math:`O(\Delta t^2)` for a product of signals.
        "piecewise-linear": :math:`a^\top M b`, the exact integral for piecewise-linear a and b.

    Examples
    --------
    >>> grid = TimeGrid(L=np.pi, dt=np.pi / 1000)
    >>> round(inner(grid, np.sin(grid.t)[:, None], np.sin(grid.t)[:, None]), 6)   # pi / 2
    1.570796
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.shape[0] != grid.n_nodes:
        raise InvalidArgumentError(
            f"`a` and `b` must be signals of one shape on the grid ({grid.n_nodes} nodes); "
            f"got shapes {a.shape} and {b.shape}"
        )
    if rule == "trapezoid":
        prod = a * b if a.ndim == 1 else np.sum(a * b, axis=1)
        return float(grid.weights @ prod)
    if rule == "piecewise-linear":
        a2, b2 = (a[:, None], b[:, None]) if a.ndim == 1 else (a, b)
        dt = grid.dt
        diag = np.sum(a2 * b2, axis=1)
        off = np.sum(a2[1:] * b2[:-1] + a2[:-1] * b2[1:], axis=1)
        return float(dt / 6.0 * (2.0 * (diag[1:].sum() + diag[:-1].sum()) + off.sum()))
    raise InvalidArgumentError(f"`rule` must be 'trapezoid' or 'piecewise-linear'; got {rule!r}")


def norm(grid: TimeGrid, a: np.ndarray) -> float:
    r"""The L2 norm :math:`\|a\| = \langle a, a\rangle^{1/2}` on the grid.

    Examples
    --------
    >>> grid = TimeGrid(L=4.0, dt=0.01)
    >>> round(norm(grid, np.ones((grid.n_nodes, 1))), 12)    # sqrt(4), to rounding
    2.0
    """
    return float(np.sqrt(inner(grid, a, a)))


def window(grid: TimeGrid, times: Sequence[float] | np.ndarray, half_width: float) -> np.ndarray:
    r"""The indicator window F(t) of (11): 1 on :math:`\bigcup_i [t_i - \epsilon, t_i + \epsilon]`.

    Parameters
    ----------
    grid : TimeGrid
    times : sequence of float
        The via-point times :math:`t_i`, each in [0, L].
    half_width : float
        The half-width :math:`\epsilon > 0` of each window (clipped to [0, L]).

    Returns
    -------
    ndarray, shape (N + 1,)
        1.0 at nodes inside a window, 0.0 elsewhere. A node is inside when
        :math:`|t_k - t_i| \le \epsilon` (to a tolerance of 1e-9 dt, so that windows
        whose edges fall on nodes include them).

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.1)
    >>> window(grid, [0.5], half_width=0.1)
    array([0., 0., 0., 0., 1., 1., 1., 0., 0., 0., 0.])
    """
    eps = v.positive("half_width", half_width)
    ts = v.finite_array("times", times, (None,))
    if ts.size == 0:
        raise InvalidArgumentError("`times` must name at least one via-point time; got none")
    if np.any(ts < 0) or np.any(ts > grid.L):
        raise InvalidArgumentError(f"`times` must lie in [0, L] = [0, {grid.L}]; got {ts.tolist()}")
    dist = np.min(np.abs(grid.t[:, None] - ts[None, :]), axis=1)
    return (dist <= eps + 1e-9 * grid.dt).astype(np.float64)

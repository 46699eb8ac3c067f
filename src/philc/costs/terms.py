r"""Cost terms Γ(u, y) on a time grid, with their L2 gradients.

Every term gives its value and its gradients :math:`\Gamma_y, \Gamma_u` as Riesz representers for
the grid's inner product (:func:`philc.signals.inner`), i.e. signals with
:math:`\frac{d}{ds}\Gamma(u, y + s\,v)|_{s=0} = \langle \Gamma_y, v\rangle` — exactly, on the grid.
These are the signals the learning law (6) uses. Every term is quadratic, so its second
derivatives are constant operators (``hess_y``, ``hess_u``), used by Gauss–Newton-type laws.

=====================  ==========================================  =========================================
term                   value                                       gradient
=====================  ==========================================  =========================================
:class:`Tracking`      :math:`\tfrac12 k\|y - y_d\|^2` (8)         :math:`\Gamma_y = k(y - y_d)`
:class:`ViaPoints`     :math:`\tfrac12 k_d\|F(y - y_d)\|^2`        :math:`\Gamma_y = k_d F^2 (y - y_d)`
:class:`TimeSymmetry`  :math:`\tfrac12 k_t\|y - \mathcal{R}y\|^2`  :math:`\Gamma_y = 2k_t(y - \mathcal{R}y)`
:class:`InputEnergy`   :math:`\tfrac12 k_u\|u\|^2`                 :math:`\Gamma_u = k_u u`
=====================  ==========================================  =========================================

The time-symmetry gradient uses that :math:`\mathcal{R}` is a self-adjoint involution:
:math:`(I - \mathcal{R})^*(I - \mathcal{R}) = 2(I - \mathcal{R})`. For an indicator window
:math:`F^2 = F`, so the via-point gradient is the paper's :math:`k_d F(y - y_d)` in (12).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError
from ..signals import TimeGrid, inner, reverse, window

if TYPE_CHECKING:  # scipy.sparse loads only where a matrix is asked for
    import scipy.sparse as sp

__all__ = [
    "CostTerm",
    "Tracking",
    "ViaPoints",
    "TimeSymmetry",
    "InputEnergy",
    "term_noise_moments",
    "weighted_noise_moments",
]


def zero_matrix(n_nodes: int, m: int) -> sp.csr_matrix:
    """The zero second derivative of a term that does not depend on u (or on y), as a
    sparse (n_nodes·m)² matrix."""
    import scipy.sparse as sp  # loaded when a matrix is asked for

    return sp.csr_matrix((n_nodes * m, n_nodes * m))


class CostTerm(Protocol):
    """What every cost term provides."""

    name: str

    def value(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> float: ...
    def grad_y(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> np.ndarray: ...
    def grad_u(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> np.ndarray: ...
    def hess_y(self, v: np.ndarray) -> np.ndarray: ...
    def hess_u(self, v: np.ndarray) -> np.ndarray: ...


def _ref(name: str, value: object) -> np.ndarray:
    arr = v.finite_array(name, value)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise InvalidArgumentError(
            f"`{name}` must be a signal of shape (N + 1, m); got {arr.shape}"
        )
    arr.setflags(write=False)
    return arr


def _match(name: str, ref: np.ndarray, y: np.ndarray) -> None:
    if ref.shape != y.shape:
        raise InvalidArgumentError(
            f"`{name}` has shape {ref.shape} but the output has shape {y.shape}"
        )


def weighted_noise_moments(w: np.ndarray, c: object, var: np.ndarray) -> tuple[float, float]:
    r"""Mean and variance of :math:`\tfrac12 \sum_k w_k c_k |n_k|^2` for white noise
    :math:`n_k \sim N(0, \mathrm{diag}(var))`: :math:`\tfrac12 \sum_k w_k c_k \sum_j var_j`
    and :math:`\tfrac12 \sum_k (w_k c_k)^2 \sum_j var_j^2` (a term whose ``hess_y`` is the
    diagonal weight :math:`w c`, e.g. a tracking term with the grid's quadrature weights).

    Examples
    --------
    >>> weighted_noise_moments(np.full(4, 0.5), 2.0, np.array([1e-2]))
    (0.02, 0.0002)
    """
    wc = np.broadcast_to(np.asarray(w, dtype=float) * c, np.shape(w))
    var = np.asarray(var, dtype=float)
    return 0.5 * float(np.sum(wc) * np.sum(var)), 0.5 * float(np.sum(wc**2) * np.sum(var**2))


def term_noise_moments(term: object, grid: TimeGrid, var: object) -> tuple[float, float]:
    r"""Mean and variance of :math:`\tfrac12\langle n, H n\rangle` for one term (H its
    ``hess_y``), n white with per-channel variance ``var``: the term's own ``noise_moments``
    where it has one, else a seeded Monte-Carlo of 64 draws."""
    var = np.atleast_1d(np.asarray(var, dtype=float))
    own = getattr(term, "noise_moments", None)
    if own is not None:
        return own(grid, var)
    if not np.any(var > 0):
        return 0.0, 0.0
    rng = np.random.default_rng(0)
    draws = []
    for _ in range(64):
        n = rng.standard_normal((grid.n_nodes, var.size)) * np.sqrt(var)
        draws.append(0.5 * inner(grid, n, term.hess_y(n)))  # type: ignore[attr-defined]
    return float(np.mean(draws)), float(np.var(draws, ddof=1))


@dataclass(frozen=True, eq=False)
class Tracking:
    r"""Tracking cost :math:`\tfrac12 k\|y - y_d\|^2_{L^2}` (8).

    Parameters
    ----------
    reference : array_like (N + 1, m)
        The desired output :math:`y_d` on the grid.
    weight : float
        k >= 0 (1 in the paper).

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.01)
    >>> term = Tracking(np.ones((grid.n_nodes, 2)), weight=2.0)  # y_d = 1 on both channels
    >>> round(float(Cost(term).value(grid, grid.zeros(2), grid.zeros(2))), 6)  # 1/2 * 2 * 2 channels
    2.0
    """

    reference: np.ndarray
    weight: float = 1.0
    name: str = field(default="tracking", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "reference", _ref("reference", self.reference))
        object.__setattr__(self, "weight", v.nonnegative("weight", self.weight))

    def _e(self, y: np.ndarray) -> np.ndarray:
        _match("reference", self.reference, y)
        return y - self.reference

    def value(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> float:
        e = self._e(y)
        return 0.5 * self.weight * inner(grid, e, e)

    def grad_y(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self.weight * self._e(y)

    def grad_u(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.zeros_like(u)

    def hess_y(self, v: np.ndarray) -> np.ndarray:
        return self.weight * v

    def hess_u(self, v: np.ndarray) -> np.ndarray:
        return np.zeros_like(v)

    def hess_u_matrix(self, n_nodes: int, m: int) -> sp.csr_matrix:
        return zero_matrix(n_nodes, m)

    def hess_y_matrix(self, n_nodes: int, m: int) -> sp.csr_matrix:
        """``hess_y`` as a sparse matrix on node-major flattened signals: :math:`kI`."""
        import scipy.sparse as sp  # loaded when a matrix is asked for

        return self.weight * sp.identity(n_nodes * m, format="csr")

    def noise_moments(self, grid: TimeGrid, var: np.ndarray) -> tuple[float, float]:
        r"""Mean and variance of :math:`\tfrac12 k\langle n, n\rangle` for white noise n of
        per-channel variance ``var``: :math:`\tfrac12 k\sum_k w_k\sum_c\sigma_c^2` and
        :math:`\tfrac12 k^2\sum_k w_k^2\sum_c\sigma_c^4`."""
        return weighted_noise_moments(grid.weights, self.weight, var)


@dataclass(frozen=True, eq=False)
class ViaPoints:
    r"""Via-point cost :math:`\tfrac12 k_d\|F(t)(y - y_d)\|^2_{L^2}`, the first term of (10).

    Parameters
    ----------
    reference : array_like (N + 1, m)
        The 'virtual' desired output; only its values where F != 0 matter.
    window : array_like (N + 1,)
        The window F(t) (an indicator from :func:`philc.signals.window`, or any weight).
    weight : float
        :math:`k_d \ge 0`.

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.01)
    >>> F = window(grid, [0.5], half_width=0.1)       # weigh |y - y_d|^2 on [0.4, 0.6] only
    >>> term = ViaPoints(np.ones((grid.n_nodes, 1)), F)
    >>> round(float(Cost(term).value(grid, grid.zeros(1), grid.zeros(1))), 6)
    0.105
    """

    reference: np.ndarray
    window: np.ndarray
    weight: float = 1.0
    name: str = field(default="via_points", init=False)

    def __post_init__(self) -> None:
        ref = _ref("reference", self.reference)
        F = v.finite_array("window", self.window, (ref.shape[0],))
        F.setflags(write=False)
        object.__setattr__(self, "reference", ref)
        object.__setattr__(self, "window", F)
        object.__setattr__(self, "weight", v.nonnegative("weight", self.weight))

    @classmethod
    def from_points(
        cls,
        grid: TimeGrid,
        times: object,
        values: object,
        half_width: float,
        weight: float = 1.0,
    ) -> ViaPoints:
        """Build from via-point times :math:`t_i`, values :math:`y_d(t_i)` (shape (n, m)) and
        the window half-width (F = 1 on :math:`[t_i - \\epsilon, t_i + \\epsilon]`, clipped)."""
        ts = v.finite_array("times", times, (None,))
        vals = v.finite_array("values", values)
        vals = vals[:, None] if vals.ndim == 1 else vals
        if vals.ndim != 2 or vals.shape[0] != ts.size:
            raise InvalidArgumentError(
                f"`values` must have one row per via-point time ({ts.size}); got shape {vals.shape}"
            )
        F = window(grid, ts, half_width)
        nearest = np.argmin(np.abs(grid.t[:, None] - ts[None, :]), axis=1)
        return cls(vals[nearest], F, weight)

    def value(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> float:
        _match("reference", self.reference, y)
        e = self.window[:, None] * (y - self.reference)
        return 0.5 * self.weight * inner(grid, e, e)

    def grad_y(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        _match("reference", self.reference, y)
        return self.weight * self.window[:, None] ** 2 * (y - self.reference)

    def grad_u(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.zeros_like(u)

    def hess_y(self, v: np.ndarray) -> np.ndarray:
        return self.weight * self.window[:, None] ** 2 * v

    def hess_y_matrix(self, n_nodes: int, m: int) -> sp.csr_matrix:
        r"""``hess_y`` as a sparse matrix: :math:`k_d\,\mathrm{diag}(F^2) \otimes I_m`."""
        import scipy.sparse as sp  # loaded when a matrix is asked for

        return sp.diags(np.repeat(self.weight * self.window**2, m), format="csr")

    def hess_u(self, v: np.ndarray) -> np.ndarray:
        return np.zeros_like(v)

    def hess_u_matrix(self, n_nodes: int, m: int) -> sp.csr_matrix:
        return zero_matrix(n_nodes, m)

    def noise_moments(self, grid: TimeGrid, var: np.ndarray) -> tuple[float, float]:
        r"""As :meth:`Tracking.noise_moments` with the weight :math:`k_d F(t)^2` at each node."""
        return weighted_noise_moments(grid.weights, self.weight * self.window**2, var)


@dataclass(frozen=True, eq=False)
class TimeSymmetry:
    r"""Time-symmetry cost :math:`\tfrac12 k_t\|y - \mathcal{R}(y)\|^2_{L^2}`, a term of (10).

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.01)
    >>> cost = Cost(TimeSymmetry())
    >>> round(float(cost.value(grid, grid.zeros(1), grid.t[:, None])), 6)  # a ramp is not symmetric
    0.1667
    >>> round(float(cost.value(grid, grid.zeros(1), np.minimum(grid.t, 1 - grid.t)[:, None])), 12)
    0.0
    """

    weight: float = 1.0
    name: str = field(default="time_symmetry", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "weight", v.nonnegative("weight", self.weight))

    def value(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> float:
        e = y - reverse(y)
        return 0.5 * self.weight * inner(grid, e, e)

    def grad_y(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        return 2.0 * self.weight * (y - reverse(y))

    def grad_u(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.zeros_like(u)

    def hess_y(self, v: np.ndarray) -> np.ndarray:
        return 2.0 * self.weight * (v - reverse(v))

    def hess_y_matrix(self, n_nodes: int, m: int) -> sp.csr_matrix:
        r"""``hess_y`` as a sparse matrix: :math:`2k_t(I - \mathcal{R})`, :math:`\mathcal{R}`
        the node reversal (an anti-diagonal) on each channel."""
        import scipy.sparse as sp  # loaded when a matrix is asked for

        flip = sp.kron(sp.identity(n_nodes).tocsr()[::-1], sp.identity(m))
        return (2.0 * self.weight * (sp.identity(n_nodes * m) - flip)).tocsr()

    def hess_u(self, v: np.ndarray) -> np.ndarray:
        return np.zeros_like(v)

    def hess_u_matrix(self, n_nodes: int, m: int) -> sp.csr_matrix:
        return zero_matrix(n_nodes, m)

    def noise_moments(self, grid: TimeGrid, var: np.ndarray) -> tuple[float, float]:
        r"""Mean and variance of :math:`\tfrac12 k_t\|n - \mathcal{R}n\|^2`.

        With :math:`d_k = n_k - n_{N-k} \sim N(0, 2\sigma^2)` and :math:`d_{N-k} = -d_k`, the
        sum is :math:`k_t\sum_{k<N/2} w_k d_k^2` (the middle node drops out): mean
        :math:`2k_t\sum_{k<N/2} w_k\sum_c\sigma_c^2`, variance
        :math:`8k_t^2\sum_{k<N/2} w_k^2\sum_c\sigma_c^4`.
        """
        w = grid.weights[: grid.n_nodes // 2]
        var = np.asarray(var, dtype=float)
        mean = 2.0 * self.weight * float(np.sum(w) * np.sum(var))
        return mean, 8.0 * self.weight**2 * float(np.sum(w**2) * np.sum(var**2))


@dataclass(frozen=True, eq=False)
class InputEnergy:
    r"""Input-energy cost :math:`\tfrac12 k_u\|u\|^2_{L^2}`, a term of (10).

    Examples
    --------
    >>> grid = TimeGrid(L=2.0, dt=0.01)
    >>> cost = Cost(InputEnergy(weight=0.5))
    >>> round(float(cost.value(grid, np.ones((grid.n_nodes, 1)), grid.zeros(1))), 6)  # 1/2 * 0.5 * 2 s
    0.5
    """

    weight: float = 1.0
    name: str = field(default="input_energy", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "weight", v.nonnegative("weight", self.weight))

    def value(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> float:
        return 0.5 * self.weight * inner(grid, u, u)

    def grad_y(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.zeros_like(y)

    def grad_u(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self.weight * u

    def hess_y(self, v: np.ndarray) -> np.ndarray:
        return np.zeros_like(v)

    def hess_y_matrix(self, n_nodes: int, m: int) -> sp.csr_matrix:
        return zero_matrix(n_nodes, m)

    def hess_u(self, v: np.ndarray) -> np.ndarray:
        return self.weight * v

    def hess_u_matrix(self, n_nodes: int, m: int) -> sp.csr_matrix:
        """``hess_u`` as a sparse matrix: :math:`k_u I`."""
        import scipy.sparse as sp  # loaded when a matrix is asked for

        return self.weight * sp.identity(n_nodes * m, format="csr")

    def noise_moments(self, grid: TimeGrid, var: np.ndarray) -> tuple[float, float]:
        """Zero: the cost sees the commanded input, which carries no measurement noise."""
        return 0.0, 0.0

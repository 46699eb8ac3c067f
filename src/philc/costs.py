r"""Cost functionals Γ(u, y) on a time grid, with their L2 gradients.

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

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import scipy.sparse as sp

from . import _validate as v
from .errors import InvalidArgumentError
from .signals import TimeGrid, inner, reverse, window

__all__ = [
    "CostTerm",
    "Tracking",
    "ViaPoints",
    "TimeSymmetry",
    "InputEnergy",
    "Cost",
    "CostValue",
    "Restricted",
    "TailCost",
    "term_noise_moments",
]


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


def _local_moments(w: np.ndarray, c: object, var: np.ndarray) -> tuple[float, float]:
    # 1/2 sum_k w_k c_k n_k^2 for n_k ~ N(0, var): mean 1/2 sum w c var, variance 1/2 sum (w c)^2 var^2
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
        return _zero_matrix(n_nodes, m)

    def hess_y_matrix(self, n_nodes: int, m: int) -> sp.csr_matrix:
        """``hess_y`` as a sparse matrix on node-major flattened signals: :math:`kI`."""
        return self.weight * sp.identity(n_nodes * m, format="csr")

    def noise_moments(self, grid: TimeGrid, var: np.ndarray) -> tuple[float, float]:
        r"""Mean and variance of :math:`\tfrac12 k\langle n, n\rangle` for white noise n of
        per-channel variance ``var``: :math:`\tfrac12 k\sum_k w_k\sum_c\sigma_c^2` and
        :math:`\tfrac12 k^2\sum_k w_k^2\sum_c\sigma_c^4`."""
        return _local_moments(grid.weights, self.weight, var)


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
        return sp.diags(np.repeat(self.weight * self.window**2, m), format="csr")

    def hess_u(self, v: np.ndarray) -> np.ndarray:
        return np.zeros_like(v)

    def hess_u_matrix(self, n_nodes: int, m: int) -> sp.csr_matrix:
        return _zero_matrix(n_nodes, m)

    def noise_moments(self, grid: TimeGrid, var: np.ndarray) -> tuple[float, float]:
        r"""As :meth:`Tracking.noise_moments` with the weight :math:`k_d F(t)^2` at each node."""
        return _local_moments(grid.weights, self.weight * self.window**2, var)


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
        flip = sp.kron(sp.identity(n_nodes).tocsr()[::-1], sp.identity(m))
        return (2.0 * self.weight * (sp.identity(n_nodes * m) - flip)).tocsr()

    def hess_u(self, v: np.ndarray) -> np.ndarray:
        return np.zeros_like(v)

    def hess_u_matrix(self, n_nodes: int, m: int) -> sp.csr_matrix:
        return _zero_matrix(n_nodes, m)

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
        return _zero_matrix(n_nodes, m)

    def hess_u(self, v: np.ndarray) -> np.ndarray:
        return self.weight * v

    def hess_u_matrix(self, n_nodes: int, m: int) -> sp.csr_matrix:
        """``hess_u`` as a sparse matrix: :math:`k_u I`."""
        return self.weight * sp.identity(n_nodes * m, format="csr")

    def noise_moments(self, grid: TimeGrid, var: np.ndarray) -> tuple[float, float]:
        """Zero: the cost sees the commanded input, which carries no measurement noise."""
        return 0.0, 0.0


@dataclass(frozen=True)
class CostValue(Mapping[str, float]):
    """A cost's total and its parts by term name (a read-only mapping of the parts).

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.01)
    >>> cost = Cost(Tracking(np.ones((grid.n_nodes, 1))), InputEnergy(0.1))
    >>> value = cost.value(grid, np.ones((grid.n_nodes, 1)), grid.zeros(1))
    >>> round(float(value), 6)
    0.55
    >>> {name: round(part, 6) for name, part in value.items()}
    {'tracking': 0.5, 'input_energy': 0.05}
    """

    total: float
    parts: dict[str, float]

    def __getitem__(self, key: str) -> float:
        return self.parts[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.parts)

    def __len__(self) -> int:
        return len(self.parts)

    def __float__(self) -> float:
        return self.total


class Cost:
    r"""A sum of cost terms, :math:`\Gamma = \sum_j \Gamma_j`, e.g. (10).

    Parameters
    ----------
    *terms : CostTerm
        Each with a distinct ``name``.

    Examples
    --------
    >>> cost = Cost(ViaPoints(yd, F, 100.0), TimeSymmetry(10.0), InputEnergy(1e-3))  # doctest: +SKIP
    """

    def __init__(self, *terms: CostTerm) -> None:
        if not terms:
            raise InvalidArgumentError("`Cost` needs at least one term; got none")
        names = [getattr(t, "name", None) for t in terms]
        for t in terms:
            if not all(
                hasattr(t, a) for a in ("name", "value", "grad_y", "grad_u", "hess_y", "hess_u")
            ):
                raise InvalidArgumentError(
                    "cost terms must have name, value, grad_y, grad_u, hess_y and hess_u; "
                    f"got {type(t).__name__}"
                )
        if len(set(names)) != len(names):
            raise InvalidArgumentError(f"cost term names must be distinct; got {names}")
        self.terms: tuple[CostTerm, ...] = tuple(terms)

    def _check(self, grid: TimeGrid, u: object, y: object) -> tuple[np.ndarray, np.ndarray]:
        ua = v.finite_array("u", u, (grid.n_nodes, None))
        ya = v.finite_array("y", y, (grid.n_nodes, None))
        return ua, ya

    def value(self, grid: TimeGrid, u: object, y: object) -> CostValue:
        """The total and each term's value."""
        ua, ya = self._check(grid, u, y)
        parts = {t.name: float(t.value(grid, ua, ya)) for t in self.terms}
        return CostValue(float(sum(parts.values())), parts)

    def grad_y(self, grid: TimeGrid, u: object, y: object) -> np.ndarray:
        r""":math:`\Gamma_y`, the L2 gradient with respect to the output."""
        ua, ya = self._check(grid, u, y)
        return sum(t.grad_y(grid, ua, ya) for t in self.terms)  # type: ignore[return-value]

    def grad_u(self, grid: TimeGrid, u: object, y: object) -> np.ndarray:
        r""":math:`\Gamma_u`, the L2 gradient with respect to the input (direct part only)."""
        ua, ya = self._check(grid, u, y)
        return sum(t.grad_u(grid, ua, ya) for t in self.terms)  # type: ignore[return-value]

    def hess_y(self, v: np.ndarray) -> np.ndarray:
        r"""The (constant) second derivative in y applied to v: every term is quadratic."""
        return sum(t.hess_y(np.asarray(v, dtype=float)) for t in self.terms)  # type: ignore[return-value]

    def hess_u(self, v: np.ndarray) -> np.ndarray:
        r"""The (constant) second derivative in u applied to v."""
        return sum(t.hess_u(np.asarray(v, dtype=float)) for t in self.terms)  # type: ignore[return-value]

    def hess_matrices(self, n_nodes: int, m: int) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        r"""The constant Hessians :math:`H_y, H_u` as sparse matrices on signals of
        ``n_nodes`` nodes and ``m`` channels flattened node-major (entry :math:`k m + c` is
        node k, channel c), so that ``(H_y @ v.ravel()).reshape(v.shape) == hess_y(v)``.

        A term's own ``hess_y_matrix`` / ``hess_u_matrix`` is used where it has one (every
        term of this module); otherwise its ``hess_y`` / ``hess_u`` is applied to each unit
        signal (:math:`(N + 1)m` applications).
        """
        n_nodes = v.positive_int("n_nodes", n_nodes)
        m = v.positive_int("m", m)
        size = n_nodes * m
        hy = sp.csr_matrix((size, size))
        hu = sp.csr_matrix((size, size))
        for t in self.terms:
            hy = hy + _term_matrix(t, "hess_y", n_nodes, m)
            hu = hu + _term_matrix(t, "hess_u", n_nodes, m)
        return hy.tocsr(), hu.tocsr()

    def noise_moments(self, grid: TimeGrid, std: object) -> tuple[float, float]:
        r"""Mean and standard deviation of the part of the measured cost that noise adds.

        For measured output :math:`y + n`, n white with per-channel standard deviation
        :math:`\sigma_c`, every term is quadratic, so
        :math:`\Gamma(u, y + n) = \Gamma(u, y) + \langle\Gamma_y, n\rangle + \tfrac12\langle n, H n\rangle`.
        Returned: :math:`E\,\tfrac12\langle n, Hn\rangle` (the **noise floor**: what a perfect
        input measures) and an upper bound of the standard deviation of
        :math:`\tfrac12\langle n, Hn\rangle` (the terms' standard deviations added, since they
        share n). Terms without ``noise_moments`` are estimated by a seeded Monte-Carlo of
        64 draws of :math:`\tfrac12\langle n, Hn\rangle` through their ``hess_y``.

        Parameters
        ----------
        grid : TimeGrid
            The grid of the trials the cost scores.
        std : float or array_like (m,)
            :math:`\sigma`, one value or one per channel.
        """
        sd = np.atleast_1d(np.asarray(std, dtype=float))
        var = sd**2
        mean = 0.0
        spread = 0.0
        for t in self.terms:
            mu, variance = term_noise_moments(t, grid, var)
            mean += mu
            spread += np.sqrt(max(variance, 0.0))
        return float(mean), float(spread)

    @property
    def tracking_reference(self) -> np.ndarray | None:
        """The reference of the tracking term, if the cost has one."""
        for t in self.terms:
            if isinstance(t, Tracking):
                return np.asarray(t.reference)
        return None

    def __repr__(self) -> str:
        return "Cost(" + ", ".join(f"{t.name}" for t in self.terms) + ")"


def _zero_matrix(n_nodes: int, m: int) -> sp.csr_matrix:
    return sp.csr_matrix((n_nodes * m, n_nodes * m))


def _term_matrix(term: CostTerm, which: str, n_nodes: int, m: int) -> sp.csr_matrix:
    """A term's ``hess_y`` or ``hess_u`` as a sparse matrix: its own, or probed column by
    column on unit signals."""
    own = getattr(term, f"{which}_matrix", None)
    if own is not None:
        return sp.csr_matrix(own(n_nodes, m))
    return _probe_matrix(getattr(term, which), n_nodes, m)


def _probe_matrix(apply: Callable[[np.ndarray], np.ndarray], n_nodes: int, m: int) -> sp.csr_matrix:
    """The matrix of a linear map of signals, from its action on each unit signal."""
    size = n_nodes * m
    rows, cols, vals = [], [], []
    e = np.zeros((n_nodes, m))
    for j in range(size):
        e.flat[j] = 1.0
        col = np.asarray(apply(e), dtype=float).ravel()
        e.flat[j] = 0.0
        nz = np.flatnonzero(col)
        rows.append(nz)
        cols.append(np.full(nz.size, j))
        vals.append(col[nz])
    return sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(size, size)
    )


@dataclass(frozen=True, eq=False)
class Restricted:
    r"""A cost term of the period :math:`[0, L]` evaluated on a longer window :math:`[0, L + T]`.

    The term sees the first ``grid.n_nodes`` nodes of u and y; its gradients are zero beyond.
    Used with the observation tail (:mod:`philc.tail`).
    """

    term: CostTerm
    grid: TimeGrid
    name: str = field(default="", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "name", self.term.name)

    def _cut(self, a: np.ndarray) -> np.ndarray:
        return a[: self.grid.n_nodes]

    def value(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> float:
        return self.term.value(self.grid, self._cut(u), self._cut(y))

    def _extend(self, g: np.ndarray, like: np.ndarray, grid: TimeGrid) -> np.ndarray:
        # Riesz representer on the longer grid: the node t = L is an end node of the period
        # (half weight) but an inner node of the window (full weight).
        out = np.zeros_like(like)
        out[: self.grid.n_nodes] = g
        out[self.grid.n_nodes - 1] *= self.grid.weights[-1] / grid.weights[self.grid.n_nodes - 1]
        return out

    def grad_y(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self._extend(self.term.grad_y(self.grid, self._cut(u), self._cut(y)), y, grid)

    def grad_u(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self._extend(self.term.grad_u(self.grid, self._cut(u), self._cut(y)), u, grid)

    def _extend_action(self, h: np.ndarray, like: np.ndarray) -> np.ndarray:
        # as _extend, for a grid of the same dt: t = L weighs dt/2 in the period, dt beyond
        out = np.zeros_like(like)
        out[: self.grid.n_nodes] = h
        out[self.grid.n_nodes - 1] *= 0.5
        return out

    def hess_y(self, v: np.ndarray) -> np.ndarray:
        va = np.asarray(v, dtype=float)
        return self._extend_action(self.term.hess_y(self._cut(va)), va)

    def hess_u(self, v: np.ndarray) -> np.ndarray:
        va = np.asarray(v, dtype=float)
        return self._extend_action(self.term.hess_u(self._cut(va)), va)

    def noise_moments(self, grid: TimeGrid, var: np.ndarray) -> tuple[float, float]:
        """The term's own moments on the period's grid."""
        return term_noise_moments(self.term, self.grid, var)


@dataclass(frozen=True, eq=False)
class TailCost:
    r"""The observation-tail term :math:`\tfrac12 w \int_L^{L+T} |y - y_{rest}|^2 dt`.

    Parameters
    ----------
    start : int
        Index of the node t = L on the extended grid.
    y_rest : array_like (m,)
        The output at rest.
    weight : float
        w >= 0.
    """

    start: int
    y_rest: np.ndarray
    weight: float = 1.0
    name: str = field(default="tail", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "y_rest", v.finite_array("y_rest", self.y_rest, (None,)))
        object.__setattr__(self, "weight", v.nonnegative("weight", self.weight))

    def _w(self, grid: TimeGrid) -> np.ndarray:
        w = np.zeros(grid.n_nodes)
        w[self.start :] = grid.dt
        w[self.start] = w[-1] = 0.5 * grid.dt
        return w

    def value(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> float:
        e = y - self.y_rest
        return 0.5 * self.weight * float(self._w(grid) @ np.sum(e * e, axis=1))

    def grad_y(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self.weight * (self._w(grid) / grid.weights)[:, None] * (y - self.y_rest)

    def grad_u(self, grid: TimeGrid, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.zeros_like(u)

    def hess_y(self, v: np.ndarray) -> np.ndarray:
        # the Riesz representer of grad_y's action: w(t)/weights(t) is 1/2 at t = L, 1 beyond
        out = np.zeros_like(np.asarray(v, dtype=float))
        out[self.start :] = self.weight * np.asarray(v)[self.start :]
        out[self.start] *= 0.5
        return out

    def hess_u(self, v: np.ndarray) -> np.ndarray:
        return np.zeros_like(np.asarray(v, dtype=float))

    def noise_moments(self, grid: TimeGrid, var: np.ndarray) -> tuple[float, float]:
        """As :meth:`Tracking.noise_moments` with the tail's trapezoid weights."""
        return _local_moments(self._w(grid), self.weight, var)

"""A cost as a sum of terms: its value by part, its gradients, its constant second
derivatives as operators and sparse matrices, its noise floor (the terms: :mod:`philc.costs.terms`)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError
from ..signals import TimeGrid
from .terms import CostTerm, Tracking, term_noise_moments

if TYPE_CHECKING:  # scipy.sparse loads only where a matrix is asked for
    import scipy.sparse as sp

__all__ = ["Cost", "CostValue"]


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
        import scipy.sparse as sp  # loaded when a matrix is asked for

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


def _term_matrix(term: CostTerm, which: str, n_nodes: int, m: int) -> sp.csr_matrix:
    """A term's ``hess_y`` or ``hess_u`` as a sparse matrix: its own, or probed column by
    column on unit signals."""
    import scipy.sparse as sp  # loaded when a matrix is asked for

    own = getattr(term, f"{which}_matrix", None)
    if own is not None:
        return sp.csr_matrix(own(n_nodes, m))
    return _probe_matrix(getattr(term, which), n_nodes, m)


def _probe_matrix(apply: Callable[[np.ndarray], np.ndarray], n_nodes: int, m: int) -> sp.csr_matrix:
    """The matrix of a linear map of signals, from its action on each unit signal."""
    import scipy.sparse as sp  # loaded when a matrix is asked for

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

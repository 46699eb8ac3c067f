r"""The observation tail: learning that the period must end at rest (beyond the paper).

Each learning trial runs on the extended window :math:`[0, L + T]` with the input zero on
:math:`(L, L + T]`, and the cost gains :math:`\tfrac12 w \int_L^{L+T} |y - y_{rest}|^2`. The
probe and its time reversal are taken over the extended window, and the measured gradient is
restricted to :math:`[0, L]` (a projected gradient: the law's ``support``). An input that leaves
the plant moving at t = L makes it swing through the tail, so the cost now sees the momentum at
L that the plain tracking cost cannot see. The waiting step follows the tail as before.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _validate as v
from .costs import Cost, CostTerm, term_noise_moments, weighted_noise_moments
from .signals import TimeGrid

__all__ = ["ObservationTail", "Restricted", "TailCost", "extend"]


@dataclass(frozen=True)
class ObservationTail:
    """The tail: its length T [s], weight w, and the output at rest (zeros by default)."""

    duration: float
    weight: float = 1.0
    y_rest: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        v.positive("duration", self.duration)
        v.nonnegative("weight", self.weight)


def extend(cost: Cost, grid: TimeGrid, tail: ObservationTail) -> tuple[TimeGrid, Cost, int]:
    """The extended grid, the extended cost and the support (number of nodes of [0, L]).

    Returns
    -------
    ext_grid : TimeGrid
        :math:`[0, L + T]` with the same dt (T is rounded to whole steps).
    ext_cost : Cost
        Every term of ``cost`` restricted to [0, L], plus the tail term named "tail".
    support : int
        grid.n_nodes: pass it to the law, whose updates are then zero on the tail.
    """
    steps = max(1, int(round(tail.duration / grid.dt)))
    ext = TimeGrid(grid.L + steps * grid.dt, grid.dt)
    m = None
    for t in cost.terms:
        ref = getattr(t, "reference", None)
        if ref is not None:
            m = np.asarray(ref).shape[1]
    y_rest = np.zeros(m or 1) if tail.y_rest is None else np.asarray(tail.y_rest, dtype=float)
    terms: list[Any] = [Restricted(t, grid) for t in cost.terms]
    terms.append(TailCost(grid.n_nodes - 1, y_rest, tail.weight))
    return ext, Cost(*terms), grid.n_nodes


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
        return weighted_noise_moments(self._w(grid), self.weight, var)

r"""The observation tail: learning that the period must end at rest (beyond the paper).

Each learning trial runs on the extended window :math:`[0, L + T]` with the input zero on
:math:`(L, L + T]`, and the cost gains :math:`\tfrac12 w \int_L^{L+T} |y - y_{rest}|^2`. The
probe and its time reversal are taken over the extended window, and the measured gradient is
restricted to :math:`[0, L]` (a projected gradient: the law's ``support``). An input that leaves
the plant moving at t = L makes it swing through the tail, so the cost now sees the momentum at
L that the plain tracking cost cannot see. The waiting step follows the tail as before.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _validate as v
from .costs import Cost, Restricted, TailCost
from .signals import TimeGrid

__all__ = ["ObservationTail", "extend"]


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

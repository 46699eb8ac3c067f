"""The freeze step: once learning stops, repeat the learned input with no probes and no tail."""

from __future__ import annotations

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..laws.base import Request
from ..plants.base import Plant
from ._drive import OnRecord, check_common, drive
from .history import History

__all__ = ["run_frozen"]


class _Frozen:
    """A 'law' that always asks for the same nominal input."""

    trials_per_update = 1

    def __init__(self, u: np.ndarray) -> None:
        self._u = u

    @property
    def u(self) -> np.ndarray:
        return self._u.copy()

    @property
    def iteration(self) -> int:
        return 0

    def next_input(self) -> Request:
        return Request(self._u.copy(), "nominal")

    def observe(self, trial: object) -> None:
        pass


def run_frozen(
    plant: Plant,
    u: object,
    cost: Cost,
    periods: int,
    b: float,
    max_wait: float = 20.0,
    *,
    on_record: OnRecord | None = None,
) -> History:
    r"""Apply the learned input ``u`` on the period grid for ``periods`` periods (repetitive waits).

    ``u`` may come from a law with an observation tail: only its first ``plant.grid.n_nodes``
    nodes are used. When the learned motion ends inside the ball, every :math:`\Delta t(i) = 0`
    and the scheme is plain repetitive control with period exactly L.
    """
    ua = v.finite_array("u", u, (None, None))[: plant.grid.n_nodes]
    ua = plant.grid.check("u", ua, plant.n_inputs)
    law = _Frozen(ua)
    n = check_common(plant, law, cost, periods)
    b = v.positive("b", b)
    max_wait = v.positive("max_wait", max_wait)
    return drive(plant, law, cost, n, lambda: plant.rest(b, max_wait), on_record, float("inf"))

"""Reset-based iterative learning control: every trial starts from the same x0."""

from __future__ import annotations

from .. import _validate as v
from ..costs import Cost
from ..laws.base import Law
from ..plants.base import Plant
from ._drive import OnRecord, check_common, drive
from .history import History

__all__ = ["run_ilc"]


def run_ilc(
    plant: Plant,
    law: Law,
    cost: Cost,
    trials: int,
    x0: object | None = None,
    *,
    on_record: OnRecord | None = None,
    divergence_factor: float = 1e6,
    history: History | None = None,
) -> History:
    """Run ``trials`` trials, resetting the plant to ``x0`` before each (Δt = 0).

    Parameters
    ----------
    plant, law, cost
        As for :func:`~philc.schedulers.run_repetitive`.
    trials : int
        Number of trials, >= 1.
    x0 : array_like, optional
        The reset state; the plant's own initial state when None.
    on_record, divergence_factor, history
        As for :func:`~philc.schedulers.run_repetitive`.
    """
    n = check_common(plant, law, cost, trials)
    factor = v.positive("divergence_factor", divergence_factor)
    plant.reset(x0)

    def between() -> None:
        plant.reset(x0)

    return drive(plant, law, cost, n, between, on_record, factor, history)

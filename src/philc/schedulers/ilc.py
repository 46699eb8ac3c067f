"""Reset-based iterative learning control: every trial starts from the same x0."""

from __future__ import annotations

from typing import Any

from ..costs import Cost
from ..laws.base import Law
from ..laws.state import LawState
from ..plants.base import Plant
from ._drive import OnRecord, drive
from .history import History
from .step import Reset

__all__ = ["run_ilc"]


def run_ilc(
    plant: Plant,
    law: Law,
    cost: Cost,
    trials: int,
    x0: object | None = None,
    *,
    state: LawState | None = None,
    on_record: OnRecord | None = None,
    divergence_factor: float = 1e6,
    history: History | None = None,
    **stops: Any,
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
    state, on_record, divergence_factor, history
        As for :func:`~philc.schedulers.run_repetitive`.

    Examples
    --------
    >>> grid = TimeGrid(L=2.0, dt=0.01)
    >>> cost = Cost(Tracking(0.25 * np.sin(np.pi * grid.t / 2.0)[:, None] ** 2))  # rest to rest
    >>> plant = SimulatedPlant(mass_spring_damper(1.0, 4.0, 3.0), grid)
    >>> history = run_ilc(plant, VariationalSymmetryLaw(cost, grid, 20.0), cost, trials=30)
    >>> c = history.nominal_costs
    >>> f"{c[0]:.3g} -> {c[-1]:.3g}"
    '0.0234 -> 4.28e-05'
    """
    schedule = Reset(x0)  # type: ignore[arg-type]
    if history is None or not len(history):
        schedule.after_trial(plant)
    return drive(
        plant,
        law,
        cost,
        trials,
        schedule,
        state=state,
        on_record=on_record,
        divergence_factor=divergence_factor,
        history=history,
        **stops,
    )

r"""The repetitive scheme of Section III.A: learning periods separated by waits.

Step 0: start at a stationary state, :math:`t_0(1) = 0`.
Step i: (a) one learning trial on :math:`[t_0(i), t_L(i)]`, :math:`t_L(i) = t_0(i) + L`;
(b) u = 0 from :math:`t_L(i)` until the smallest :math:`\tau \ge t_L(i)` with
:math:`\|x(\tau) - x_*\| \le b` (7); :math:`\Delta t(i) = \tau - t_L(i)`,
:math:`t_0(i + 1) = \tau`. There is no reset: each trial starts where the wait ended.
"""

from __future__ import annotations

from typing import Any

from ..costs import Cost
from ..laws.base import Law
from ..laws.state import LawState
from ..plants.base import Plant
from ._drive import OnRecord, drive
from .history import History
from .step import Repetitive

__all__ = ["run_repetitive"]


def run_repetitive(
    plant: Plant,
    law: Law,
    cost: Cost,
    periods: int,
    b: float,
    max_wait: float = 20.0,
    *,
    rest_point: object | None = None,
    b_stalled: float | None = None,
    state: LawState | None = None,
    on_record: OnRecord | None = None,
    divergence_factor: float = 1e6,
    history: History | None = None,
    **stops: Any,
) -> History:
    r"""Run the repetitive scheme for ``periods`` periods (each one trial, nominal or probe).

    Parameters
    ----------
    plant : Plant
        Taken from its current state (Step 0 assumes it is stationary: call
        ``plant.reset(x0)`` first for a fresh run).
    law : Law
    cost : Cost
        Scores every trial (recorded; the law uses its own cost for its gradients).
    periods : int
        Number of periods (trials), >= 1. An update of the paper's law takes two.
    b : float
        Radius of the ball in (7), > 0.
    max_wait : float
        Longest wait after a period, in seconds, > 0.
    rest_point : array_like (n,), optional
        The ball's centre :math:`x_*` (the plant's initial state when None).
    b_stalled : float, optional
        The ball (> b) for the rest of the run once a wait has ended at ``max_wait`` without
        reaching b (:class:`Repetitive`); None: b throughout.
    state : LawState, optional
        The law's state to start from (``history``'s last state, else ``law.init(0)``).
    on_record : callable, optional
        Called with each :class:`TrialRecord` as soon as its period (and wait) is complete,
        e.g. to write it to disk.
    divergence_factor : float
        Stop with :class:`~philc.errors.DivergenceError` when a nominal cost exceeds this
        multiple of the first nominal cost, or is not finite.
    history : History, optional
        A history to continue (its records are kept and numbering goes on).
    **stops
        ``stop_unreached`` (3), ``rise_factor`` (0: off), ``rise_updates`` (3): when to stop a
        run whose waits keep ending at ``max_wait`` or whose cost keeps rising (see
        ``philc.schedulers._drive.drive``).

    Returns
    -------
    History

    Raises
    ------
    SimulationError, DivergenceError
        ``.history`` holds every completed period (so does any other exception raised
        during the run, e.g. KeyboardInterrupt).

    Examples
    --------
    >>> grid = TimeGrid(L=2.0, dt=0.01)
    >>> cost = Cost(Tracking(0.25 * np.sin(np.pi * grid.t / 2.0)[:, None] ** 2))  # rest to rest
    >>> plant = SimulatedPlant(mass_spring_damper(1.0, 4.0, 3.0), grid)
    >>> history = run_repetitive(plant, VariationalSymmetryLaw(cost, grid, 20.0), cost, 30, b=0.01)
    >>> c = history.nominal_costs
    >>> f"{c[0]:.3g} -> {c[-1]:.3g}", [round(float(d), 2) for d in history.delta_t[-2:]]
    ('0.0234 -> 4.32e-05', [2.04, 2.03])
    """
    schedule = Repetitive(b, max_wait, rest_point, b_stalled)  # type: ignore[arg-type]
    return drive(
        plant,
        law,
        cost,
        periods,
        schedule,
        state=state,
        on_record=on_record,
        divergence_factor=divergence_factor,
        history=history,
        **stops,
    )

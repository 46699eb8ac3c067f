"""The loop shared by the schedulers (private): step after step, records kept, divergence watched."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..errors import DivergenceError, InvalidArgumentError, SimulationError
from ..laws.base import Law
from ..laws.state import LawState
from ..plants.base import Plant
from .history import History, TrialRecord
from .step import Repetitive, Reset, step

OnRecord = Callable[[TrialRecord], None]


def initial_state(
    plant: Plant, law: Law, state: LawState | None, history: History | None
) -> LawState:
    """The state to continue from: given, the history's last, or ``law.init(0)``."""
    if state is not None:
        return state
    if history is not None and history.final_state is not None:
        return history.final_state
    return law.init(plant.grid.zeros(plant.n_inputs))


def check_before_first_trial(plant: Plant, cost: Cost, state: LawState) -> None:
    """What can be checked without an experiment: the input's shape against the plant, and
    the cost's references against the plant's outputs (a dry evaluation on zeros)."""
    want = (plant.grid.n_nodes, plant.n_inputs)
    if state.u.shape != want:
        raise InvalidArgumentError(
            f"`u0` (the law's input) has shape {state.u.shape}, but the plant takes signals of "
            f"shape (N + 1, m) = {want}"
        )
    try:
        cost.value(plant.grid, state.u, np.zeros(want))
    except InvalidArgumentError as exc:
        raise InvalidArgumentError(
            f"the cost does not fit the plant's {plant.n_inputs} outputs on {plant.grid.n_nodes} "
            f"nodes (checked before the first trial): {exc}"
        ) from None


def drive(
    plant: Plant,
    law: Law,
    cost: Cost,
    periods: int,
    schedule: Repetitive | Reset,
    *,
    state: LawState | None = None,
    on_record: OnRecord | None = None,
    divergence_factor: float = 1e6,
    history: History | None = None,
) -> History:
    """Run ``periods`` periods of :func:`~philc.schedulers.step.step`.

    Any exception (a failed simulation, divergence, Ctrl-C, an error in a user callback)
    leaves with the history of every completed period attached as ``exc.history``.
    """
    from .step import _check

    _check(plant, law, cost, schedule)
    n = v.positive_int("periods", periods)
    factor = (
        math.inf
        if divergence_factor == math.inf
        else v.positive("divergence_factor", divergence_factor)
    )
    history = History(plant.grid) if history is None else history
    state = initial_state(plant, law, state, history)
    if not len(history):
        check_before_first_trial(plant, cost, state)
    history.final_state = state
    done = history.nominal_costs
    first_nominal: float | None = float(done[0]) if done.size else None
    try:
        for _ in range(n):
            state, record = step(plant, law, state, cost, schedule, index=len(history) + 1)
            history.append(record)
            history.final_state = state
            if on_record is not None:
                on_record(record)
            if record.kind != "nominal":
                continue
            if first_nominal is None:
                first_nominal = record.cost
            if not math.isfinite(record.cost) or record.cost > factor * max(first_nominal, 1e-300):
                raise DivergenceError(
                    f"learning diverged at period {record.index}: cost {record.cost:.6g} against "
                    f"{first_nominal:.6g} at the first nominal trial (allowed factor "
                    f"{factor:g}); reduce the gain K",
                    trial=record.index,
                )
    except SimulationError as exc:
        exc.history = history
        raise
    except BaseException as exc:  # Ctrl-C, a user's callback, a gain schedule ...: keep the periods
        try:
            exc.history = history  # type: ignore[attr-defined]
            if isinstance(exc, Exception):
                exc.add_note(
                    f"philc: the run stopped in period {len(history) + 1} (t = {plant.time:.6g} s); "
                    f"periods 1-{len(history)} are complete (exc.history)"
                )
        except AttributeError:  # pragma: no cover - exceptions without a __dict__
            pass
        raise
    return history

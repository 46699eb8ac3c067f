"""The loop shared by the schedulers (private): law -> plant -> cost -> record."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..errors import DivergenceError, InvalidArgumentError, SimulationError
from ..laws.base import Law
from ..plants.base import Plant, RestResult
from .history import History, TrialRecord

OnRecord = Callable[[TrialRecord], None]


def check_common(plant: object, law: object, cost: object, periods: object) -> int:
    """Validate the arguments every scheduler takes; return ``periods``."""
    for name, obj, attrs in (
        ("plant", plant, ("run", "rest", "reset", "grid")),
        ("law", law, ("next_input", "observe", "u")),
    ):
        missing = [a for a in attrs if not hasattr(obj, a)]
        if missing:
            raise InvalidArgumentError(
                f"`{name}` must implement {', '.join(attrs)}; {type(obj).__name__} lacks {missing}"
            )
    if not isinstance(cost, Cost):
        raise InvalidArgumentError(f"`cost` must be a philc Cost; got {type(cost).__name__}")
    return v.positive_int("periods", periods)


def _stopped(
    exc: SimulationError, where: str, index: int, history: History, law: Law
) -> SimulationError:
    """The error that ends a run: where it happened, with the history of completed periods."""
    history.final_input = law.u
    return SimulationError(f"{where}: {exc}", time=exc.time, trial=index, history=history)


def _state_after(plant: Plant, wait: RestResult | None) -> np.ndarray | None:
    if wait is not None and wait.x is not None:
        return np.asarray(wait.x)
    state = getattr(plant, "state", None)
    return None if state is None else np.asarray(state)


def drive(
    plant: Plant,
    law: Law,
    cost: Cost,
    periods: int,
    between: Callable[[], RestResult | None],
    on_record: OnRecord | None,
    divergence_factor: float,
    history: History | None = None,
) -> History:
    """Run ``periods`` trials; after each, call ``between`` (rest or reset)."""
    grid = plant.grid
    history = History(grid) if history is None else history
    done = history.nominal_costs
    first_nominal: float | None = float(done[0]) if done.size else None
    for _ in range(periods):
        index = len(history) + 1
        request = law.next_input()
        t0 = plant.time
        x_start = getattr(plant, "state", None)
        try:
            trial = plant.run(request.u)
        except SimulationError as exc:
            raise _stopped(
                exc,
                f"period {index} ({request.kind} trial, starting at t0 = {t0:.6g} s)",
                index,
                history,
                law,
            ) from exc
        value = cost.value(grid, trial.u, trial.y)
        law.observe(trial)
        try:
            wait = between()
        except SimulationError as exc:
            raise _stopped(
                exc,
                f"period {index} ({request.kind} trial), in the wait after it",
                index,
                history,
                law,
            ) from exc
        record = TrialRecord(
            index=index,
            kind=getattr(law, "last_kind", request.kind),  # a law may mark a trial "rejected"
            t0=t0,
            cost=value.total,
            parts=dict(value.parts),
            delta_t=0.0 if wait is None else wait.delta_t,
            reached=True if wait is None else wait.reached,
            u=np.asarray(trial.u),
            y=np.asarray(trial.y),
            x_start=None if x_start is None else np.asarray(x_start),
            x_end=None if trial.x is None else np.asarray(trial.x[-1]),
            x_after=_state_after(plant, wait),
            saturated=getattr(trial, "saturated", None),
        )
        history.append(record)
        history.final_input = law.u
        if on_record is not None:
            on_record(record)
        if record.kind == "nominal":
            if first_nominal is None:
                first_nominal = value.total
            if not math.isfinite(value.total) or value.total > divergence_factor * max(
                first_nominal, 1e-300
            ):
                raise DivergenceError(
                    f"learning diverged at period {index}: cost {value.total:.6g} against "
                    f"{first_nominal:.6g} at the first nominal trial (allowed factor "
                    f"{divergence_factor:g}); reduce the gain K",
                    trial=index,
                    history=history,
                )
    return history

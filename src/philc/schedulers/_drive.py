"""The loop shared by the schedulers (private): step after step, records kept, divergence watched."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..errors import (
    DivergenceError,
    InvalidArgumentError,
    PhilcWarning,
    RestNotReachedError,
    SimulationError,
)
from ..laws.base import Law
from ..laws.state import LawState
from ..plants.base import Plant
from .floors import Floor, floors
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


def _center(plant: Plant, schedule: Repetitive) -> np.ndarray | None:
    if schedule.rest_point is not None:
        return np.asarray(schedule.rest_point)
    rp = getattr(plant, "rest_point", None)
    return None if rp is None else np.asarray(rp)


def step_zero(plant: Plant, schedule: Repetitive | Reset) -> float | None:
    """Step 0 of the repetitive scheme: the first period starts at rest.

    A plant whose state is farther than b from the rest point waits (u = 0) first; if that
    wait ends at ``max_wait`` the run stops before any trial. Returns the wait [s], or None
    when the plant was already at rest (or reports no state).
    """
    if not isinstance(schedule, Repetitive):
        return None
    x, c = plant.state, _center(plant, schedule)
    if x is None or c is None or np.shape(x) != np.shape(c):
        return None
    d = float(np.linalg.norm(np.asarray(x) - c))
    if d <= schedule.b:
        return None
    rest = schedule.after_trial(plant)
    if not rest.reached:
        raise RestNotReachedError(
            f"Step 0: the plant starts {d:.4g} from the rest point x* = {np.round(c, 6).tolist()} "
            f"and did not come within b = {schedule.b:g} of it in max_wait = "
            f"{schedule.max_wait:g} s (distance {rest.distance:.4g} at the end). Check that x* is "
            f"the closed loop's equilibrium (leave [scheduler] rest_point out and philc computes "
            f"it; under gravity set [feedback] gravity_compensation = true), and x0."
        )
    return rest.delta_t


def _unreached_message(k: int, last: TrialRecord, schedule: Repetitive, center: object) -> str:
    c = (
        "the plant's rest point"
        if center is None
        else f"x* = {np.round(np.asarray(center, dtype=float), 6).tolist()}"
    )
    return (
        f"the waits after the last {k} periods (up to period {last.index}) all ended at "
        f"max_wait = {schedule.max_wait:g} s without ‖x − x*‖ ≤ b = {schedule.b:g} ({c}). Check "
        f"that x* is the closed loop's rest point (leave [scheduler] rest_point out and philc "
        f"computes it; under gravity set [feedback] gravity_compensation = true), that b is "
        f"above the measurement noise, and that max_wait is long enough for the PD loop to "
        f"settle (raise KD). [scheduler] stop_unreached = 0 runs on regardless."
    )


def _floor_reached(history: History, factor: float, last: int = 3) -> Floor | None:
    """The largest cost floor (:func:`philc.schedulers.floors.floors`: sensor noise, the
    start-state ball) that the last ``last`` nominal costs are all within ``factor`` of."""
    costs = history.nominal_costs
    if costs.size < last:
        return None
    found = [f for f in floors(history) if f.value is not None and f.value > 0]
    if not found:
        return None
    top = max(found, key=lambda f: f.value or 0.0)
    return top if bool(np.all(costs[-last:] <= factor * (top.value or 0.0))) else None


def _warn_if_too_noisy(history: History, first: float) -> bool:
    """Warn once the noise is known if its floor is above half the first cost; True once decided."""
    est = history.noise
    if est is None:
        return len(history) > 4
    if est.floor > 0.5 * first:
        warnings.warn(
            f"the measurement noise (σ = {_fmt_std(est.std)}, estimated from the {est.source}) "
            f"puts the cost floor at {est.floor:.4g}, {est.floor / max(first, 1e-300):.2g} × the "
            f"first cost {first:.4g}: a single trial can hardly tell a better input from the "
            f"noise; reduce the noise (filter or average the sensor) or raise the reference",
            PhilcWarning,
            stacklevel=3,
        )
    return True


def _fmt_std(std: np.ndarray) -> str:
    return ", ".join(f"{s:.3g}" for s in np.asarray(std))


def _start_explains(record: TrialRecord, last: TrialRecord | None) -> float:
    """The part of a cost that where the trial started explains: the law's ``start_effect``,
    or the whole cost of a nominal trial that measured the last nominal input again (the same
    input; only the start differs)."""
    effect = float(record.info.get("start_effect", 0.0))
    if (
        record.kind == "nominal"
        and last is not None
        and record.u is not None
        and last.u is not None
        and np.array_equal(record.u, last.u)
    ):
        effect = max(effect, float(record.cost))
    return effect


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
    stop_unreached: int = 3,
    rise_factor: float = 0.0,
    rise_updates: int = 3,
    stop_at_floor: float = 0.0,
) -> History:
    """Run ``periods`` periods of :func:`~philc.schedulers.step.step`.

    Stops early (raising, with the history attached) when a nominal cost is not finite or
    exceeds ``divergence_factor`` × the first (:class:`DivergenceError`); when the last
    ``rise_updates`` nominal costs all exceed ``rise_factor`` × the best so far, or × the
    largest change of a cost that the law reports the trial's own start explains (``info``
    entry ``start_effect``, :class:`philc.laws.ModelCurvatureLaw`), or × the largest cost of
    an input measured a second time (a restart), whichever is larger: a cost measured from
    another start is not a diverging one (:class:`DivergenceError`; 0, the
    default here, never: a run from a configuration uses ``[scheduler] rise_factor = 10``); and when ``stop_unreached`` waits in a row end at
    ``max_wait`` (:class:`RestNotReachedError`; 0 never). With ``stop_at_floor`` = f ≥ 1 the
    run ends normally (``history.stopped`` says why) once the last 3 nominal costs are all
    within f × the largest estimated cost floor (:mod:`philc.schedulers.floors`: the sensor
    noise's, or the spread of one input measured from two points of the start-state ball):
    below that a single trial cannot tell an update from what the measurement adds.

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
    if history.cost is None:
        history.cost = cost
    state = initial_state(plant, law, state, history)
    if not len(history):
        check_before_first_trial(plant, cost, state)
    history.final_state = state
    done = history.nominal_costs
    first_nominal: float | None = float(done[0]) if done.size else None
    best = float(np.min(done)) if done.size else math.inf
    rising = 0
    # what measuring from another start explains of a cost: as the law reports it, or the
    # cost of an input measured again
    explained, last = 0.0, None
    for r in history.records:
        explained = max(explained, _start_explains(r, last))
        last = r if r.kind == "nominal" else last
    unreached = 0
    warned_floor = len(history) > 4
    for r in reversed(history.records):
        if r.reached:
            break
        unreached += 1
    if isinstance(schedule, Repetitive) and not all(r.reached for r in history.records):
        schedule = schedule.widened()  # a resumed run: as it was when it stopped
    try:
        if not len(history):
            step_zero(plant, schedule)
        for _ in range(n):
            state, record = step(
                plant, law, state, cost, schedule, index=len(history) + 1, noise=history.noise
            )
            history.append(record)
            history.final_state = state
            if on_record is not None:
                on_record(record)
            unreached = 0 if record.reached else unreached + 1
            if not record.reached and isinstance(schedule, Repetitive) and schedule.b_stalled:
                warnings.warn(
                    f"the wait after period {record.index} ended at max_wait = "
                    f"{schedule.max_wait:g} s without reaching b = {schedule.b:g}: the ball is "
                    f"b_stalled = {schedule.b_stalled:g} from now on ([scheduler] b_stalled)",
                    PhilcWarning,
                    stacklevel=2,
                )
                schedule, unreached = schedule.widened(), 0
            if stop_unreached and unreached >= stop_unreached:
                assert isinstance(schedule, Repetitive)  # a reset's period is always reached
                center = _center(plant, schedule)
                raise RestNotReachedError(
                    _unreached_message(unreached, record, schedule, center), trial=record.index
                )
            if record.kind != "nominal":
                continue
            if first_nominal is None:
                first_nominal = record.cost
            if not warned_floor:
                warned_floor = _warn_if_too_noisy(history, first_nominal)
            reached = _floor_reached(history, stop_at_floor) if stop_at_floor else None
            if reached is not None:
                what = (
                    "noise floor" if reached.name == "sensor noise" else f"floor of {reached.name}"
                )
                history.stopped = (
                    f"{what} reached at period {record.index}: the last 3 accepted costs "
                    f"(now {record.cost:.4g}) are within {stop_at_floor:g} × the floor "
                    f"{reached.value:.4g} ({reached.detail})"
                )
                break
            if not math.isfinite(record.cost) or record.cost > factor * max(first_nominal, 1e-300):
                raise DivergenceError(
                    f"learning diverged at period {record.index}: cost {record.cost:.6g} against "
                    f"{first_nominal:.6g} at the first nominal trial (allowed factor "
                    f"{factor:g}); reduce the gain K",
                    trial=record.index,
                )
            explained = max(explained, _start_explains(record, last))
            last = record
            above = record.cost > rise_factor * max(best, explained)
            rising = rising + 1 if rise_factor > 0 and above else 0
            best = min(best, record.cost)
            if rising >= rise_updates:
                raise DivergenceError(
                    f"learning is diverging at period {record.index}: the last {rising} nominal "
                    f"costs (now {record.cost:.6g}) all exceed {rise_factor:g} × the best so far "
                    f"({best:.6g}); reduce the gain K (or leave it out for lbfgs/bb, which then "
                    f"choose their first step), or raise [scheduler] rise_factor",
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

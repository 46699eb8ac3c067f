r"""One period of learning: the unit every scheduler loops over and a rig user calls directly.

:func:`step` asks the law for its next input, runs it on the plant, scores the trial with the
cost, hands it to the law, and then either waits (the repetitive scheme, Step i(b)) or resets
(reset-based ILC). It returns the law's new state and the period's :class:`TrialRecord`::

    schedule = philc.Repetitive(b=0.05)
    state = law.init(grid.zeros(m))
    for _ in range(200):
        state, record = philc.step(plant, law, state, cost, schedule)
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..errors import InvalidArgumentError, SimulationError
from ..laws.base import Law
from ..laws.state import LawState
from ..noise_level import NoiseEstimate, residual_stats
from ..plants.base import Plant, RestResult
from .history import TrialRecord

__all__ = ["Repetitive", "Reset", "Schedule", "step"]


@dataclass(frozen=True)
class Repetitive:
    r"""Step i(b) of the repetitive scheme: u = 0 until :math:`\|x - x_*\| \le b` (7).

    Parameters
    ----------
    b : float
        Radius of the ball, > 0.
    max_wait : float
        Longest wait after a period [s], > 0; a wait that reaches it is recorded with
        ``reached = False`` and the next period starts from where the plant is.
    rest_point : array_like (n,), optional
        The centre :math:`x_*` of the ball, in the plant's state coordinates. None: the
        plant's own rest point (its initial state ``x0``, stationary by Step 0).
    b_stalled : float, optional
        A larger ball (> b) for the rest of the run once a wait has ended at ``max_wait``
        without reaching b (:meth:`widened`): rest states outside b exist (dry friction's dead
        band), and a wait to b then ends only by chance. None: b throughout.

    Examples
    --------
    >>> Repetitive(b=0.05)
    Repetitive(b=0.05, max_wait=20.0, rest_point=None, b_stalled=None)
    >>> Repetitive(b=0.002, b_stalled=0.07).widened().b
    0.07
    """

    b: float
    max_wait: float = 20.0
    rest_point: tuple[float, ...] | None = None
    b_stalled: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "b", v.positive("b", self.b))
        object.__setattr__(self, "max_wait", v.positive("max_wait", self.max_wait))
        if self.rest_point is not None:
            rp = v.finite_array("rest_point", self.rest_point, (None,))
            object.__setattr__(self, "rest_point", tuple(rp.tolist()))
        if self.b_stalled is not None:
            stalled = v.positive("b_stalled", self.b_stalled)
            if stalled <= self.b:
                raise InvalidArgumentError(
                    f"`b_stalled` must be larger than b = {self.b:g}; got {self.b_stalled!r}"
                )
            object.__setattr__(self, "b_stalled", stalled)

    def widened(self) -> Repetitive:
        """This scheme with the ball ``b_stalled`` (and no further widening)."""
        if self.b_stalled is None:
            return self
        return Repetitive(self.b_stalled, self.max_wait, self.rest_point)

    def after_trial(self, plant: Plant) -> RestResult:
        """Wait with u = 0 until the ball is reached (or ``max_wait``)."""
        center = None if self.rest_point is None else np.asarray(self.rest_point)
        return plant.rest(self.b, self.max_wait, center)


@dataclass(frozen=True)
class Reset:
    """Reset-based ILC: put the plant back to ``x0`` (its own initial state when None).

    Examples
    --------
    >>> Reset(x0=(0.0, 0.0))
    Reset(x0=(0.0, 0.0))
    """

    x0: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.x0 is not None:
            object.__setattr__(self, "x0", tuple(v.finite_array("x0", self.x0, (None,)).tolist()))

    def after_trial(self, plant: Plant) -> None:
        """Reset the plant (no wait: Δt = 0)."""
        plant.reset(None if self.x0 is None else np.asarray(self.x0))


Schedule = Repetitive | Reset


def _check(plant: object, law: object, cost: object, schedule: object) -> None:
    missing = [a for a in ("run", "rest", "reset", "grid", "time") if not hasattr(plant, a)]
    if missing:
        raise InvalidArgumentError(
            f"`plant` must implement the philc.Plant protocol; {type(plant).__name__} lacks {missing}"
        )
    if not isinstance(law, Law):
        raise InvalidArgumentError(
            f"`law` must be a philc.laws.Law (request/update with a LawState); "
            f"got {type(law).__name__}"
        )
    if not isinstance(cost, Cost):
        raise InvalidArgumentError(f"`cost` must be a philc Cost; got {type(cost).__name__}")
    if not isinstance(schedule, (Repetitive, Reset)):
        raise InvalidArgumentError(
            f"`schedule` must be philc.Repetitive(b, ...) or philc.Reset(x0); got {schedule!r}"
        )


def _same_kind(exc: SimulationError, message: str, index: int) -> SimulationError:
    try:
        return type(exc)(message, time=exc.time, trial=index)
    except TypeError:  # a subclass with another signature
        return SimulationError(message, time=exc.time, trial=index)


def _timing(trial: object, wait: object) -> dict | None:
    """The device's timing of the trial and of its wait, merged (None off a device)."""
    a, b = getattr(trial, "timing", None), getattr(wait, "timing", None)
    if a is None and b is None:
        return None
    out = dict(a or {})
    for key, value in (b or {}).items():
        out[f"wait_{key}"] = value
    return out


def step(
    plant: Plant,
    law: Law,
    state: LawState,
    cost: Cost,
    schedule: Repetitive | Reset,
    *,
    index: int | None = None,
    noise: NoiseEstimate | None = None,
) -> tuple[LawState, TrialRecord]:
    """Run one period: request, trial, cost, update, then wait or reset.

    Parameters
    ----------
    plant : Plant
        Runs the trial from its current state.
    law : Law
    state : LawState
        The law's state before the period (``law.init(u0)`` for the first).
    cost : Cost
        Scores the trial (recorded; the law uses its own cost for its gradients).
    schedule : Repetitive or Reset
        What happens after the trial.
    index : int, optional
        The period number to record (``state.trials + 1`` by default).
    noise : NoiseEstimate, optional
        The noise estimated so far (``history.noise``): handed to the law on the trial
        (:attr:`Trial.noise_std`), so that noise-aware laws judge costs against it.

    Notes
    -----
    Behind a :class:`philc.SafePlant` whose :class:`philc.Safety` has a ``step``, a law
    without a trust region of its own is held to it (:meth:`philc.laws.Law.with_step_limit`);
    a trial that left the output envelope goes to :meth:`philc.laws.Law.unsafe` instead of
    :meth:`~philc.laws.Law.update`.

    Returns
    -------
    state : LawState
        The law's state after the period.
    record : TrialRecord

    Raises
    ------
    SimulationError
        If the trial or the wait fails; the message names the period, its kind and t0, and
        the law's state is unchanged (the period did not happen).

    Examples
    --------
    >>> grid = TimeGrid(L=2.0, dt=0.01)
    >>> cost = Cost(Tracking(0.25 * np.sin(np.pi * grid.t / 2.0)[:, None] ** 2))  # rest to rest
    >>> plant = SimulatedPlant(mass_spring_damper(1.0, 4.0, 3.0), grid)
    >>> law = VariationalSymmetryLaw(cost, grid, gain=20.0)
    >>> state = law.init(grid.zeros(1))
    >>> state, record = step(plant, law, state, cost, Repetitive(b=0.01))
    >>> record.kind, round(record.cost, 6), record.reached
    ('nominal', 0.023438, True)
    >>> state, record = step(plant, law, state, cost, Repetitive(b=0.01))
    >>> record.kind, state.iteration
    ('probe', 1)
    """
    _check(plant, law, cost, schedule)
    if not isinstance(state, LawState):
        raise InvalidArgumentError(f"`state` must be a LawState (law.init(u0)); got {state!r}")
    limit = getattr(getattr(plant, "safety", None), "step", None)
    if limit is not None and law.max_step is None:  # a SafePlant's trust region holds the law
        law = law.with_step_limit(limit)
    index = state.trials + 1 if index is None else v.positive_int("index", index)
    request = law.request(state)
    t0 = plant.time
    x_start = plant.state
    where = f"period {index} ({request.kind} trial, starting at t0 = {t0:.6g} s)"
    try:
        trial = plant.run(request.u)
    except SimulationError as exc:  # the same kind (a DeviceError stays one), with the period
        raise _same_kind(exc, f"{where}: {exc}", index) from exc
    value = cost.value(plant.grid, trial.u, trial.y)
    seen = trial if noise is None else replace(trial, noise_std=np.asarray(noise.std))
    unsafe = getattr(trial, "unsafe", None)
    new_state, outcome = law.unsafe(state, seen) if unsafe else law.update(state, seen)
    try:
        wait = schedule.after_trial(plant)
    except SimulationError as exc:
        raise _same_kind(exc, f"{where}, in the wait after it: {exc}", index) from exc
    x_after = wait.x if wait is not None and wait.x is not None else plant.state
    y_true = getattr(trial, "y_true", None)
    true_cost = None if y_true is None else cost.value(plant.grid, trial.u, y_true).total
    wait_ss, wait_n = (None, 0)
    wait_y = None if wait is None else getattr(wait, "y", None)
    if wait_y is not None:
        wait_ss, wait_n = residual_stats(wait_y)
    record = TrialRecord(
        index=index,
        kind=outcome.kind,
        t0=t0,
        cost=value.total,
        parts=dict(value.parts),
        delta_t=0.0 if wait is None else wait.delta_t,
        reached=True if wait is None else wait.reached,
        u=np.asarray(trial.u),
        y=np.asarray(trial.y),
        x_start=None if x_start is None else np.asarray(x_start),
        x_end=None if trial.x is None else np.asarray(trial.x[-1]),
        x_after=None if x_after is None else np.asarray(x_after),
        saturated=getattr(trial, "saturated", None),
        requested=request.kind,
        iteration=new_state.iteration,
        updated=outcome.updated,
        law_state=new_state,
        info=dict(outcome.info),
        true_cost=true_cost,
        wait_ss=wait_ss,
        wait_n=wait_n,
        clipped=getattr(trial, "clipped", None),
        unsafe=unsafe,
        timing=_timing(trial, wait),
    )
    return new_state, record

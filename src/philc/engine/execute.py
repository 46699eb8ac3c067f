"""The loop every run and resume shares: the periods from the history's length to the
planned number, each stored before it counts; the progress bar; a run's end."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TypeVar

from .. import _interrupt
from ..config import Setup
from ..errors import PhilcError
from ..laws.state import LawState
from ..schedulers import History, TrialRecord
from ..schedulers._drive import drive
from ..store import RunStore

__all__ = ["SUMMARY_INTERVAL", "Progress", "execute", "finalize", "with_confirmation"]

#: Seconds between rewrites of summary.json while a run goes on (it is always written at the end,
#: and when a run fails or is interrupted).
SUMMARY_INTERVAL = 1.0


class Progress:
    """A tqdm bar (period, cost, last dt) on a terminal; silent otherwise."""

    def __init__(self, total: int, initial: int, label: str, enabled: bool | None) -> None:
        from tqdm import tqdm

        on = sys.stderr.isatty() if enabled is None else enabled
        self.bar = tqdm(
            total=total,
            initial=initial,
            desc=label,
            unit="period",
            disable=not on,
            file=sys.stderr,
            dynamic_ncols=True,
        )
        self.unreached = 0

    def update(self, rec: TrialRecord, history: History | None = None) -> None:
        wait = f"{rec.delta_t:.3f}s" + ("" if rec.reached else " (max_wait, ball not reached)")
        self.unreached += not rec.reached
        if self.bar.disable:  # nothing shown: the noise estimate is not worth computing
            return
        extra: dict[str, object] = {"unreached": self.unreached} if self.unreached else {}
        est = None if history is None else history.noise
        learned = None if history is None else history.learned
        if est is not None and learned is not None and not est.negligible(learned.cost):
            extra["floor"] = f"{est.floor:.2g} ({learned.cost / est.floor:.3g}×)"
        self.bar.set_postfix(cost=f"{rec.cost:.3g}", dt=wait, kind=rec.kind[0], **extra)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


_H = TypeVar("_H", bound=History)


def execute(
    store: RunStore | None,
    setup: Setup,
    history: _H,
    state: LawState | None,
    planned: int,
    progress: bool | None,
    on_record: Callable[[TrialRecord], None] | None = None,
    confirm: bool = False,
) -> _H:
    """Run the periods from ``len(history)`` to ``planned``, appending to ``history``."""
    spec = setup.spec
    plant, law = setup.plant(), setup.law()
    if confirm:
        plant = with_confirmation(plant, spec.channel_names)
    schedule = setup.schedule()
    done = len(history)
    if done:
        last = history.records[-1]
        if spec.scheduler.kind == "repetitive":
            plant.restore(last.x_after, last.t0 + setup.run_grid.L + last.delta_t, done)
        else:
            plant.restore(setup.x0, 0.0, done)
            plant.reset()
    elif spec.scheduler.kind == "ilc":
        plant.reset()
    if state is None:
        state = setup.initial_state(law)
    bar = Progress(planned, done, spec.name, progress)

    last_summary = [time.monotonic()]

    def record(rec: TrialRecord) -> None:
        if store is not None:
            try:
                store.append(rec, setup.run_grid)
            except BaseException:  # not committed: summary.json must not list it either
                history.discard_last()
                raise
            # summary.json is derived from the trial files and rewritten whole: at most once a
            # second while running (every period would make a run's writes O(n^2): 2.3 s for 200)
            if time.monotonic() - last_summary[0] >= SUMMARY_INTERVAL:
                store.write_summary(history, spec)
                last_summary[0] = time.monotonic()
        bar.update(rec, history)
        if on_record is not None:
            on_record(rec)
        _interrupt.check()  # a stop whose KeyboardInterrupt was dropped (philc._interrupt)

    try:
        if planned > done:
            drive(
                plant,
                law,
                setup.run_cost,
                planned - done,
                schedule,
                state=state,
                on_record=record,
                divergence_factor=spec.scheduler["divergence_factor"],
                history=history,
                stop_unreached=spec.scheduler.get("stop_unreached", 0),
                rise_factor=spec.scheduler["rise_factor"],
                rise_updates=spec.scheduler["rise_updates"],
                stop_at_floor=spec.scheduler.get("stop_at_floor", 0.0),
            )
    except BaseException as exc:
        if store is not None:
            status = "failed" if isinstance(exc, Exception) else "interrupted"
            try:
                store.save_state()
                store.write_summary(history, spec)
                store.set_status(
                    status, error=str(exc) or type(exc).__name__, completed_periods=len(history)
                )
            except (OSError, PhilcError):  # e.g. the disk is still full: the trials are what counts
                pass
        raise
    finally:
        bar.close()
        setup.close()  # a device's connection (a simulated plant has none)
    if store is not None:
        finalize(store, history, setup)
    return history


def with_confirmation(plant, channels: list[str]):  # noqa: ANN001, ANN202 - Plants
    """``--confirm``: the question before each trial, inside the safety envelope (it shows
    what the envelope lets through)."""
    from ..plants.confirm import ConfirmPlant
    from ..safety import SafePlant

    if isinstance(plant, SafePlant):
        plant.plant = ConfirmPlant(plant.plant, channels)
        return plant
    return ConfirmPlant(plant, channels)


def finalize(store: RunStore, history: History, setup: Setup) -> None:
    """The end of a run: the learned input, summary.json, status complete (each idempotent, so
    a run killed anywhere in here is finished by resume)."""
    store.save_state()
    store.write_final_input(history.final_state.u, setup.run_grid)  # type: ignore[union-attr]
    store.write_summary(history, setup.spec)
    extra = {} if history.stopped is None else {"stopped": history.stopped}
    store.set_status("complete", completed_periods=len(history), **extra)

"""Run a spec into a run directory, resume it from its stored state, reproduce the paper."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

import numpy as np

from .. import __version__, _interrupt
from ..config import ConfigError, RunSpec, Setup, build, load_spec
from ..config.preflight import preflight
from ..errors import InvalidArgumentError, PhilcError
from ..laws.base import Law
from ..laws.state import LawState
from ..plants.base import Trial
from ..schedulers import History, TrialRecord
from ..schedulers._drive import drive
from ..store import CorruptRunError, RunStore

__all__ = [
    "run_spec",
    "run_config",
    "resume_run",
    "ResumeResult",
    "finish",
]

#: Seconds between rewrites of summary.json while a run goes on (it is always written at the end,
#: and when a run fails or is interrupted).
SUMMARY_INTERVAL = 1.0


class _Progress:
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


def _execute(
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
        plant = _with_confirmation(plant, spec.channel_names)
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
    bar = _Progress(planned, done, spec.name, progress)

    last_summary = [time.monotonic()]

    def record(rec: TrialRecord) -> None:
        if store is not None:
            try:
                store.append(rec, setup.run_grid)
            except BaseException:  # not committed: summary.json must not list it either
                history.discard_last()
                raise
            # summary.json is derived from the trial files and rewritten whole: at most once a
            # second while running (every period made a 200-period run's writes O(n^2): 2.3 s)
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
        _finalize(store, history, setup)
    return history


def _with_confirmation(plant, channels: list[str]):  # noqa: ANN001, ANN202 - Plants
    """``--confirm``: the question before each trial, inside the safety envelope (it shows
    what the envelope lets through)."""
    from ..plants.confirm import ConfirmPlant
    from ..safety import SafePlant

    if isinstance(plant, SafePlant):
        plant.plant = ConfirmPlant(plant.plant, channels)
        return plant
    return ConfirmPlant(plant, channels)


def _finalize(store: RunStore, history: History, setup: Setup) -> None:
    """The end of a run: the learned input, summary.json, status complete (each idempotent, so
    a run killed anywhere in here is finished by resume)."""
    store.save_state()
    store.write_final_input(history.final_state.u, setup.run_grid)  # type: ignore[union-attr]
    store.write_summary(history, setup.spec)
    extra = {} if history.stopped is None else {"stopped": history.stopped}
    store.set_status("complete", completed_periods=len(history), **extra)


def run_spec(
    spec: RunSpec | dict | str | Path,
    out: str | Path | None = None,
    *,
    periods: int | None = None,
    force: bool = False,
    progress: bool | None = None,
    on_record: Callable[[TrialRecord], None] | None = None,
    confirm: bool = False,
    sync: str = "period",
    report: bool = False,
    figures: bool = True,
    gifs: bool = True,
) -> History:
    """Run a spec (or a configuration dict or TOML path), into the run directory ``out`` if given.

    Without ``out`` the run stays in memory (studies use this). ``on_record`` is called with
    each period's record once it is complete (and stored). ``confirm`` asks on the terminal
    before every trial (:class:`philc.plants.confirm.ConfirmPlant`). ``sync`` is how periods
    reach the disk (:class:`philc.store.RunStore`): "period" (each synced before it counts)
    or "end" (the run synced when it ends; sweeps of simulated plants). With ``report``,
    report.md (and, with ``figures``, the figures; ``gifs``, the animations) are written by
    :func:`finish` before the directory's lock is released, so that no second writer can
    replace the run while its report reads it back.
    """
    spec = load_spec(spec)
    if periods is not None:
        if isinstance(periods, bool) or not isinstance(periods, int) or periods < 1:
            raise InvalidArgumentError(f"`periods` must be a positive integer; got {periods!r}")
        spec = spec.with_({"scheduler.periods": periods})
    setup = build(spec)
    setup.law()  # every check that needs no experiment runs before the first trial
    preflight(setup)
    history = History(setup.run_grid, channels=tuple(spec.channel_names), cost=setup.run_cost)
    if out is None:
        return _execute(None, setup, history, None, spec.periods, progress, on_record, confirm)
    store = RunStore(out, sync=sync)
    store.acquire()
    try:
        # a black box: keep its rest point, so that the run is read back without the plant
        rest = setup.rest_point.tolist() if setup.system is None else None
        store.create(
            spec, spec.periods, __version__, force=force, trials=setup.trials, rest_point=rest
        )
        history = _execute(store, setup, history, None, spec.periods, progress, on_record, confirm)
        if report:
            finish(store.path, gifs=gifs, figures=figures)
        return history
    finally:
        store.release()


run_config = run_spec


@dataclass
class ResumeResult(History):
    """The history of a resumed run; ``notes`` says what resume found and did."""

    notes: list[str] = field(default_factory=list)


def _check_unchanged(store: RunStore, meta: dict, spec: RunSpec) -> None:
    if meta.get("philc_version") != __version__:
        raise ConfigError(
            f"`{store.path}` was written by philc {meta.get('philc_version')}; this is philc "
            f"{__version__}. A resumed run must use the same version to stay bit-identical; "
            f"install philc {meta.get('philc_version')} or start a new run."
        )
    if spec.fingerprint() == meta.get("fingerprint"):
        return
    changes = []
    try:
        stored = RunSpec.from_dict(meta["config"], f"{store.path}/run.json")
        changes = [
            f"{k}: {a!r} -> {b!r}"
            for k, a, b in stored.diff(spec)
            if k not in ("name", "scheduler.periods")
        ]
    except (PhilcError, KeyError):
        pass
    what = (
        "; ".join(changes)
        if changes
        else "the configuration differs from the one stored in run.json"
    )
    raise ConfigError(
        f"`{store.path}/config.toml` was changed after the run started ({what}). Resuming would "
        f"mix two configurations in one run: restore those keys, or start a new run with "
        f"`philc run` on the edited file."
    )


def _verify_request(law: Law, state: LawState, rec: TrialRecord, setup: Setup) -> None:
    req = law.request(state)
    safety = setup.safety()
    sent = req.u if safety is None else safety.limit_input(setup.run_grid, req.u)[0]
    if req.kind != rec.requested or not np.array_equal(sent, rec.u):
        raise CorruptRunError(
            f"period {rec.index}: the stored law state does not reproduce the stored input "
            f"(asked for a {req.kind} trial, the run applied a {rec.requested} trial"
            f"{'' if req.kind != rec.requested else ' with another input'}); the run directory "
            f"was changed or written by another philc"
        )


def _replay(
    law: Law,
    setup: Setup,
    history: History,
    digests: list[str],
    start: int = 0,
    state: LawState | None = None,
) -> LawState:
    """The law's state after the last stored trial, recomputed by replaying the law's updates
    on the trials after period ``start`` from ``state``, the state after it (the initial
    state when ``start`` is 0); each request and each state is checked against the store.

    Each update sees the noise estimated from the periods before it (:attr:`History.noise`),
    as :func:`philc.step` showed it to the law."""
    if state is None:
        state = setup.initial_state(law)
    before = History(history.grid, list(history.records[:start]), cost=history.cost)
    for rec, digest in zip(history.records[start:], digests[start:], strict=True):
        _verify_request(law, state, rec, setup)
        x = None if rec.x_start is None else np.asarray(rec.x_start)[None]
        noise = before.noise
        trial = Trial(
            rec.t0,
            history.grid.t,
            rec.u,
            rec.y,
            x,
            unsafe=rec.unsafe,
            noise_std=None if noise is None else np.asarray(noise.std),
        )
        state, _ = (law.unsafe if rec.unsafe else law.update)(state, trial)
        before.append(rec)
        if digest and state.digest() != digest:
            raise CorruptRunError(
                f"period {rec.index}: replaying the stored trials gives another law state than "
                f"the run stored; the run cannot be continued bit for bit"
            )
    return state


def _stored_state(
    store: RunStore, law: Law, setup: Setup, history: History, digests: list[str]
) -> tuple[LawState, str | None]:
    """The law's state after the last stored period: the stored one when it is there (its
    request checked against the state before it when that is stored too), else the newest
    stored state brought forward by :func:`_replay`; and a note when it was recomputed."""
    done = len(history)
    start, state = store.newest_state(digests)
    if start == done and state is not None:
        previous = (
            setup.initial_state(law) if done == 1 else store.read_state(done - 1, digests[-2])
        )
        if previous is not None:
            _verify_request(law, previous, history.records[-1], setup)
        return state, None
    state = _replay(law, setup, history, digests, start, state)
    since = "the stored trials" if start == 0 else f"the state after period {start}"
    updates = done - start
    return state, (
        f"the law state after period {done} was not stored; recomputed it from {since} "
        f"({updates} update{'s' if updates != 1 else ''} replayed)"
    )


def resume_run(
    out: str | Path,
    *,
    periods: int | None = None,
    progress: bool | None = None,
    confirm: bool = False,
    report: bool = False,
    figures: bool = True,
    gifs: bool = True,
) -> ResumeResult:
    """Continue an interrupted run to its planned number of periods (or to ``periods``).

    ``report``, ``figures``, ``gifs``: as :func:`run_spec` (a run with nothing to do keeps the
    report it has).

    The law continues from the state stored with the last period (checked against its
    digest, and by recomputing the last input from the state before it); the plant from the
    state after the last wait. A run whose ``config.toml`` no longer matches the fingerprint
    in ``run.json`` is refused, naming the keys that changed. A finished run is left as it is.
    """
    store = RunStore(out)
    store.require_run()
    note = store.acquire()
    try:
        notes = store.notes
        if note:
            notes.append(note)
        spec = store.read_spec()
        meta = store.read_meta(repair=True)
        store.sync = meta.get("sync", "period")  # as the run was started
        _check_unchanged(store, meta, spec)
        planned = int(meta["planned_periods"]) if periods is None else int(periods)
        setup = build(spec, rest_point=meta.get("rest_point"))
        before, now = meta.get("trials"), setup.trials
        if before is not None and before.split(":")[0] != now.split(":")[0]:
            notes.append(
                f"the run's trials were computed as {before}, here as {now}: the periods from "
                f"here on agree with an uninterrupted run to rounding, not bit for bit"
            )
        loaded = store.load_history(setup.run_grid, repair=True)
        notes.extend(loaded.notes)
        history = ResumeResult(
            setup.run_grid,
            loaded.history.records,
            channels=tuple(spec.channel_names),
            cost=setup.run_cost,
            notes=notes,
        )
        law = setup.law()
        done = len(history)
        if done >= planned or (meta.get("stopped") and periods is None):
            if done:
                history.final_state, _ = _stored_state(store, law, setup, history, loaded.digests)
            history.stopped = meta.get("stopped")
            why = f"; it stopped early: {meta['stopped']}" if meta.get("stopped") else ""
            finalized = (
                meta.get("status") == "complete" and (store.path / "final_input.nc").exists()
            )
            if done and not finalized:  # killed after its last period, before the end
                _finalize(store, history, setup)
                notes.append(
                    f"all {done} periods were stored but the run was not finalized (stopped "
                    f"after its last trial); wrote final_input.nc, summary.json and the status"
                )
                if report:
                    finish(store.path, gifs=gifs, figures=figures)
                return history
            _rebuild_summary(store, history, spec, notes)
            notes.append(f"the run is complete ({done} of {planned} periods){why}; nothing to do")
            return history
        state = None
        if done:
            state, recomputed = _stored_state(store, law, setup, history, loaded.digests)
            if recomputed:
                notes.append(recomputed)
        if planned != int(meta["planned_periods"]):
            store.set_status("running", planned_periods=planned)
        else:
            store.set_status("running")
        resumed = _execute(store, setup, history, state, planned, progress, confirm=confirm)
        if report:
            finish(store.path, gifs=gifs, figures=figures)
        return resumed
    finally:
        store.release()


def _rebuild_summary(store: RunStore, history: History, spec: RunSpec, notes: list[str]) -> None:
    """summary.json is derived from the trials: write it again when missing or damaged."""
    path = store.path / "summary.json"
    try:
        import json

        ok = len(json.loads(path.read_text())["periods"]) == len(history)
    except (OSError, ValueError, KeyError, TypeError):
        ok = False
    if not ok:
        store.write_summary(history, spec)
        notes.append("summary.json was missing or damaged; rebuilt it from the trials")


def finish(
    run_dir: str | Path,
    *,
    gifs: bool = True,
    figures: bool = True,
    seconds: dict[str, float] | None = None,
) -> list[Path]:
    """Draw the figures (unless ``figures`` is False) and write ``report.md``; return the files.

    ``seconds``, if given, receives the wall time of the figures, the GIFs and the report.
    """
    from ..report import write_report

    files = []
    if figures:  # matplotlib only when drawing
        from .figures import draw_run

        files = draw_run(run_dir, gifs=gifs, seconds=seconds)
    t = time.perf_counter()
    report = write_report(run_dir)
    if seconds is not None:
        seconds["report"] = time.perf_counter() - t
    return [*files, report]

"""Resume a stored run: replay its trials into the law (each request checked against the
stored input), continue from the stored law state, finish what a killed run left undone."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..config import ConfigError, RunSpec, Setup, build
from ..errors import PhilcError
from ..laws.base import Law
from ..laws.state import LawState
from ..plants.base import Trial
from ..schedulers import History, TrialRecord
from ..store import CorruptRunError, RunStore
from .execute import execute, finalize
from .figures import finish

__all__ = ["ResumeResult", "resume_run"]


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
                finalize(store, history, setup)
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
        resumed = execute(store, setup, history, state, planned, progress, confirm=confirm)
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

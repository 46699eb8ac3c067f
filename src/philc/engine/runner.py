"""Run a spec into a run directory (or in memory); with :func:`resume_run` and :func:`finish`,
the runner's whole face: run, resume, the report and figures under the run's lock."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from .. import __version__
from ..config import RunSpec, build, load_spec
from ..config.preflight import preflight
from ..errors import InvalidArgumentError
from ..schedulers import History, TrialRecord
from ..store import RunStore
from .execute import execute
from .figures import finish
from .resume import ResumeResult, resume_run

__all__ = [
    "run_spec",
    "run_config",
    "resume_run",
    "ResumeResult",
    "finish",
]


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
        return execute(None, setup, history, None, spec.periods, progress, on_record, confirm)
    store = RunStore(out, sync=sync)
    store.acquire()
    try:
        # a black box: keep its rest point, so that the run is read back without the plant
        rest = setup.rest_point.tolist() if setup.system is None else None
        store.create(
            spec, spec.periods, __version__, force=force, trials=setup.trials, rest_point=rest
        )
        history = execute(store, setup, history, None, spec.periods, progress, on_record, confirm)
        if report:
            finish(store.path, gifs=gifs, figures=figures)
        return history
    finally:
        store.release()


run_config = run_spec

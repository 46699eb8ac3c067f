"""Run a configuration into a run directory, resume it, reproduce the paper (used by the CLI)."""

from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path

from .. import __version__
from ..config import Setup, build, load
from ..errors import InvalidArgumentError, SimulationError
from ..plants.base import Trial
from ..schedulers import History, TrialRecord, run_ilc, run_repetitive
from ..store import RunStore

__all__ = [
    "PAPER_CONFIGS",
    "MUJOCO_CONFIGS",
    "paper_config_path",
    "run_config",
    "resume_run",
    "replay",
    "finish",
    "reproduce",
]

#: The configurations shipped with philc, by the name ``philc reproduce`` knows them.
PAPER_CONFIGS = {
    "tracking": "tracking.toml",
    "optimal": "optimal.toml",
    "rest-to-rest": "rest_to_rest.toml",
}
#: The same problems on the MuJoCo model of the arm (``philc run`` these by path).
MUJOCO_CONFIGS = {
    "tracking-mujoco": "tracking_mujoco.toml",
    "optimal-mujoco": "optimal_mujoco.toml",
}


def paper_config_path(name: str) -> Path:
    """The path of a shipped configuration ("tracking", "optimal", "rest-to-rest")."""
    known = {**PAPER_CONFIGS, **MUJOCO_CONFIGS}
    if name not in known:
        raise InvalidArgumentError(f"`name` must be one of {sorted(known)}; got {name!r}")
    return Path(str(resources.files("philc.experiments").joinpath(known[name])))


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

    def update(self, rec: TrialRecord) -> None:
        self.bar.set_postfix(cost=f"{rec.cost:.3g}", dt=f"{rec.delta_t:.3f}s", kind=rec.kind[0])
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def _execute(
    store: RunStore, setup: Setup, history: History | None, planned: int, progress: bool | None
) -> History:
    cfg = setup.config
    s = cfg["scheduler"]
    done = 0 if history is None else len(history)
    bar = _Progress(planned, done, cfg["name"], progress)
    plant, law = setup.plant(), setup.law()
    if history is not None and len(history):
        replay(law, history)
        last = history.records[-1]
        if s["kind"] == "repetitive":
            plant.restore(last.x_after, last.t0 + setup.grid.L + last.delta_t)

    hist = history if history is not None else History(setup.grid)

    def on_record(rec: TrialRecord) -> None:
        store.append(rec, setup.grid)
        store.write_summary(hist, cfg)
        bar.update(rec)

    remaining = planned - done
    try:
        if remaining > 0:
            if s["kind"] == "repetitive":
                run_repetitive(
                    plant,
                    law,
                    setup.cost,
                    remaining,
                    s["b"],
                    s["max_wait"],
                    on_record=on_record,
                    history=hist,
                )
            else:
                run_ilc(
                    plant, law, setup.cost, remaining, setup.x0, on_record=on_record, history=hist
                )
    except SimulationError as exc:
        store.set_status("failed", error=str(exc))
        raise
    finally:
        bar.close()
    hist.final_input = law.u
    store.write_final_input(law.u, setup.grid)
    store.write_summary(hist, cfg)
    store.set_status("complete", completed_periods=len(hist))
    return hist


def replay(law: object, history: History) -> None:
    """Bring a fresh law to the state it had after the stored trials (bit for bit)."""
    import numpy as np

    for rec in history.records:
        req = law.next_input()  # type: ignore[attr-defined]
        if req.kind != rec.kind or not np.array_equal(req.u, rec.u):
            raise InvalidArgumentError(
                f"period {rec.index} does not replay from the stored configuration: the run "
                f"directory was changed or written by another philc version"
            )
        law.observe(Trial(rec.t0, history.grid.t, rec.u, rec.y))  # type: ignore[attr-defined]


def run_config(
    config: dict | str | Path,
    out: str | Path,
    *,
    periods: int | None = None,
    force: bool = False,
    progress: bool | None = None,
) -> History:
    """Run a configuration (a resolved dict or a TOML path) into the run directory ``out``."""
    cfg = load(config) if isinstance(config, (str, Path)) else config
    if periods is not None:
        if isinstance(periods, bool) or not isinstance(periods, int) or periods < 1:
            raise InvalidArgumentError(f"`periods` must be a positive integer; got {periods!r}")
        cfg = {**cfg, "scheduler": {**cfg["scheduler"], "periods": periods}}
    setup = build(cfg)
    store = RunStore(out)
    planned = int(cfg["scheduler"]["periods"])
    store.create(cfg, planned, __version__, force=force)
    return _execute(store, setup, None, planned, progress)


def resume_run(out: str | Path, *, progress: bool | None = None) -> History:
    """Continue an interrupted run to its planned number of periods."""
    store = RunStore(out)
    meta = store.read_meta()
    cfg = store.read_config()
    setup = build(cfg)
    history = store.load_history(setup.grid)
    history.final_input = None
    return _execute(store, setup, history, int(meta["planned_periods"]), progress)


def finish(run_dir: str | Path, *, gifs: bool = True, figures: bool = True) -> list[Path]:
    """Draw the figures (unless ``figures`` is False) and write ``report.md``; return the files."""
    from ..plotting.run import draw_run
    from ..report import write_report

    files = draw_run(run_dir, gifs=gifs) if figures else []
    return [*files, write_report(run_dir)]


def reproduce(
    name: str,
    out: str | Path = "results",
    *,
    periods: int | None = None,
    force: bool = False,
    gifs: bool = True,
    figures: bool = True,
    progress: bool | None = None,
) -> dict[str, Path]:
    """Run the shipped configuration(s) ``name`` ("all" for every one) into ``out/<name>``."""
    names = list(PAPER_CONFIGS) if name == "all" else [name]
    for n in names:
        paper_config_path(n)  # validates the name before anything runs
    done: dict[str, Path] = {}
    for n in names:
        target = Path(out) / n
        run_config(paper_config_path(n), target, periods=periods, force=force, progress=progress)
        finish(target, gifs=gifs, figures=figures)
        done[n] = target
    return done

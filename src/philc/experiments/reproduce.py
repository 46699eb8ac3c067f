"""``philc reproduce``: the configurations shipped with philc (the paper's problems, on the JAX
arm and on its MuJoCo model), run into ``out/<name>`` with their figures and report, the
problems side by side in processes."""

from __future__ import annotations

import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from ..config import RunSpec
from ..engine.runner import finish, run_spec
from ..errors import InvalidArgumentError

__all__ = [
    "PAPER_CONFIGS",
    "MUJOCO_CONFIGS",
    "paper_config_path",
    "paper_spec",
    "Reproduced",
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
    """The path of a shipped configuration ("tracking", "optimal", "rest-to-rest", ...)."""
    known = {**PAPER_CONFIGS, **MUJOCO_CONFIGS}
    if name not in known:
        raise InvalidArgumentError(f"`name` must be one of {sorted(known)}; got {name!r}")
    return Path(str(resources.files("philc.experiments").joinpath(known[name])))


def paper_spec(name: str) -> RunSpec:
    """The shipped configuration ``name`` as a spec."""
    return RunSpec.from_toml(paper_config_path(name))


@dataclass(frozen=True)
class Reproduced:
    """One reproduced problem: its run directory and the wall time of each part [s]."""

    name: str
    path: Path
    seconds: dict[str, float]


def _worker_cache(cache: str | None) -> None:
    if cache is not None:  # a worker process: the parent's compilation cache
        from ..compile_cache import enable_compilation_cache

        enable_compilation_cache(cache)


def _learn(
    name: str,
    target: str,
    periods: int | None,
    force: bool,
    progress: bool | None,
    cache: str | None,
) -> float:
    """Run one shipped configuration into ``target``; its wall time (also a pool task)."""
    _worker_cache(cache)
    t = time.perf_counter()
    run_spec(paper_config_path(name), target, periods=periods, force=force, progress=progress)
    return time.perf_counter() - t


def _draw(target: str, part: str, cache: str | None) -> dict[str, float]:
    """One drawing part of a run, "figures", "GIFs" or "report" (a pool task); its wall time."""
    _worker_cache(cache)
    seconds: dict[str, float] = {}
    if part == "report":
        finish(target, figures=False, seconds=seconds)
        return seconds
    from ..engine.figures import draw_run

    draw_run(target, figures=part == "figures", gifs=part == "GIFs", seconds=seconds)
    return {part: seconds[part]}


def _reproduce_one(
    name: str,
    target: str,
    periods: int | None,
    force: bool,
    gifs: bool,
    figures: bool,
    progress: bool | None,
) -> Reproduced:
    """Run one shipped configuration and draw it, timing each part."""
    seconds = {"learning": _learn(name, target, periods, force, progress, None)}
    finish(target, gifs=gifs, figures=figures, seconds=seconds)
    return Reproduced(name, Path(target), seconds)


def _reproduce_parallel(
    jobs: list[tuple], pool: int, gifs: bool, figures: bool
) -> list[Reproduced]:
    """The problems' parts as tasks of one pool of spawned processes: each problem's learning,
    then its figures and its GIFs side by side, then its report (which lists the figures)."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait

    from ..compile_cache import worker_cache

    found = worker_cache(None)  # this process's cache, if it has one
    cache = None if found is None else str(found)
    drawing = [p for p, on in (("figures", figures), ("GIFs", figures and gifs)) if on]
    seconds: dict[str, dict[str, float]] = {job[0]: {} for job in jobs}
    left = {job[0]: len(drawing) for job in jobs}
    ctx = multiprocessing.get_context("spawn")  # JAX is not fork-safe
    with ProcessPoolExecutor(pool, mp_context=ctx) as ex:
        tasks: dict[Future[Any], tuple[str, str, str]] = {
            ex.submit(_learn, name, target, periods, force, False, cache): (
                name,
                target,
                "learning",
            )
            for name, target, periods, force in jobs
        }
        try:
            while tasks:
                done, _ = wait(tasks, return_when=FIRST_COMPLETED)
                for future in done:
                    name, target, part = tasks.pop(future)
                    result: Any = future.result()
                    if part == "learning":
                        seconds[name]["learning"] = result
                        after = drawing or ["report"]
                    elif part == "report":
                        seconds[name].update(result)
                        after = []
                    else:
                        seconds[name].update(result)
                        left[name] -= 1
                        after = [] if left[name] else ["report"]
                    for p in after:
                        tasks[ex.submit(_draw, target, p, cache)] = (name, target, p)
        except BaseException:
            ex.shutdown(cancel_futures=True)
            raise
    return [Reproduced(name, Path(target), seconds[name]) for name, target, *_ in jobs]


def reproduce(
    name: str,
    out: str | Path = "results",
    *,
    periods: int | None = None,
    force: bool = False,
    gifs: bool = True,
    figures: bool = True,
    progress: bool | None = None,
    workers: int | None = None,
) -> list[Reproduced]:
    """Run the shipped configuration(s) ``name`` ("all" for every one) into ``out/<name>``.

    With several problems and ``workers`` != 1, the parts of the problems (learning; then
    figures and GIFs side by side; then the report) are tasks of ``min(problems, cores)``
    spawned processes (default), which share this process's compilation cache; the numbers are
    those of a sequential run.
    """
    import os

    names = list(PAPER_CONFIGS) if name == "all" else [name]
    for n in names:
        paper_config_path(n)  # validates the name before anything runs
    jobs = [(n, str(Path(out) / n), periods, force) for n in names]
    pool = min(len(names), workers or os.cpu_count() or 1)
    if pool <= 1:
        return [_reproduce_one(*job, gifs, figures, progress) for job in jobs]
    return _reproduce_parallel(jobs, pool, gifs, figures)

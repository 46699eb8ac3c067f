r"""Running a sweep on Dask: every point a normal run directory, resumable, one dataset.

``<out>/sweep.json`` records the sweep's points (their keys and coordinates); each point runs in
``<out>/points/<key>/`` exactly as ``philc run`` would (so ``philc plot``, ``philc resume`` and
``philc status`` work on it). A rerun skips complete points, resumes interrupted ones and starts
the rest. The engine is Dask distributed: a ``LocalCluster`` of worker processes (one thread
each, spawned, sharing this process's persistent compilation cache, :mod:`philc.compile_cache`,
or ``<out>/.jax-cache`` when this process has none) by default, or an existing scheduler
(``address``). ``<out>/results.nc`` holds the combined ``xarray`` dataset.
"""

from __future__ import annotations

import json
import os
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..compile_cache import worker_cache
from ..config import ConfigError
from ..errors import InvalidArgumentError, PhilcError
from ..store import DirectoryLock, atomic_write_bytes
from .cluster import dask_client
from .sweep import SweepSpec

if TYPE_CHECKING:
    from ..schedulers import History

__all__ = ["run_sweep", "SweepResult", "point_metrics"]

_METRICS = (
    "final_cost",
    "best_cost",
    "first_cost",
    "ratio",
    "periods_to_1e-2",
    "periods_to_1e-3",
    "delta_t_final",
    "reached_fraction",
    "saturated",
    "monotone",
    "periods",
    "rejected_fraction",
    "unsafe_fraction",
    "noise_floor",
    "true_cost",
    "true_over_floor",
)


def point_metrics(history: Any) -> dict[str, float]:
    """What the dataset keeps of one run (nan where it has no value)."""
    # the period's cost, without the observation tail's term (so laws with and without the
    # tail compare on the same cost)
    nominal = history.nominal
    c = np.array([r.cost - r.parts.get("tail", 0.0) for r in nominal], dtype=float)
    dt = np.asarray(history.delta_t, dtype=float)
    out = {k: float("nan") for k in _METRICS}
    out["periods"] = float(len(history))
    if c.size:
        out.update(
            final_cost=c[-1],
            best_cost=float(np.min(c)),
            first_cost=c[0],
            ratio=c[0] / c[-1] if c[-1] > 0 else float("inf"),
            monotone=float(bool(np.all(np.diff(c) <= 0))),
        )
        for label, factor in (("periods_to_1e-2", 1e-2), ("periods_to_1e-3", 1e-3)):
            hit = [r.index for r, v in zip(nominal, c, strict=True) if v <= factor * c[0]]
            out[label] = float(hit[0]) if hit else float("nan")
    if len(history):
        out["rejected_fraction"] = float(np.mean([k == "rejected" for k in history.kinds]))
        out["unsafe_fraction"] = float(np.mean([k == "unsafe" for k in history.kinds]))
    learned = history.learned
    if learned is not None and learned.true_cost is not None:
        out["true_cost"] = learned.true_cost  # the run's cost (with the tail term, as the floor)
    est = history.noise
    if est is not None and est.floor > 0:
        out["noise_floor"] = est.floor
        if learned is not None and learned.true_cost is not None:
            out["true_over_floor"] = learned.true_cost / est.floor
    if dt.size:
        out["delta_t_final"] = float(np.median(dt[-10:]))
        out["reached_fraction"] = float(np.mean([r.reached for r in history.records]))
        out["saturated"] = float(history.saturated_samples)
    return {k: float(v) for k, v in out.items()}


def _run_points(
    jobs: list[tuple[str, dict, str | None, str, str]],
) -> list[tuple[str, dict, str | None]]:
    """A Dask task: run (or resume, or read) each point; (key, metrics, error) per point."""
    import dask

    # xarray takes its netCDF file locks from the active Dask scheduler: on a worker that is a
    # distributed lock, a scheduler round trip per file access (runs 3x slower); each run
    # directory has its own lock file, so process-local locks are enough
    with dask.config.set(scheduler="synchronous"):
        return _run_points_here(jobs)


def _run_points_here(
    jobs: list[tuple[str, dict, str | None, str, str]],
) -> list[tuple[str, dict, str | None]]:
    from ..config import RunSpec, build
    from ..store import CorruptRunError, RunStore
    from .runner import resume_run, run_spec

    out = []
    for key, raw, base_dir, folder, sync in jobs:
        spec = RunSpec.from_dict(raw, f"<sweep point {key}>", None, base_dir)
        path = Path(folder)
        error = None
        history: History | None
        try:
            if (path / "run.json").is_file():
                try:
                    history = resume_run(path, progress=False)  # a finished run is only read
                except CorruptRunError:
                    if RunStore(path).read_meta().get("sync") != "end":
                        raise
                    # a point not synced when the machine went down: a simulation, run again
                    _set_aside(path)
                    history = run_spec(spec, path, progress=False, sync=sync)
            else:
                history = run_spec(spec, path, progress=False, sync=sync)
        except PhilcError as exc:  # diverged, failed simulation, ...: a result, not a crash
            history = getattr(exc, "history", None)
            error = f"{type(exc).__name__}: {exc}"
            if history is None:  # e.g. refused before the first trial, or a resume that failed
                try:
                    history = RunStore(path).load_history(build(spec).run_grid).history
                except (OSError, PhilcError):
                    history = None
        metrics = point_metrics(history) if history is not None and len(history) else {}
        out.append((key, metrics, error))
    return out


def _set_aside(path: Path) -> None:
    """Move a damaged point directory to ``<sweep>/damaged/<key>.<n>`` (kept for a look)."""
    aside = path.parent.parent / "damaged"
    aside.mkdir(exist_ok=True)
    n = 1
    while (aside / f"{path.name}.{n}").exists():
        n += 1
    os.replace(path, aside / f"{path.name}.{n}")


@dataclass
class SweepResult:
    """The combined results: ``dataset`` (xarray) and where it lives."""

    path: Path
    dataset: Any

    def table(self) -> str:
        return str(self.dataset)

    def plot(self, var: str = "final_cost", ax=None):  # noqa: ANN001, ANN201
        from ..plotting.sweep import plot_sweep

        return plot_sweep(self.dataset, var, ax=ax)


def _check_previous(out: Path, sweep: SweepSpec) -> None:
    meta = out / "sweep.json"
    if meta.is_file():
        old = json.loads(meta.read_text())
        if old.get("digest") != sweep.digest():
            raise ConfigError(
                f"{out} holds another sweep (its points differ from {sweep.source}'s); choose "
                f"another --out or remove it"
            )


def run_sweep(
    sweep: SweepSpec | str | Path,
    out: str | Path,
    *,
    address: str | None = None,
    workers: int | None = None,
    progress: bool | None = None,
    on_point: Callable[[str, dict, str | None], None] | None = None,
    figures: str | Path | None = None,
) -> SweepResult:
    """Run every point of a sweep (skipping complete ones) and write ``results.nc``.

    Parameters
    ----------
    sweep : SweepSpec or path of a sweep TOML
    out : path
        The sweep directory.
    address : str, optional
        A running Dask scheduler (``tcp://host:8786``); a ``LocalCluster`` when None.
    workers : int, optional
        Worker processes of the local cluster (the number of cores by default).
    progress : bool, optional
        Show a progress bar (default: when standard error is a terminal).
    on_point : callable, optional
        Called as ``on_point(key, metrics, error)`` as each point finishes.
    figures : path, optional
        Draw the dataset's figures (:func:`philc.engine.figures.sweep_figures`) into this
        folder (in this process, while the local cluster closes).

    Raises
    ------
    RunLockedError
        If another live process is running a sweep into ``out`` (``sweep.lock``).
    """
    sweep = sweep if isinstance(sweep, SweepSpec) else SweepSpec.from_toml(sweep)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError(f"`{out}` is a file, not a directory; choose another --out")
    with DirectoryLock(out, "sweep.lock"):  # one writer per sweep directory
        return _run_sweep(sweep, out, address, workers, progress, on_point, figures)


class _Preload(threading.Thread):
    """What the end of a sweep needs, loaded in a thread of this process while the workers
    start and run points: xarray (whose first dataset imports ``dask.array`` to check for its
    arrays) and, when figures are drawn, matplotlib with its fonts. A failure is left to the
    same import in the main thread, which reports it."""

    def __init__(self, figures: bool) -> None:
        super().__init__(name="philc-sweep-preload", daemon=True)
        self.figures = figures
        self.start()

    def run(self) -> None:
        import io

        try:
            import xarray as xr

            xr.DataArray(np.zeros(2), dims="i").median()  # a first reduction imports its engine
            if self.figures:
                from matplotlib.figure import Figure

                from ..plotting import figures, sweep  # noqa: F401

                fig = Figure(figsize=(1, 1))
                fig.add_subplot().set_title("0")  # loads the fonts the figures' text uses
                for ext in ("png", "pdf"):
                    fig.savefig(io.BytesIO(), format=ext)
        except Exception:  # noqa: BLE001, S110 - reported by the main thread's own import
            pass


class _Drawing(threading.Thread):
    """The dataset's figures drawn in a thread of this process while the cluster closes (its
    workers' exit is mostly waiting); :meth:`result` joins and re-raises what failed."""

    def __init__(self, ds: Any, folder: Path, progress: bool) -> None:
        super().__init__(name="philc-sweep-figures")
        self.ds, self.folder, self.progress = ds, Path(folder), progress
        self.error: BaseException | None = None
        self.start()

    def run(self) -> None:
        from tqdm import tqdm

        from ..plotting.sweep import figure_stems, render_figure
        from .figures import write_figure

        try:
            stems = figure_stems(self.ds)
            with tqdm(total=len(stems), unit="figure", disable=not self.progress) as bar:
                for stem in stems:
                    write_figure(self.folder, stem, render_figure(self.ds, stem))
                    bar.update(1)
        except BaseException as exc:  # noqa: BLE001 - handed to the caller by result()
            self.error = exc

    def result(self) -> None:
        self.join()
        if self.error is not None:
            raise self.error


def _run_sweep(sweep, out, address, workers, progress, on_point, figures):  # noqa: ANN001, ANN202, PLR0913
    from distributed import as_completed
    from tqdm import tqdm

    _check_previous(out, sweep)
    points_dir = out / "points"
    points_dir.mkdir(exist_ok=True)
    atomic_write_bytes(
        out / "sweep.json",
        json.dumps(
            {
                "source": sweep.source,
                "digest": sweep.digest(),
                "dims": sweep.dims,
                "points": [
                    {
                        "key": p.key,
                        "coords": {k: _jsonable(v) for k, v in p.coords.items()},
                        "changes": {k: _jsonable(v) for k, v in p.changes.items()},
                    }
                    for p in sweep.points
                ],
            },
            indent=1,
        ).encode(),
    )
    runs, same_as = _distinct(sweep, points_dir)
    jobs = [
        (p.key, p.spec.to_dict(), p.spec.base_dir, str(points_dir / p.key), sweep.sync)
        for p in runs
    ]
    results: dict[str, tuple[dict, str | None]] = {}
    cache = worker_cache(out / ".jax-cache")
    preload = _Preload(figures is not None)
    with dask_client(address, workers or os.cpu_count() or 1, cache) as client:
        batches = [jobs[i : i + sweep.batch] for i in range(0, len(jobs), sweep.batch)]
        futures = [client.submit(_run_points, b, pure=False) for b in batches]
        on = sys.stderr.isatty() if progress is None else progress
        failed = 0
        with tqdm(total=len(jobs), unit="point", disable=not on, file=sys.stderr) as bar:
            for _, done in as_completed(futures, with_results=True):
                for key, metrics, error in done:
                    results[key] = (metrics, error)
                    failed += error is not None
                    if on_point is not None:
                        on_point(key, metrics, error)
                    bar.update(1)
                    running = sum(len(t) for t in client.processing().values()) * sweep.batch
                    left = len(jobs) - len(results)
                    bar.set_postfix(
                        done=len(results), running=min(running, left), failed=failed, left=left
                    )
        for key, twin in same_as.items():
            results[key] = results[twin]
        preload.join()
        ds = _dataset(sweep, results)
        drawing = None if figures is None else _Drawing(ds, figures, on)
        path = out / "results.nc"
        # to bytes, then one atomic write: xarray locks a named file through the active Dask
        # client (a round trip to the scheduler per variable, ~1.5 s for this dataset)
        atomic_write_bytes(path, bytes(ds.to_netcdf(engine="scipy")))
    if drawing is not None:
        drawing.result()
    return SweepResult(path, ds)


def _distinct(sweep: SweepSpec, points_dir: Path) -> tuple[list, dict[str, str]]:
    """The points to run, and {key: key of its twin} for points whose resolved configuration
    equals an earlier point's (e.g. every random plant at mismatch 0): those run once, and
    ``points/<key>`` is a symbolic link to the twin's directory. A point that already has a
    directory of its own keeps it."""
    first: dict[str, Any] = {}
    runs, same_as = [], {}
    for p in sweep.points:
        fp = p.spec.fingerprint()
        own = points_dir / p.key
        if fp not in first or (own.is_dir() and not own.is_symlink()):
            first.setdefault(fp, p)
            runs.append(p)
            continue
        twin = first[fp].key
        try:
            if not own.is_symlink():
                own.symlink_to(twin, target_is_directory=True)
        except OSError:  # no symbolic links here: run it as a point of its own
            runs.append(p)
            continue
        same_as[p.key] = twin
    return runs, same_as


def _jsonable(v: Any) -> Any:
    return v.tolist() if isinstance(v, np.ndarray) else v


def _dataset(sweep: SweepSpec, results: dict) -> Any:
    import xarray as xr

    shape = sweep.shape
    data = {k: np.full(shape, np.nan) for k in _METRICS}
    errors = np.full(shape, "", dtype=object)
    for flat_index, p in enumerate(sweep.points):
        idx = np.unravel_index(flat_index, shape) if shape else ()
        metrics, error = results.get(p.key, ({}, "not run"))
        for k, v in metrics.items():
            data[k][idx] = v
        errors[idx] = error or ""
    dims = sweep.dims
    ds = xr.Dataset(
        {k: (dims, v) for k, v in data.items()} | {"error": (dims, errors.astype(str))},
        coords=sweep.coords(),
        attrs={"source": sweep.source, "combine": sweep.combine},
    )
    return ds

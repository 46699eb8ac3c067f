"""What ``philc watch`` shows, read from a run or sweep directory that may still be written.

Only the store's public readers are used and nothing is written: no lock is taken, a trial
file that cannot be read yet (a writer on another machine, a file system that shows a rename
late) is simply read again at the next poll, and the state of the run comes from ``run.json``
and its lock as ``philc status`` reads them.
"""

from __future__ import annotations

import dataclasses
import json
import threading
import time
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InvalidArgumentError, PhilcError
from ..schedulers import History
from ..store import CorruptRunError, RunStore, summary_dict

__all__ = ["RunFeed", "SweepFeed", "open_feed", "NotWatchableError"]


class NotWatchableError(InvalidArgumentError):
    """The directory is neither a philc run nor a philc sweep.

    Examples
    --------
    >>> issubclass(NotWatchableError, philc.errors.PhilcError)
    True
    """


def _live_status(store: RunStore, meta: dict) -> str:
    """run.json's status, with "running" checked against its lock (a killed run is "stopped")."""
    status = str(meta.get("status", "unknown"))
    if status == "running":
        if not store.lock_held():
            return "stopped"
    return status


def _seconds_since(stamp: str | None) -> float | None:
    try:
        return (datetime.now().astimezone() - datetime.fromisoformat(str(stamp))).total_seconds()
    except (TypeError, ValueError):
        return None


class RunFeed:
    """A run directory read incrementally: each :meth:`poll` reads only the new trial files.

    Parameters
    ----------
    path : str or Path
        A run directory (``run.json``); nothing in it is written.

    Attributes
    ----------
    history : History
        Every committed period read so far; only the latest record and the latest nominal
        record keep their signals (``u``, ``y``), so a run of many periods stays small.
    version : int
        Increases with each change (new periods or a new status), for the pages' refresh.
    binding_floor : str or None
        What limits learning, in one sentence, as summary.json last said
        (``philc.schedulers.floors.binding_floor``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "run"
    >>> spec = {"name": "w", "grid": {"dt": 0.01}, "cost": {"tracking": {}}, "scheduler": {"periods": 2}}
    >>> _ = philc.engine.runner.run_spec(spec, out, progress=False)
    >>> feed = RunFeed(out)                        # what `philc watch` reads from a run directory
    >>> feed.poll(), feed.status, feed.progress_text()
    (0, 'complete', 'period 2 of 2')
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.store = RunStore(self.path)
        self.store.require_run()
        self.meta = self.store.read_meta()
        self.spec = self.store.read_spec()
        setup = self.store.setup()  # builds the cost and grid; connects to no device
        self.grid = setup.run_grid
        self.cost = setup.run_cost
        self.L = setup.grid.L
        self.channels = tuple(
            self.meta.get("channels") or [f"y{i + 1}" for i in range(setup.n_channels)]
        )
        self.reference = self._reference()
        self.limits = self._limits()
        self.history = History(self.grid, channels=self.channels, cost=self.cost)
        self.version = 0
        self._full: list[int] = []  # records that still hold their signals
        self._nominal: int | None = None
        self._seen: tuple | None = None
        self._recheck = 0.0
        self.lock = threading.RLock()  # held while the feed changes; pages hold it to read
        self.binding_floor: str | None = None
        self._status = _live_status(self.store, self.meta)
        self.poll()

    def _reference(self) -> np.ndarray | None:
        """y_d of the cost's first term that has one (NaN where a via-point window is 0)."""
        for term in self.cost.terms:
            ref = getattr(term, "reference", None)
            if ref is None:
                continue
            ref = np.array(ref, dtype=float)
            window = getattr(term, "window", None)
            if window is not None:
                ref[np.asarray(window) == 0] = np.nan
            return ref
        return None

    def _limits(self) -> np.ndarray | None:
        """The input's magnitude limit per channel: [safety] u_max, else the law's bounds."""
        d = self.spec.to_dict()
        u_max = (d.get("safety") or {}).get("u_max")
        if u_max is not None:
            return np.broadcast_to(np.abs(np.asarray(u_max, dtype=float)), (len(self.channels),))
        bounds = d["law"].get("bounds")
        if bounds is not None:
            hi = np.abs(np.asarray(bounds, dtype=float)).max(axis=0)
            return np.broadcast_to(hi, (len(self.channels),))
        return None

    def _stamp(self) -> tuple:
        """What changes when a period is committed or the status changes (three stats)."""
        out: list[tuple[int, int, int] | None] = []
        for path in (self.store.trials_dir, self.path / "run.json", self.path / "run.lock"):
            try:
                st = path.stat()
                out.append((st.st_mtime_ns, st.st_size, st.st_ino))
            except OSError:
                out.append(None)
        return tuple(out)

    def poll(self) -> int:
        """Read the periods committed since the last poll; return how many were new."""
        with self.lock:
            stamp = self._stamp()
            if stamp == self._seen and time.monotonic() < self._recheck:
                return 0  # nothing was committed; the lock's liveness is rechecked every 2 s
            self._seen, self._recheck = stamp, time.monotonic() + 2.0
            new = 0
            files = self.store.trial_files()
            for path in files[len(self.history) :]:
                try:
                    record = self.store.read_record(path)
                except (CorruptRunError, OSError):
                    break  # not readable yet: the next poll reads it again
                if record.index != len(self.history) + 1:
                    break
                self.history.append(record)
                self._slim()
                new += 1
            try:
                self.meta = self.store.read_meta()
            except (PhilcError, OSError):
                pass  # run.json between two writes: keep the last one read
            status = _live_status(self.store, self.meta)
            if new or status != self._status:
                self._status = status
                self.binding_floor = self._binding_floor()
                self.version += 1
            return new

    def _binding_floor(self) -> str | None:
        """summary.json's binding floor as one sentence (``Floor.sentence``), or None. The
        runner computes it from the full trials; this feed keeps the signals of two only."""
        try:
            bound = json.loads((self.path / "summary.json").read_text()).get("binding_floor")
        except (OSError, ValueError, AttributeError):
            return self.binding_floor  # between two writes: keep the last one read
        if not isinstance(bound, dict):
            return None
        return f"limited by {bound.get('name')}: {bound.get('detail')}; {bound.get('advice')}"

    def _slim(self) -> None:
        """After an append: drop the signals of every record but the last and the latest
        nominal one (the noise estimate has already taken them in)."""
        records = self.history.records
        last = len(records) - 1
        if records[last].kind == "nominal":
            self._nominal = last
        for i in [i for i in self._full if i not in (last, self._nominal)]:
            r = records[i]
            records[i] = dataclasses.replace(r, u=None, y=None, x_start=None, x_end=None)  # type: ignore[arg-type]
            self._full.remove(i)
        self._full.append(last)

    # -- what the pages and /api/summary show ------------------------------------------------
    @property
    def status(self) -> str:
        return self._status

    @property
    def planned(self) -> int:
        return int(self.meta.get("planned_periods", 0))

    def eta(self) -> float | None:
        """Seconds left at the pace of the periods so far (None before two periods)."""
        recs = self.history.records
        if len(recs) < 2 or self.status != "running":
            return None
        elapsed = _seconds_since(self.meta.get("created"))
        if elapsed is None or elapsed <= 0:
            return None
        return elapsed / len(recs) * max(self.planned - len(recs), 0)

    def progress_text(self) -> str:
        """``period N of M`` with the status and the ETA."""
        text = f"period {len(self.history)} of {self.planned}"
        eta = self.eta()
        if eta is not None:
            text += f", about {eta:.0f} s left"
        return text

    def summary(self) -> dict[str, Any]:
        """summary.json's content as of now, with ``status``, ``done``, ``planned`` and ``eta_s``."""
        with self.lock:
            out = summary_dict(self.history, self.spec) if self.history.records else {}
            out.update(
                kind="run",
                name=self.spec.name,
                status=self.status,
                done=len(self.history),
                planned=self.planned,
                eta_s=self.eta(),
                channels=list(self.channels),
            )
        out.pop("parameters", None)
        out["config"] = self.spec.to_dict()
        return out


class SweepFeed:
    """A sweep directory: its points (``sweep.json``) and where each stands.

    Point states: "done" (run complete), "running" (a live lock), "failed" (run failed or
    interrupted, or a killed run), "left" (not started).

    Examples
    --------
    >>> import tempfile, pathlib, tomli_w
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> base = {"name": "b", "grid": {"dt": 0.01}, "cost": {"tracking": {}}, "scheduler": {"periods": 2}}
    >>> _ = (root / "base.toml").write_text(tomli_w.dumps(base))
    >>> sweep = {"sweep": {"base": "base.toml", "axes": {"law.gain": [60.0, 120.0]}}}
    >>> _ = (root / "sweep.toml").write_text(tomli_w.dumps(sweep))
    >>> from philc.engine.sweep import SweepSpec
    >>> from philc.engine.sweep_run import run_sweep
    >>> from distributed import LocalCluster
    >>> with LocalCluster(processes=False, n_workers=1, dashboard_address=None) as cluster:
    ...     spec = SweepSpec.from_toml(root / "sweep.toml")
    ...     _ = run_sweep(spec, root / "out", address=cluster.scheduler_address, progress=False)
    ...
    >>> feed = SweepFeed(root / "out")            # what `philc watch` reads from a sweep directory
    >>> feed.counts()
    {'done': 2, 'running': 0, 'failed': 0, 'left': 0}
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        meta = self.path / "sweep.json"
        try:
            self.meta = json.loads(meta.read_text())
            self.points = list(self.meta["points"])
            self.dims = list(self.meta.get("dims", []))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise NotWatchableError(f"`{self.path}`: unreadable sweep.json ({exc})") from None
        self.keys = [str(p["key"]) for p in self.points]
        self.version = 0
        self.rows: dict[str, dict[str, Any]] = {}
        self.lock = threading.RLock()  # held while the feed changes; pages hold it to read
        self.binding_floor: str | None = None
        self.poll()

    def point_dir(self, key: str) -> Path:
        """The run directory of point ``key``, refused unless the key is one of the sweep's
        points and the directory (links followed) lies inside the sweep directory."""
        if key not in self.keys:
            raise InvalidArgumentError(f"no point {key!r} in this sweep")
        path = (self.path / "points" / key).resolve()
        if not path.is_relative_to(self.path.resolve()):
            raise InvalidArgumentError(f"point {key!r} lies outside the sweep directory")
        return path

    def _row(self, point: dict) -> dict[str, Any]:
        key = str(point["key"])
        row: dict[str, Any] = {"key": key, "coords": point.get("coords", {}), "state": "left"}
        try:
            path = self.point_dir(key)
        except InvalidArgumentError:
            return {**row, "state": "failed"}
        store = RunStore(path)
        try:
            meta = store.read_meta()
        except (PhilcError, OSError):
            return row
        status = _live_status(store, meta)
        row["state"] = {"complete": "done", "running": "running"}.get(status, "failed")
        row["done"] = len(store.trial_files())
        row["planned"] = int(meta.get("planned_periods", 0))
        if row["state"] == "done":
            try:
                summary = json.loads((path / "summary.json").read_text())
                row["final_cost"] = summary.get("final_cost")
                row["final_true_cost"] = summary.get("final_true_cost")
            except (OSError, ValueError):
                pass
        return row

    def poll(self) -> int:
        """Re-read every point not yet done; return how many changed."""
        with self.lock:
            changed = 0
            for point in self.points:
                key = str(point["key"])
                if self.rows.get(key, {}).get("state") == "done":
                    continue
                row = self._row(point)
                if row != self.rows.get(key):
                    self.rows[key] = row
                    changed += 1
            if changed:
                self.version += 1
            return changed

    def counts(self) -> dict[str, int]:
        out = {"done": 0, "running": 0, "failed": 0, "left": 0}
        for row in self.rows.values():
            out[row["state"]] += 1
        return out

    def progress_text(self) -> str:
        c = self.counts()
        return (
            f"{c['done']} of {len(self.points)} points done, {c['running']} running, "
            f"{c['failed']} failed, {c['left']} left"
        )

    def summary(self) -> dict[str, Any]:
        with self.lock:
            return {
                "kind": "sweep",
                "source": self.meta.get("source"),
                "dims": self.dims,
                "points": len(self.points),
                **self.counts(),
                "rows": [self.rows[k] for k in self.keys],
            }


def open_feed(path: str | Path) -> RunFeed | SweepFeed:
    """A :class:`RunFeed` or :class:`SweepFeed` for ``path``, whichever it holds.

    Raises
    ------
    NotWatchableError
        If ``path`` is not a directory holding ``run.json`` or ``sweep.json``.

    Examples
    --------
    >>> import tempfile
    >>> try:
    ...     open_feed(tempfile.mkdtemp())
    ... except NotWatchableError as err:
    ...     print("is neither a philc run" in str(err))
    ...
    True
    """
    path = Path(path)
    if not path.is_dir():
        raise NotWatchableError(f"`{path}` is not a directory (expected a run or sweep directory)")
    if (path / "sweep.json").is_file():
        return SweepFeed(path)
    if (path / "run.json").is_file():
        return RunFeed(path)
    raise NotWatchableError(
        f"`{path}` is neither a philc run (no run.json) nor a sweep (no sweep.json)"
    )

"""Run directories: every finished period on disk at once, readable with xarray, resumable.

Layout of a run directory::

    config.toml        the resolved configuration (every default written out)
    run.json           philc version, configuration fingerprint and copy, planned periods, status,
                       how the trials are computed ("C", "XLA: …", "black box")
    run.lock           held by the one process writing the run (pid, host, start time)
    trials/00001.nc    one netCDF file per finished period: signals, scalars, checksum, and the
                       digest of the law's state after it
    states/00007.nc    the law's state after a period: the first, then at most one a second,
                       and the last (the newest two are kept)
    summary.json       per-period index, kind, cost, Δt, t0; final cost; monotone; parameters
    final_input.nc     the law's learned nominal input, for replay

A period is committed when its trial file is renamed into place (``os.replace``) and synced
(the file and its folder), so a process killed at any instant leaves only whole periods and a
power cut or OS crash loses at most the period being written (with ``RunStore(sync="end")``
the trial files are not synced either, only the whole run when it ends). The law's state is a
cache of what replaying the stored trials gives, checked against the digest in each trial
file: it is written (renamed into place, not synced) with the first period, then when
:data:`STATE_INTERVAL` seconds have passed since the last one, and when the run ends or stops
(:meth:`RunStore.save_state`). Resume continues from the newest state that matches its digest
and replays the law's updates on the trials after it (at most about a second of updates after
a kill; every period's when none survived). Every trial file carries a SHA-256 checksum of its arrays and
scalars, verified when the run is read. The files are netCDF-3 (xarray's scipy backend, no
extra library; written and read by ``philc._netcdf`` in the layout xarray writes), float64;
:func:`open_run` concatenates them into one ``xarray.Dataset``.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import secrets
import shutil
import socket
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from ._netcdf import read_netcdf, write_netcdf
from .errors import InvalidArgumentError, PhilcError
from .laws.state import LawState, hash_entries
from .signals import TimeGrid

if TYPE_CHECKING:
    import xarray as xr

    from .schedulers.history import History, TrialRecord

__all__ = [
    "RunStore",
    "DirectoryLock",
    "RunExistsError",
    "RunLockedError",
    "CorruptRunError",
    "StoreWriteError",
    "open_run",
]

_KEEP_STATES = 2
#: Seconds between two stored law states while a run goes on (module docstring).
STATE_INTERVAL = 1.0
_SCALARS = (
    "index",
    "kind",
    "t0",
    "cost",
    "delta_t",
    "reached",
    "requested",
    "iteration",
    "updated",
)


class RunExistsError(InvalidArgumentError, FileExistsError):
    """The run directory already holds a run (pass ``force`` to overwrite it)."""


class RunLockedError(PhilcError, RuntimeError):
    """Another live process is writing this run directory."""


class CorruptRunError(PhilcError, ValueError):
    """A stored file is damaged (truncated, edited, or not philc's)."""


class StoreWriteError(PhilcError, OSError):
    """A file of the run directory could not be written (full disk, permissions ...)."""


def _write_failed(path: Path, exc: OSError) -> StoreWriteError:
    hint = {
        28: "free disk space",
        27: "free disk space (the file-size limit was reached)",
        13: "check the directory's permissions",
        30: "the file system is read-only",
    }.get(exc.errno or 0, "check the disk")
    return StoreWriteError(
        exc.errno or 0,
        f"could not write {path}: {exc.strerror or exc}; {hint}, then `philc resume "
        f"{path.parent if path.parent.name not in ('trials', 'states') else path.parent.parent}`: "
        f"every period committed before is on disk",
    )


#: How a run's periods reach the disk (:class:`RunStore`).
SYNC_MODES = ("period", "end")


def _sync_filesystem(path: Path) -> None:
    """Flush the file system holding ``path`` (Linux ``syncfs``; ``os.sync`` elsewhere)."""
    import ctypes
    import sys

    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            fd = os.open(path, os.O_RDONLY)
            try:
                if libc.syncfs(fd) == 0:
                    return
            finally:
                os.close(fd)
        except (OSError, AttributeError):
            pass
    os.sync()


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


_TOKEN = secrets.token_hex(4)  # with the pid: writers on hosts sharing a directory differ
_COUNTER = itertools.count()


def _tmp_name(path: Path) -> Path:
    """A temporary name unique to this writer, beside ``path`` (same file system: atomic
    rename): the process, a random token and a counter, so it needs no file to claim it."""
    return path.parent / f".{path.name}.{os.getpid()}-{_TOKEN}-{next(_COUNTER)}.tmp"


def _atomic_write(path: Path, write: Callable[[Path], object], sync: bool = True) -> None:
    """``write(tmp)`` to a unique temporary file, sync it, rename it to ``path``, sync the folder
    (without ``sync``: the rename only, atomic for other processes but not across a power cut).

    An OS error (full disk, permissions) becomes a :class:`StoreWriteError` naming ``path``;
    the temporary file never outlives a failure.
    """
    tmp = _tmp_name(path)
    try:
        write(tmp)
        if sync:
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
        if sync:
            _fsync_dir(path.parent)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise _write_failed(path, exc) from exc
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`_atomic_write`)."""
    _atomic_write(path, lambda tmp: tmp.write_bytes(data))


class _File(NamedTuple):
    """One stored netCDF file: data variables and global attributes."""

    arrays: dict[str, np.ndarray]
    attrs: dict[str, Any]


def _atomic_write_file(path: Path, variables: dict, attrs: dict, sync: bool = True) -> None:
    _atomic_write(path, lambda tmp: write_netcdf(tmp, variables, attrs), sync)


# -- law state <-> file ---------------------------------------------------------------------
def _state_file(state: LawState) -> tuple[dict, dict]:
    data, scalars, arrays = {}, {}, {}
    for key, value in state.to_flat().items():
        if isinstance(value, np.ndarray):
            arrays[key] = [list(value.shape), value.dtype.str]
            if value.size:
                name = "s__" + key.replace(".", "__")
                dims = tuple(f"{name}__{i}" for i in range(value.ndim))
                data[name] = (dims, value)
        else:
            scalars[key] = value
    attrs = {
        "law_scalars": json.dumps(scalars),
        "law_arrays": json.dumps(arrays),
        "digest": state.digest(),
    }
    return data, attrs


def _file_state(ds: _File) -> LawState:
    flat: dict[str, Any] = dict(json.loads(ds.attrs["law_scalars"]))
    for key, (shape, dtype) in json.loads(ds.attrs["law_arrays"]).items():
        name = "s__" + key.replace(".", "__")
        if name in ds.arrays:
            flat[key] = np.asarray(ds.arrays[name], dtype=np.dtype(dtype)).reshape(shape)
        else:
            flat[key] = np.zeros(shape, dtype=np.dtype(dtype))
    state = LawState.from_flat(flat)
    if state.digest() != ds.attrs["digest"]:
        raise CorruptRunError("the stored law state does not match its digest")
    return state


# -- trial record <-> dataset ----------------------------------------------------------------
def _record_arrays(rec: TrialRecord) -> dict[str, np.ndarray]:
    out = {"u": np.asarray(rec.u, dtype=float), "y": np.asarray(rec.y, dtype=float)}
    for name in ("x_start", "x_end", "x_after"):
        val = getattr(rec, name)
        if val is not None:
            out[name] = np.asarray(val, dtype=float)
    if rec.saturated is not None:
        out["saturated"] = np.asarray(rec.saturated, dtype=np.int32)
    if rec.wait_ss is not None:
        out["wait_ss"] = np.asarray(rec.wait_ss, dtype=float)
    if rec.clipped is not None:
        out["clipped"] = np.asarray(rec.clipped, dtype=np.int32)
    return out


def _record_attrs(rec: TrialRecord) -> dict[str, Any]:
    return {
        "index": int(rec.index),
        "kind": rec.kind,
        "t0": float(rec.t0),
        "cost": float(rec.cost),
        "delta_t": float(rec.delta_t),
        "reached": int(bool(rec.reached)),
        "requested": rec.requested,
        "iteration": int(rec.iteration),
        "updated": int(bool(rec.updated)),
        "cost_parts": json.dumps(rec.parts),
        "info": json.dumps(rec.info, default=float),
        "law_state_digest": "" if rec.law_state is None else rec.law_state.digest(),
        **({} if rec.true_cost is None else {"true_cost": float(rec.true_cost)}),
        **({} if rec.wait_ss is None else {"wait_n": int(rec.wait_n)}),
        **({} if rec.unsafe is None else {"unsafe": rec.unsafe}),
        **({} if rec.timing is None else {"timing": json.dumps(rec.timing, default=float)}),
    }


def _record_file(rec: TrialRecord, grid: TimeGrid) -> tuple[dict, dict]:
    arrays = _record_arrays(rec)
    attrs = _record_attrs(rec)
    attrs["checksum"] = hash_entries({**arrays, **attrs})
    dims = {
        "u": ("time", "channel"),
        "y": ("time", "channel"),
        "saturated": ("channel",),
        "clipped": ("channel",),
        "wait_ss": ("order", "channel"),
    }
    data = {k: (dims.get(k, ("state",)), v) for k, v in arrays.items()}
    data["time"] = (("time",), grid.t)
    return data, attrs


def _file_record(ds: _File, path: Path) -> TrialRecord:
    from .schedulers.history import TrialRecord  # (the schedulers load with the first read)

    a = dict(ds.attrs)
    try:
        arrays = dict(ds.arrays)
        checksum = a.pop("checksum")
        if hash_entries({**arrays, **a}) != checksum:
            raise CorruptRunError(f"{path}: checksum mismatch (the file was changed or damaged)")
        return TrialRecord(
            index=int(a["index"]),
            kind=str(a["kind"]),
            t0=float(a["t0"]),
            cost=float(a["cost"]),
            parts={k: float(v) for k, v in json.loads(a["cost_parts"]).items()},
            delta_t=float(a["delta_t"]),
            reached=bool(int(a["reached"])),
            u=arrays["u"],
            y=arrays["y"],
            x_start=arrays.get("x_start"),
            x_end=arrays.get("x_end"),
            x_after=arrays.get("x_after"),
            saturated=arrays.get("saturated"),
            requested=str(a["requested"]),
            iteration=int(a["iteration"]),
            updated=bool(int(a["updated"])),
            info=json.loads(a["info"]),
            true_cost=float(a["true_cost"]) if "true_cost" in a else None,
            wait_ss=arrays.get("wait_ss"),
            wait_n=int(a.get("wait_n", 0)),
            clipped=arrays.get("clipped"),
            unsafe=str(a["unsafe"]) if "unsafe" in a else None,
            timing=json.loads(a["timing"]) if "timing" in a else None,
        )
    except (KeyError, ValueError, TypeError) as exc:
        if isinstance(exc, CorruptRunError):
            raise
        raise CorruptRunError(
            f"{path}: not a philc trial file ({type(exc).__name__}: {exc})"
        ) from None


def _read_file(path: Path) -> _File:
    try:
        return _File(*read_netcdf(path))
    except Exception as exc:  # noqa: BLE001 - scipy raises many kinds for a damaged file
        raise CorruptRunError(f"{path}: unreadable ({type(exc).__name__}: {exc})") from None


class StoredRun(NamedTuple):
    """What :meth:`RunStore.load_history` read."""

    history: History
    digests: list[str]
    notes: list[str]


class DirectoryLock:
    """One writer per directory: ``<path>/<name>`` created exclusively, holding {pid, host,
    since}. A live holder is refused by name; a dead one's lock (same host, no such process)
    is taken over. Used for run directories (``run.lock``) and sweeps (``sweep.lock``)."""

    def __init__(self, path: Path, name: str) -> None:
        self.path = Path(path)
        self.file = self.path / name
        self._fd: int | None = None

    def holder(self) -> dict | None:
        """The recorded holder ({pid, host, since}), or None."""
        try:
            return json.loads(self.file.read_text())
        except (OSError, ValueError):
            return None

    @staticmethod
    def _alive(holder: dict) -> bool:
        if holder.get("host") != socket.gethostname():
            return True  # cannot tell for another host: assume it is alive
        try:
            os.kill(int(holder["pid"]), 0)
        except ProcessLookupError:
            return False
        except (PermissionError, KeyError, ValueError, TypeError):
            return True
        return True

    def acquire(self) -> str | None:
        """Take the lock; return a note when a stale one was taken over.

        Raises
        ------
        RunLockedError
            If a live process holds it.
        """
        self.path.mkdir(parents=True, exist_ok=True)
        note = None
        for _ in range(3):
            try:
                fd = os.open(self.file, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = self.holder()
                if holder is not None and self._alive(holder):
                    raise RunLockedError(
                        f"`{self.path}` is being written by process {holder.get('pid')} on "
                        f"{holder.get('host')} (since {holder.get('since')}); wait for it to end "
                        f"or stop it. If that process is gone, delete {self.file}."
                    ) from None
                note = (
                    f"took over the stale lock of process {holder.get('pid')} on "
                    f"{holder.get('host')}, which is no longer running"
                    if holder
                    else "took over an unreadable lock file"
                )
                self.file.unlink(missing_ok=True)
                continue
            info = {
                "pid": os.getpid(),
                "host": socket.gethostname(),
                "since": datetime.now(UTC).isoformat(timespec="seconds"),
            }
            os.write(fd, json.dumps(info).encode())
            os.fsync(fd)
            self._fd = fd
            return note
        raise RunLockedError(
            f"`{self.path}`: could not take the lock {self.file}"
        )  # pragma: no cover

    def release(self) -> None:
        """Give the lock back (only if this process holds it)."""
        if self._fd is None:
            return
        os.close(self._fd)
        self._fd = None
        holder = self.holder()
        if holder is not None and holder.get("pid") == os.getpid():
            self.file.unlink(missing_ok=True)

    def __enter__(self) -> DirectoryLock:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


class RunStore:
    """A run directory (see the module docstring).

    Parameters
    ----------
    path : str or Path
    """

    def __init__(self, path: str | Path, sync: str = "period") -> None:
        self.path = Path(path)
        if sync not in SYNC_MODES:
            raise InvalidArgumentError(f"`sync` must be one of {SYNC_MODES}; got {sync!r}")
        #: "period": each period's trial file is synced before it counts (a power cut loses
        #: at most the period being written); "end": periods are renamed into place only and
        #: the whole run is synced when it ends (a killed process loses nothing; a power cut or
        #: OS crash may lose or damage the periods of a run still going).
        self.sync = sync
        self._lock = DirectoryLock(self.path, "run.lock")
        self._dirs_ready = False
        self._state_time = -math.inf  # time.monotonic() of the last stored state
        self._unsaved: TrialRecord | None = None  # committed, its state not written yet
        #: What this store repaired (restored files, stale locks taken over), for the user.
        self.notes: list[str] = []

    @property
    def trials_dir(self) -> Path:
        return self.path / "trials"

    @property
    def states_dir(self) -> Path:
        return self.path / "states"

    def exists(self) -> bool:
        """Whether the directory already holds a run."""
        return (self.path / "run.json").exists() or self.trials_dir.exists()

    # -- the lock -------------------------------------------------------------------------
    def lock_holder(self) -> dict | None:
        """The recorded holder of ``run.lock`` ({pid, host, since}), or None."""
        return self._lock.holder()

    def acquire(self) -> str | None:
        """Take the writer's lock; return a note when a stale lock was taken over.

        Raises
        ------
        RunLockedError
            If a live process holds it.
        """
        if self.path.exists() and not self.path.is_dir():
            raise InvalidArgumentError(
                f"`{self.path}` is a file, not a directory; choose another --out"
            )
        return self._lock.acquire()

    def release(self) -> None:
        """Give the lock back (only if this store holds it)."""
        self._lock.release()

    def __enter__(self) -> RunStore:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    # -- metadata -------------------------------------------------------------------------
    def create(
        self,
        spec: Any,
        planned_periods: int,
        version: str,
        force: bool = False,
        trials: str | None = None,
        rest_point: list[float] | None = None,
    ) -> None:
        """Start a new run: write config.toml and run.json, with no trials yet.

        ``trials`` says how the trials are computed (``"C"``, ``"XLA: …"``, ``"black box"``);
        resume compares it with its own. ``rest_point``: a black box's rest point, kept so
        that the run can be read back (status, report, resume) without the plant.
        """
        if self.path.exists() and not self.path.is_dir():
            raise InvalidArgumentError(
                f"`{self.path}` is a file, not a directory; choose another --out"
            )
        if self.exists():
            if not force:
                raise RunExistsError(
                    f"`{self.path}` already holds a run; pass --force (force=True) to overwrite it"
                )
            for name in ("trials", "states", "figures"):
                shutil.rmtree(self.path / name, ignore_errors=True)
            for name in ("run.json", "summary.json", "final_input.nc", "report.md", "config.toml"):
                (self.path / name).unlink(missing_ok=True)
        self.path.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(self.path / "config.toml", spec.to_toml().encode())
        self.write_meta(
            {
                "philc_version": version,
                "fingerprint": spec.fingerprint(),
                "planned_periods": int(planned_periods),
                "status": "running",
                "created": datetime.now(UTC).isoformat(timespec="seconds"),
                "channels": spec.channel_names,
                "config": spec.to_dict(),
                **({} if trials is None else {"trials": trials}),
                **({} if rest_point is None else {"rest_point": list(rest_point)}),
                "sync": self.sync,
            }
        )
        self.trials_dir.mkdir(exist_ok=True)  # after run.json: a directory with trials has one
        self.states_dir.mkdir(exist_ok=True)

    def _check_dir(self) -> None:
        if not self.path.exists():
            raise InvalidArgumentError(f"`{self.path}`: no such run directory")
        if not self.path.is_dir():
            raise InvalidArgumentError(f"`{self.path}` is a file, not a run directory")

    def require_run(self) -> None:
        """Raise unless the directory holds a run (run.json or config.toml)."""
        self._check_dir()
        if not (self.path / "run.json").exists() and not (self.path / "config.toml").exists():
            raise InvalidArgumentError(f"`{self.path}` is not a philc run directory (no run.json)")

    def read_meta(self, *, repair: bool = False) -> dict:
        """run.json as a dict; with ``repair``, a missing or damaged run.json is rebuilt from
        config.toml (then edits of config.toml made before can no longer be detected)."""
        self._check_dir()
        path = self.path / "run.json"
        problem = None
        meta: Any = None
        if not path.exists():
            problem = "missing"
        else:
            try:
                meta = json.loads(path.read_text())
                if not isinstance(meta, dict) or "planned_periods" not in meta:
                    problem = "not a philc run.json"
            except (ValueError, UnicodeDecodeError):
                problem = "not valid JSON"
        if problem is None:
            return meta
        if not repair or not (self.path / "config.toml").exists():
            if problem == "missing" and not self.trials_dir.exists():
                raise InvalidArgumentError(
                    f"`{self.path}` is not a philc run directory (no run.json)"
                )
            raise CorruptRunError(f"{path}: {problem} (the file is damaged)")
        from . import __version__

        spec = self.read_spec()
        meta = {
            "philc_version": __version__,
            "fingerprint": spec.fingerprint(),
            "planned_periods": spec.periods,
            "status": "running",
            "created": None,
            "channels": spec.channel_names,
            "config": spec.to_dict(),
        }
        self.write_meta(meta)
        self.notes.append(
            f"run.json was {problem}; rebuilt it from config.toml (edits of config.toml made "
            f"before this can no longer be detected)"
        )
        return meta

    def write_meta(self, meta: dict) -> None:
        """Replace run.json."""
        atomic_write_bytes(self.path / "run.json", json.dumps(meta, indent=2).encode())

    def set_status(self, status: str, **extra: Any) -> None:
        """Update the run's status in run.json (with ``sync = "end"``, a run that ends —
        complete, failed or interrupted — is flushed to disk first)."""
        if self.sync == "end" and status != "running":
            self.flush()
        meta = self.read_meta()
        meta.update(status=status, **extra)
        self.write_meta(meta)

    def read_spec(self):  # noqa: ANN201 - a RunSpec
        """The stored configuration (config.toml) as a RunSpec; a missing config.toml is
        restored from the copy in run.json."""
        from .spec import RunSpec

        self._check_dir()
        cfg = self.path / "config.toml"
        if not cfg.exists():
            try:
                stored = json.loads((self.path / "run.json").read_text())["config"]
            except (OSError, ValueError, KeyError, TypeError):
                raise InvalidArgumentError(
                    f"`{self.path}` has no config.toml and no readable copy of it in run.json"
                ) from None
            atomic_write_bytes(
                cfg, RunSpec.from_dict(stored, f"{self.path}/run.json").to_toml().encode()
            )
            self.notes.append("config.toml was missing; restored it from run.json")
        return RunSpec.from_toml(cfg)

    def setup(self):  # noqa: ANN201 - a philc.spec.Setup
        """The run's :class:`~philc.spec.Setup`, with the rest point stored at its start."""
        from .spec import build

        return build(self.read_spec(), rest_point=self.read_meta().get("rest_point"))

    # -- trials ---------------------------------------------------------------------------
    def append(self, record: TrialRecord, grid: TimeGrid) -> None:
        """Commit one finished period: its law state first when one is due (module
        docstring), then its trial file."""
        if not self._dirs_ready:  # a run killed in create() has run.json but no trials/ yet
            self.trials_dir.mkdir(exist_ok=True)
            self.states_dir.mkdir(exist_ok=True)
            self._dirs_ready = True
        due = record.law_state is not None and time.monotonic() - self._state_time >= STATE_INTERVAL
        if due:
            self._write_state(record)
        try:
            _atomic_write_file(
                self.trials_dir / f"{record.index:05d}.nc",
                *_record_file(record, grid),
                sync=self.sync == "period",
            )
        except BaseException:  # the period is not committed: no state without its trial
            if due:
                (self.states_dir / f"{record.index:05d}.nc").unlink(missing_ok=True)
            raise
        self._unsaved = None if due or record.law_state is None else record
        if due:
            self._prune_states()

    def save_state(self) -> None:
        """Write the law state of the last committed period if :meth:`append` left it for
        later (called when a run ends, fails or is interrupted)."""
        record = self._unsaved
        if record is not None:
            self._write_state(record)
            self._unsaved = None
            self._prune_states()

    def _write_state(self, record: TrialRecord) -> None:
        assert record.law_state is not None
        path = self.states_dir / f"{record.index:05d}.nc"
        _atomic_write_file(path, *_state_file(record.law_state), sync=False)  # a cache
        self._state_time = time.monotonic()

    def _prune_states(self) -> None:
        """Keep the newest :data:`_KEEP_STATES` states (a torn newest leaves the one before;
        at most once a second, so the folder is listed, not tracked)."""
        for old in self.state_files()[:-_KEEP_STATES]:
            old.unlink(missing_ok=True)

    def flush(self) -> None:
        """Make every file of the run durable (one ``syncfs`` of its file system on Linux,
        ``os.sync`` elsewhere): what ``sync = "end"`` does before the run's status changes."""
        _sync_filesystem(self.path)

    def trial_files(self) -> list[Path]:
        """The committed trial files, in period order."""
        if not self.trials_dir.exists():
            return []
        return sorted(self.trials_dir.glob("[0-9]*.nc"), key=lambda p: p.name)  # zero-padded

    def state_files(self) -> list[Path]:
        """The stored law states, in period order."""
        if not self.states_dir.exists():
            return []
        return sorted(self.states_dir.glob("[0-9]*.nc"))

    def read_state(self, index: int, digest: str) -> LawState | None:
        """The law state stored after period ``index`` if it is there and matches ``digest``."""
        path = self.states_dir / f"{index:05d}.nc"
        if not path.exists() or not digest:
            return None
        try:
            state = _file_state(_read_file(path))
        except CorruptRunError:
            return None
        return state if state.digest() == digest else None

    def newest_state(self, digests: list[str]) -> tuple[int, LawState | None]:
        """The newest stored law state that matches the digest its trial file records, and
        its period; ``(0, None)`` when there is none. ``digests[k - 1]`` is period k's."""
        for path in reversed(self.state_files()):
            k = int(path.stem)
            if 1 <= k <= len(digests):
                state = self.read_state(k, digests[k - 1])
                if state is not None:
                    return k, state
        return 0, None

    def load_history(self, grid: TimeGrid, *, repair: bool = False) -> StoredRun:
        """All committed periods as a :class:`~philc.schedulers.History`, with the digest of
        the law state after each and notes on anything repaired.

        With ``repair``, a damaged *last* trial file is moved to ``trials/corrupt/`` (the
        period is run again); a damaged file before it is refused.

        Raises
        ------
        CorruptRunError
            For a damaged trial that is not the last, or a gap in the numbering.
        """
        from .schedulers.history import History

        hist = History(grid)
        notes: list[str] = []
        digests: list[str] = []
        files = self.trial_files()
        for i, path in enumerate(files, start=1):
            try:
                ds = _read_file(path)
                rec = _file_record(ds, path)
                digest = str(ds.attrs.get("law_state_digest", ""))
            except CorruptRunError as exc:
                if repair and i == len(files):
                    aside = self.trials_dir / "corrupt"
                    aside.mkdir(exist_ok=True)
                    target = aside / f"{path.name}.{datetime.now(UTC).strftime('%Y%m%dT%H%M%S')}"
                    os.replace(path, target)
                    notes.append(
                        f"the last trial file was damaged ({exc}); moved to {target}, period {i} runs again"
                    )
                    break
                raise CorruptRunError(
                    f"{exc}. It is period {i} of {len(files)}: the periods after it depend on it, "
                    f"so the run cannot continue; restore the file or start a new run"
                ) from None
            if rec.index != i:
                raise CorruptRunError(
                    f"`{self.path}`: trial files are not contiguous at period {i}"
                )
            hist.append(rec)
            digests.append(digest)
        if hist.records:
            hist.final_state = self.read_state(len(hist), digests[len(hist) - 1])
        return StoredRun(hist, digests, notes)

    def write_final_input(self, u: np.ndarray, grid: TimeGrid) -> None:
        """Store the learned nominal input."""
        u = np.asarray(u, dtype=float)
        _atomic_write_file(
            self.path / "final_input.nc",
            {"u": (("time", "channel"), u), "time": (("time",), grid.t[: u.shape[0]])},
            {"description": "learned nominal input u-bar after the last update"},
        )

    def read_record(self, path: Path) -> TrialRecord:
        """One committed trial file (a path from :meth:`trial_files`) as a record.

        Raises
        ------
        CorruptRunError
            If the file cannot be read or its checksum does not match.
        """
        return _file_record(_read_file(path), path)

    def write_summary(self, history: History, spec: Any) -> dict:
        """Write summary.json from the history; return it."""
        summary = summary_dict(history, spec)
        atomic_write_bytes(self.path / "summary.json", json.dumps(summary, indent=1).encode())
        return summary


def summary_dict(history: History, spec: Any) -> dict:
    """The content of summary.json for ``history`` (a run's spec gives ``parameters``)."""
    return {
        "periods": [
            {
                "index": r.index,
                "kind": r.kind,
                "cost": r.cost,
                "delta_t": r.delta_t,
                "t0": r.t0,
                "reached": r.reached,
                "saturated": None if r.saturated is None else int(np.sum(r.saturated)),
                "parts": r.parts,
                "true_cost": r.true_cost,
                **({} if r.clipped is None else {"clipped": int(np.sum(r.clipped))}),
                **({} if r.unsafe is None else {"unsafe": r.unsafe}),
                **({} if r.timing is None else {"timing": r.timing}),
            }
            for r in history.records
        ],
        "final_cost": history.final_cost if history.nominal else None,
        "final_true_cost": (history.learned.true_cost if history.learned is not None else None),
        "noise": None if history.noise is None else history.noise.to_dict(),
        "stopped": history.stopped,
        "monotone": history.monotone,
        "waits_not_reached": int(sum(not r.reached for r in history.records)),
        "unsafe_trials": int(sum(r.kind == "unsafe" for r in history.records)),
        "clipped_samples": int(
            sum(int(np.sum(r.clipped)) for r in history.records if r.clipped is not None)
        ),
        "parameters": spec.to_dict(),
    }


def open_run(path: str | Path) -> xr.Dataset:
    """Open every stored trial of a run as one ``xarray.Dataset`` with a ``trial`` dimension.

    Variables: ``u``, ``y`` (trial, time, channel), ``x_start``/``x_end``/``x_after``
    (trial, state) where stored, and per-trial ``index``, ``kind``, ``t0``, ``cost``,
    ``delta_t``, ``reached``, ``requested``, ``iteration``, ``updated``.
    """
    store = RunStore(path)
    files = store.trial_files()
    if not files:
        raise InvalidArgumentError(f"`{path}` holds no stored trials")
    import xarray as xr

    parts = []
    for f in files:
        _file_record(_read_file(f), f)  # verifies the checksum
        try:
            with xr.open_dataset(f, engine="scipy") as opened:
                ds = opened.load()
        except Exception as exc:  # noqa: BLE001 - as _read_file
            raise CorruptRunError(f"{f}: unreadable ({type(exc).__name__}: {exc})") from None
        scalars = {k: ds.attrs[k] for k in _SCALARS}
        ds = ds.assign({k: ((), v) for k, v in scalars.items()})
        ds.attrs = {}
        parts.append(ds)
    out = xr.concat(parts, dim="trial", join="outer")
    out["reached"] = out["reached"].astype(bool)
    out["updated"] = out["updated"].astype(bool)
    return out.assign_coords(trial=out["index"].values)

"""The run directory (:class:`RunStore`): create, commit periods, read back, resume."""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InvalidArgumentError
from ..laws.state import LawState
from ..signals import TimeGrid
from .files import SYNC_MODES, CorruptRunError, RunExistsError, atomic_write_bytes, sync_filesystem
from .lock import DirectoryLock
from .records import (
    StoredRun,
    _atomic_write_file,
    _file_record,
    _file_state,
    _read_file,
    _record_file,
    _state_file,
    summary_dict,
)

if TYPE_CHECKING:
    from ..schedulers.history import History, TrialRecord

_KEEP_STATES = 2
#: Seconds between two stored law states while a run goes on (module docstring).
STATE_INTERVAL = 1.0


class RunStore:
    """A run directory (see the module docstring).

    Parameters
    ----------
    path : str or Path
    """

    #: Seconds between two stored law states while a run goes on (module docstring); a class
    #: attribute, so that a test or a user can change it for every store.
    state_interval: float = STATE_INTERVAL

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

    def lock_held(self) -> bool:
        """Whether a live process holds ``run.lock`` (the kernel's word, not a pid's)."""
        return self._lock.held()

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
        self._lock.refuse_if_held()  # a live writer's run is never replaced
        if self.exists():
            if not force:
                raise RunExistsError(
                    f"`{self.path}` already holds a run; pass --force (force=True) to overwrite it"
                )
            self._remove_run()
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

    def _remove_run(self) -> None:
        """Delete the run this directory holds (the caller holds the lock). run.json goes
        first: a removal cut short leaves no run.json beside another run's trials, only parts
        that ``exists()`` still sees and the next ``force`` removes."""
        for name in ("run.json", "summary.json", "final_input.nc", "report.md", "config.toml"):
            (self.path / name).unlink(missing_ok=True)
        for name in ("trials", "states", "figures"):
            shutil.rmtree(self.path / name, ignore_errors=True)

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
        from .. import __version__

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
        from ..config import RunSpec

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

    def setup(self):  # noqa: ANN201 - a philc.config.Setup
        """The run's :class:`~philc.config.Setup`, with the rest point stored at its start."""
        from ..config import build

        return build(self.read_spec(), rest_point=self.read_meta().get("rest_point"))

    # -- trials ---------------------------------------------------------------------------
    def append(self, record: TrialRecord, grid: TimeGrid) -> None:
        """Commit one finished period: its law state first when one is due (module
        docstring), then its trial file."""
        if not self._dirs_ready:  # a run killed in create() has run.json but no trials/ yet
            self.trials_dir.mkdir(exist_ok=True)
            self.states_dir.mkdir(exist_ok=True)
            self._dirs_ready = True
        due = (
            record.law_state is not None
            and time.monotonic() - self._state_time >= self.state_interval
        )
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
        sync_filesystem(self.path)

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
        from ..schedulers.history import History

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

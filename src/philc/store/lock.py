"""One writer per directory, held by the kernel (``flock``), named in every refusal.

The lock is ``flock(LOCK_EX)`` on ``<dir>/<name>`` (``run.lock``, ``sweep.lock``) for as long as
the writer works, and the file records its holder ({pid, host, since}) so that a refusal can
name it. The kernel drops the lock when the holder's process ends, however it ends, so whether
the holder is alive is the lock itself, not a process id looked up: a pid says nothing across
PID namespaces (containers) or hosts, and a lock file that exists but is still empty (a writer
between creating and filling it) is not a dead writer's.

Protocol:

- *acquire*: open (creating) the file, ``flock(LOCK_EX | LOCK_NB)``; then check that the path
  still names the inode that was locked (a releasing holder unlinks it, so a waiter can lock a
  file nobody will look at again) and, if not, start over; then write the holder record. A
  file left by a writer that died is simply locked again, and its record named in a note.
- *release*: unlink the file while still holding it, then close it.
- *held*: ``flock(LOCK_SH | LOCK_NB)`` on a fresh descriptor, dropped at once. A writer that
  meets such a probe retries for :data:`RETRY_SECONDS` before it refuses.

Why not ``filelock`` (a dependency, for JAX's cache): the refusal names the holder, so the
holder's record lives in the locked file itself, and ``filelock`` opens, truncates or removes
that file as its own internals choose (its documented contract is acquire and release, not
the file's content), which has changed between the releases this package allows (>= 3.12).
This protocol is a few dozen lines of the standard library with one behaviour.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from datetime import UTC, datetime
from pathlib import Path

from ..errors import PhilcError

__all__ = ["DirectoryLock", "RunLockedError"]

#: How long a writer retries a lock that is held before it refuses [s]: a reader's probe
#: (:meth:`DirectoryLock.held`) holds it for microseconds, a writer for its whole run.
RETRY_SECONDS = 0.1


class RunLockedError(PhilcError, RuntimeError):
    """Another live process is writing this directory."""


def _same_file(fd: int, path: Path) -> bool:
    try:
        on_path = os.stat(path)
    except FileNotFoundError:
        return False
    mine = os.fstat(fd)
    return (mine.st_dev, mine.st_ino) == (on_path.st_dev, on_path.st_ino)


class DirectoryLock:
    """One writer per directory (see the module docstring for the protocol).

    Parameters
    ----------
    path : Path
        The directory (created when missing).
    name : str
        The lock file's name inside it.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> with DirectoryLock(folder, "run.lock") as lock:
    ...     print(lock.held(), sorted(lock.holder()))
    True ['host', 'pid', 'since']
    >>> DirectoryLock(folder, "run.lock").held()
    False
    """

    def __init__(self, path: Path, name: str) -> None:
        self.path = Path(path)
        self.file = self.path / name
        self._fd: int | None = None

    def holder(self) -> dict | None:
        """The recorded holder ({pid, host, since}), or None (no file, or not written yet)."""
        try:
            record = json.loads(self.file.read_text())
        except (OSError, ValueError):
            return None
        return record if isinstance(record, dict) else None

    @property
    def owned(self) -> bool:
        """Whether this object holds the lock."""
        return self._fd is not None

    def refuse_if_held(self) -> None:
        """Raise :class:`RunLockedError` if another holder has the lock (for writers that did
        not take it themselves)."""
        if not self.owned and self.held():
            raise self._refusal()

    def held(self) -> bool:
        """Whether a live process holds the lock (this one included)."""
        if self._fd is not None:
            return True
        try:
            fd = os.open(self.file, os.O_RDONLY)
        except FileNotFoundError:
            return False
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        finally:
            os.close(fd)  # (closing drops the probe's shared lock)
        return False

    def _refusal(self) -> RunLockedError:
        h = self.holder() or {}
        who = (
            f"process {h.get('pid')} on {h.get('host')} (since {h.get('since')})"
            if h
            else "a process that has not recorded itself yet"
        )
        return RunLockedError(
            f"`{self.path}` is being written by {who}: its lock {self.file} is held; wait for "
            f"it to end or stop it"
        )

    def acquire(self) -> str | None:
        """Take the lock; return a note when a dead writer's lock file was taken over.

        Raises
        ------
        RunLockedError
            If a live process holds it (after :data:`RETRY_SECONDS` of retries).
        """
        if self._fd is not None:
            return None
        self.path.mkdir(parents=True, exist_ok=True)
        deadline = time.monotonic() + RETRY_SECONDS
        while True:
            fd = os.open(self.file, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                if time.monotonic() >= deadline:
                    raise self._refusal() from None
                time.sleep(0.01)
                continue
            if not _same_file(fd, self.file):  # unlinked by a holder releasing it
                os.close(fd)
                continue
            break
        try:
            previous = os.pread(fd, 4096, 0)
            record = json.dumps(
                {
                    "pid": os.getpid(),
                    "host": socket.gethostname(),
                    "since": datetime.now(UTC).isoformat(timespec="seconds"),
                }
            ).encode()
            os.ftruncate(fd, 0)
            os.pwrite(fd, record, 0)
            os.fsync(fd)
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd
        if not previous.strip():
            return None
        try:
            old = json.loads(previous)
            return (
                f"took over the stale lock of process {old.get('pid')} on {old.get('host')}, "
                f"which is no longer running"
            )
        except (ValueError, AttributeError):
            return "took over a stale, unreadable lock file"

    def release(self) -> None:
        """Give the lock back (only if this object holds it)."""
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        try:
            if _same_file(fd, self.file):
                self.file.unlink(missing_ok=True)
        finally:
            os.close(fd)

    def __enter__(self) -> DirectoryLock:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

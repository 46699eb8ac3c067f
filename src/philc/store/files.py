"""Files of a run directory written atomically: a unique temporary name, sync, rename, sync
the folder; the errors a store raises (full disk, damaged file, existing run)."""

from __future__ import annotations

import itertools
import os
import secrets
from collections.abc import Callable
from pathlib import Path

from ..errors import InvalidArgumentError, PhilcError

__all__ = [
    "SYNC_MODES",
    "CorruptRunError",
    "RunExistsError",
    "StoreWriteError",
    "atomic_write",
    "atomic_write_bytes",
    "sync_filesystem",
]


class RunExistsError(InvalidArgumentError, FileExistsError):
    """The run directory already holds a run (pass ``force`` to overwrite it)."""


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


def sync_filesystem(path: Path) -> None:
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


def atomic_write(path: Path, write: Callable[[Path], object], sync: bool = True) -> None:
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
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""
    atomic_write(path, lambda tmp: tmp.write_bytes(data))

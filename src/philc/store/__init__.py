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
:attr:`RunStore.state_interval` seconds (:data:`STATE_INTERVAL` = 1 by default) have passed since the last one, and when the run ends or stops
(:meth:`RunStore.save_state`). Resume continues from the newest state that matches its digest
and replays the law's updates on the trials after it (at most about a second of updates after
a kill; every period's when none survived). Every trial file carries a SHA-256 checksum of its arrays and
scalars, verified when the run is read. The files are netCDF-3 (xarray's scipy backend, no
extra library; written and read by ``philc._netcdf`` in the layout xarray writes), float64;
:func:`open_run` concatenates them into one ``xarray.Dataset``.
"""

from .dataset import open_run
from .files import SYNC_MODES, CorruptRunError, RunExistsError, StoreWriteError, atomic_write_bytes
from .lock import DirectoryLock, RunLockedError
from .records import StoredRun, summary_dict
from .rundir import STATE_INTERVAL, RunStore

__all__ = [
    "RunStore",
    "DirectoryLock",
    "RunExistsError",
    "RunLockedError",
    "CorruptRunError",
    "StoreWriteError",
    "open_run",
    "summary_dict",
    "atomic_write_bytes",
    "SYNC_MODES",
    "STATE_INTERVAL",
    "StoredRun",
]

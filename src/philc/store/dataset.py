"""A stored run as one ``xarray.Dataset`` (:func:`open_run`), for analysis beside philc."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import InvalidArgumentError
from .files import CorruptRunError
from .records import _SCALARS, _file_record, _read_file
from .rundir import RunStore

if TYPE_CHECKING:
    import xarray as xr

__all__ = ["open_run"]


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

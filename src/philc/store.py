"""Run directories: every finished trial on disk at once, readable with xarray, resumable.

Layout of a run directory::

    config.toml        the resolved configuration (every default written out)
    run.json           philc version, planned periods, status ("running", "complete", "failed")
    trials/00001.nc    one netCDF file per finished trial (period), written atomically
    summary.json       per-period index, kind, cost, delta_t, t0; final cost; monotone; parameters
    final_input.nc     the law's learned nominal input, for replay

Each trial file is written to a temporary name and renamed into place (``os.replace``), so a
process killed at any instant leaves only complete trials behind. The files are netCDF-3
(xarray's scipy backend, no extra library), float64; :func:`open_run` concatenates them into one
``xarray.Dataset`` along a ``trial`` dimension, and ``Dataset.to_dataframe()`` gives pandas.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w
import xarray as xr

from .errors import InvalidArgumentError
from .schedulers.history import History, TrialRecord
from .signals import TimeGrid

__all__ = ["RunStore", "RunExistsError", "open_run"]

_ENGINE = "scipy"


class RunExistsError(InvalidArgumentError, FileExistsError):
    """The run directory already holds a run (pass ``force`` to overwrite it)."""


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _atomic_write_dataset(path: Path, ds: xr.Dataset) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    ds.to_netcdf(tmp, engine=_ENGINE)
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _record_dataset(rec: TrialRecord, grid: TimeGrid) -> xr.Dataset:
    data: dict[str, Any] = {
        "u": (("time", "channel"), rec.u),
        "y": (("time", "channel"), rec.y),
    }
    for name in ("x_start", "x_end", "x_after"):
        val = getattr(rec, name)
        if val is not None:
            data[name] = (("state",), np.asarray(val))
    if rec.saturated is not None:
        data["saturated"] = (("channel",), np.asarray(rec.saturated, dtype=np.int32))
    attrs: dict[str, Any] = {
        "index": int(rec.index),
        "kind": rec.kind,
        "t0": float(rec.t0),
        "cost": float(rec.cost),
        "delta_t": float(rec.delta_t),
        "reached": int(bool(rec.reached)),
        "cost_parts": json.dumps(rec.parts),
    }
    return xr.Dataset(data, coords={"time": grid.t}, attrs=attrs)


def _dataset_record(ds: xr.Dataset) -> TrialRecord:
    a = ds.attrs
    get = lambda n: np.asarray(ds[n].values) if n in ds else None  # noqa: E731
    return TrialRecord(
        index=int(a["index"]),
        kind=str(a["kind"]),
        t0=float(a["t0"]),
        cost=float(a["cost"]),
        parts={k: float(v) for k, v in json.loads(a["cost_parts"]).items()},
        delta_t=float(a["delta_t"]),
        reached=bool(int(a["reached"])),
        u=np.asarray(ds["u"].values),
        y=np.asarray(ds["y"].values),
        x_start=get("x_start"),
        x_end=get("x_end"),
        x_after=get("x_after"),
        saturated=get("saturated"),
    )


class RunStore:
    """A run directory (see the module docstring).

    Parameters
    ----------
    path : str or Path
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    @property
    def trials_dir(self) -> Path:
        return self.path / "trials"

    def exists(self) -> bool:
        """Whether the directory already holds a run."""
        return (self.path / "run.json").exists() or self.trials_dir.exists()

    def create(self, config: dict, planned_periods: int, version: str, force: bool = False) -> None:
        """Start a new run: write config.toml and run.json, with no trials yet."""
        if self.exists():
            if not force:
                raise RunExistsError(
                    f"`{self.path}` already holds a run; pass --force (force=True) to overwrite it"
                )
            for name in ("trials", "figures"):
                shutil.rmtree(self.path / name, ignore_errors=True)
            for name in ("run.json", "summary.json", "final_input.nc", "report.md", "config.toml"):
                (self.path / name).unlink(missing_ok=True)
        self.trials_dir.mkdir(parents=True, exist_ok=True)
        _atomic_write_bytes(self.path / "config.toml", tomli_w.dumps(_toml_safe(config)).encode())
        self.write_meta(
            {
                "philc_version": version,
                "planned_periods": int(planned_periods),
                "status": "running",
                "created": datetime.now(UTC).isoformat(timespec="seconds"),
            }
        )

    def read_meta(self) -> dict:
        """run.json as a dict."""
        path = self.path / "run.json"
        if not path.exists():
            raise InvalidArgumentError(f"`{self.path}` is not a philc run directory (no run.json)")
        return json.loads(path.read_text())

    def write_meta(self, meta: dict) -> None:
        """Replace run.json."""
        _atomic_write_bytes(self.path / "run.json", json.dumps(meta, indent=2).encode())

    def set_status(self, status: str, **extra: Any) -> None:
        """Update the run's status in run.json."""
        meta = self.read_meta()
        meta.update(status=status, **extra)
        self.write_meta(meta)

    def read_config(self) -> dict:
        """The stored resolved configuration (None values restored)."""
        import tomllib

        return _from_toml_safe(tomllib.loads((self.path / "config.toml").read_text()))

    def append(self, record: TrialRecord, grid: TimeGrid) -> None:
        """Write one finished trial (atomically)."""
        path = self.trials_dir / f"{record.index:05d}.nc"
        _atomic_write_dataset(path, _record_dataset(record, grid))

    def trial_files(self) -> list[Path]:
        """The complete trial files, in period order."""
        if not self.trials_dir.exists():
            return []
        return sorted(p for p in self.trials_dir.glob("[0-9]*.nc"))

    def load_history(self, grid: TimeGrid) -> History:
        """All stored trials as a :class:`~philc.schedulers.History`."""
        hist = History(grid)
        for i, path in enumerate(self.trial_files(), start=1):
            with xr.open_dataset(path, engine=_ENGINE) as ds:
                rec = _dataset_record(ds.load())
            if rec.index != i:
                raise InvalidArgumentError(f"`{self.path}`: trial files are not contiguous at {i}")
            hist.append(rec)
        final = self.path / "final_input.nc"
        if final.exists():
            with xr.open_dataset(final, engine=_ENGINE) as ds:
                hist.final_input = np.asarray(ds["u"].values)
        return hist

    def write_final_input(self, u: np.ndarray, grid: TimeGrid) -> None:
        """Store the learned nominal input."""
        ds = xr.Dataset(
            {"u": (("time", "channel"), np.asarray(u))},
            coords={"time": grid.t},
            attrs={"description": "learned nominal input u-bar after the last update"},
        )
        _atomic_write_dataset(self.path / "final_input.nc", ds)

    def write_summary(self, history: History, config: dict) -> dict:
        """Write summary.json from the history; return it."""
        summary = {
            "periods": [
                {
                    "index": r.index,
                    "kind": r.kind,
                    "cost": r.cost,
                    "delta_t": r.delta_t,
                    "t0": r.t0,
                    "reached": r.reached,
                    "parts": r.parts,
                }
                for r in history.records
            ],
            "final_cost": history.final_cost if history.nominal else None,
            "monotone": history.monotone,
            "parameters": config,
        }
        _atomic_write_bytes(self.path / "summary.json", json.dumps(summary, indent=1).encode())
        return summary


def open_run(path: str | Path) -> xr.Dataset:
    """Open every stored trial of a run as one ``xarray.Dataset`` with a ``trial`` dimension.

    Variables: ``u``, ``y`` (trial, time, channel), ``x_start``/``x_end``/``x_after``
    (trial, state) where stored, and per-trial ``index``, ``kind``, ``t0``, ``cost``,
    ``delta_t``, ``reached``.
    """
    store = RunStore(path)
    files = store.trial_files()
    if not files:
        raise InvalidArgumentError(f"`{path}` holds no stored trials")
    parts = []
    for f in files:
        with xr.open_dataset(f, engine=_ENGINE) as ds:
            ds = ds.load()
        scalars = {k: ds.attrs[k] for k in ("index", "kind", "t0", "cost", "delta_t", "reached")}
        ds = ds.assign({k: ((), v) for k, v in scalars.items()})
        ds.attrs = {}
        parts.append(ds)
    out = xr.concat(parts, dim="trial")
    out["reached"] = out["reached"].astype(bool)
    return out.assign_coords(trial=out["index"].values)


def _toml_safe(obj: Any) -> Any:
    """TOML has no null: store None as the string "none"."""
    if isinstance(obj, dict):
        return {k: _toml_safe(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_toml_safe(v) for v in obj]
    return "none" if obj is None else obj


def _from_toml_safe(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _from_toml_safe(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_from_toml_safe(v) for v in obj]
    return None if obj == "none" else obj

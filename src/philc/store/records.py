"""One period or one law state as a netCDF file (``philc._netcdf``), its checksum verified
when read; summary.json's content; a whole run as one ``xarray.Dataset``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from .._netcdf import read_netcdf, write_netcdf
from ..laws.state import LawState, hash_entries
from ..signals import TimeGrid
from .files import CorruptRunError, atomic_write

if TYPE_CHECKING:
    from ..schedulers.history import History, TrialRecord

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


class _File(NamedTuple):
    """One stored netCDF file: data variables and global attributes."""

    arrays: dict[str, np.ndarray]
    attrs: dict[str, Any]


def _atomic_write_file(path: Path, variables: dict, attrs: dict, sync: bool = True) -> None:
    atomic_write(path, lambda tmp: write_netcdf(tmp, variables, attrs), sync)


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
    from ..schedulers.history import TrialRecord  # (the schedulers load with the first read)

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
                **(
                    {"model_disagreement": float(r.info["disagreement"])}
                    if r.info and r.info.get("disagreement") is not None
                    else {}
                ),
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
        **_floors(history, spec),
        "parameters": spec.to_dict(),
    }


def _floors(history: History, spec: Any) -> dict:
    """``floors`` and ``binding_floor`` (:mod:`philc.schedulers.floors`)."""
    from ..schedulers.floors import binding_floor, floors  # (loaded with the first summary)

    b = spec.scheduler.get("b") if getattr(spec, "scheduler", None) is not None else None
    found = floors(history, b)
    bound = binding_floor(history, b)
    return {
        "floors": [f.to_dict() for f in found],
        "binding_floor": None if bound is None else bound.to_dict(),
    }

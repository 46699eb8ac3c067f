r"""Desired trajectories as data: reference files and rest-to-rest waypoint generators.

**Files.** A reference is a table of times t and one column per output:

* ``.csv``: a header ``t,<name1>,<name2>,...`` and one row per time;
* ``.npz``: arrays ``t`` (K,) and ``y`` (K, m);
* ``.nc`` (netCDF): a variable ``y`` over (``t``, channel), ``t`` a coordinate.

The times must be strictly increasing, finite, and cover [0, L]; the values must be finite.
:func:`read_reference` refuses anything else naming the file, the row or column and the value.
:func:`resample` interpolates the table linearly onto the grid's nodes (exact at common nodes).

**Waypoints.** :func:`waypoint_reference` joins waypoints :math:`(t_k, v_k)` by rest-to-rest
segments, :math:`v_k + (v_{k+1} - v_k)\,\sigma(s)`, :math:`s = (t - t_k)/(t_{k+1} - t_k)`, with
:math:`\sigma(s) = 10s^3 - 15s^4 + 6s^5` (minimum jerk: zero velocity and acceleration at every
waypoint) or :math:`\sigma(s) = \tfrac12(1 - \cos\pi s)` (cosine: zero velocity); before the
first waypoint and after the last the value is held.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from .errors import InvalidArgumentError

__all__ = [
    "REFERENCE_SUFFIXES",
    "ReferenceFileError",
    "read_reference",
    "check_reference",
    "resample",
    "waypoint_reference",
    "SEGMENT_SHAPES",
]

REFERENCE_SUFFIXES = (".csv", ".npz", ".nc")
SEGMENT_SHAPES = ("minimum-jerk", "cosine")


class ReferenceFileError(InvalidArgumentError):
    """A reference file is malformed; the message names the file, row or column, and value."""


def _csv(path: Path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if any(c.strip() for c in r)]
    except UnicodeDecodeError:
        raise ReferenceFileError(f"{path}: not a text (CSV) file") from None
    if not rows:
        raise ReferenceFileError(f"{path}: empty file; expected a header `t,<name1>,...` and rows")
    header = [c.strip() for c in rows[0]]
    if len(header) < 2 or header[0] != "t":
        raise ReferenceFileError(
            f"{path}: row 1: the header must be `t,<name1>,<name2>,...`; got {','.join(header)!r}"
        )
    if len(rows) < 2:
        raise ReferenceFileError(f"{path}: no data rows after the header")
    data = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ReferenceFileError(
                f"{path}: row {i}: {len(row)} columns, but the header has {len(header)}"
            )
        for j, cell in enumerate(row):
            try:
                value = float(cell)
            except ValueError:
                raise ReferenceFileError(
                    f"{path}: row {i}, column {header[j]!r}: not a number: {cell.strip()!r}"
                ) from None
            if not math.isfinite(value):
                raise ReferenceFileError(
                    f"{path}: row {i}, column {header[j]!r}: not finite: {cell.strip()!r}"
                )
            data[i - 2, j] = value
    return data[:, 0], data[:, 1:], header[1:]


def _npz(path: Path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    try:
        with np.load(path) as z:
            if "t" not in z or "y" not in z:
                raise ReferenceFileError(f"{path}: needs arrays `t` and `y`; has {sorted(z.files)}")
            t, y = np.asarray(z["t"], dtype=float), np.asarray(z["y"], dtype=float)
    except (OSError, ValueError) as exc:
        raise ReferenceFileError(f"{path}: not a readable .npz file ({exc})") from None
    return (
        t,
        (y[:, None] if y.ndim == 1 else y),
        [f"y{j + 1}" for j in range(y.shape[-1] if y.ndim > 1 else 1)],
    )


def _nc(path: Path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    import xarray as xr

    try:
        with xr.open_dataset(path) as ds:
            if "y" not in ds:
                raise ReferenceFileError(f"{path}: needs a variable `y` over (t, channel)")
            y = ds["y"]
            tdim = "t" if "t" in y.dims else y.dims[0]
            t = np.asarray(ds[tdim].values, dtype=float)
            y = y.transpose(tdim, ...)
            vals = np.asarray(y.values, dtype=float)
            names = (
                [str(c) for c in y[y.dims[1]].values]
                if y.ndim == 2 and y.dims[1] in y.coords
                else None
            )
    except ReferenceFileError:
        raise
    except Exception as exc:  # noqa: BLE001 - xarray's backends raise many kinds
        raise ReferenceFileError(
            f"{path}: not a readable netCDF file ({type(exc).__name__}: {exc})"
        ) from None
    vals = vals[:, None] if vals.ndim == 1 else vals
    return t, vals, names or [f"y{j + 1}" for j in range(vals.shape[1])]


def read_reference(path: str | Path) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Read a reference table: times (K,), values (K, m) and the column names.

    Raises
    ------
    ReferenceFileError
        For a missing, empty or malformed file, non-finite values, or times that are not
        strictly increasing.
    """
    p = Path(path)
    if p.suffix not in REFERENCE_SUFFIXES:
        raise ReferenceFileError(f"{p}: a reference file must end in one of {REFERENCE_SUFFIXES}")
    if not p.is_file():
        raise ReferenceFileError(f"{p}: no such reference file")
    t, y, names = {".csv": _csv, ".npz": _npz, ".nc": _nc}[p.suffix](p)
    if t.ndim != 1 or y.ndim != 2 or y.shape[0] != t.size or t.size < 2:
        raise ReferenceFileError(f"{p}: needs at least 2 times and one row of values per time")
    for what, arr in (("t", t), ("y", y)):
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            k = int(bad[0][0])
            raise ReferenceFileError(
                f"{p}: row {k + 1} of `{what}` is not finite: {arr[k].tolist()!r}"
            )
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        word = "repeats" if steps[k] == 0 else "goes back from"
        raise ReferenceFileError(
            f"{p}: times must be strictly increasing; t = {float(t[k + 1])!r} (data row {k + 2}) "
            f"{word} t = {float(t[k])!r}"
        )
    return t, y, names


def check_reference(path: str | Path, t: np.ndarray, y: np.ndarray, L: float, m: int) -> None:
    """The table must cover [0, L] and have one column per output (m)."""
    if y.shape[1] != m:
        raise ReferenceFileError(
            f"{path}: {y.shape[1]} value columns, but the plant has {m} outputs"
        )
    tol = 1e-9 * max(1.0, L)
    if t[0] > tol or t[-1] < L - tol:
        raise ReferenceFileError(
            f"{path}: times cover [{t[0]:g}, {t[-1]:g}] but must cover the period [0, {L:g}]"
        )


def resample(t: np.ndarray, y: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Linear interpolation of the table onto ``nodes`` (exact where they coincide)."""
    return np.stack([np.interp(nodes, t, y[:, j]) for j in range(y.shape[1])], axis=1)


def waypoint_reference(
    t: np.ndarray, times: object, values: object, shape: str = "minimum-jerk"
) -> np.ndarray:
    """Rest-to-rest segments through waypoints (see the module docstring); shape (len(t), m)."""
    if shape not in SEGMENT_SHAPES:
        raise InvalidArgumentError(f"`shape` must be one of {SEGMENT_SHAPES}; got {shape!r}")
    ts = np.asarray(times, dtype=float)
    vs = np.asarray(values, dtype=float)
    vs = vs[:, None] if vs.ndim == 1 else vs
    if ts.ndim != 1 or ts.size < 1 or vs.shape[0] != ts.size or np.any(np.diff(ts) <= 0):
        raise InvalidArgumentError(
            "`times` must be strictly increasing with one row of `values` per time"
        )
    t = np.asarray(t, dtype=float)
    out = np.repeat(vs[:1], t.size, axis=0)
    for k in range(ts.size - 1):
        s = np.clip((t - ts[k]) / (ts[k + 1] - ts[k]), 0.0, 1.0)
        sigma = (
            s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
            if shape == "minimum-jerk"
            else 0.5 - 0.5 * np.cos(np.pi * s)
        )
        seg = (t >= ts[k]) & (t <= ts[k + 1]) if k == 0 else (t > ts[k]) & (t <= ts[k + 1])
        out[seg] = vs[k] + (vs[k + 1] - vs[k]) * sigma[seg, None]
    out[t > ts[-1]] = vs[-1]
    return out

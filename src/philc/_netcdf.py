"""netCDF-3 files of named arrays and attributes, written and read with ``scipy.io.netcdf_file``.

The run directory's files are read by users with xarray (:func:`philc.store.open_run`); philc
itself writes and reads them here, without building an ``xarray.Dataset`` per period (whose
first construction in a process imports every installed duck-array library, dask included:
about a second). The layout is the one xarray's scipy backend writes (64-bit-offset netCDF-3,
big-endian, dimension coordinates as variables), so files from either are read by both.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from scipy.io import netcdf_file

__all__ = ["read_netcdf", "write_netcdf"]

_INT32 = np.iinfo(np.int32)


def _attribute(name: str, value: Any) -> Any:
    """An attribute as netCDF-3 stores it: text, int32 or float64 (as xarray encodes them)."""
    if isinstance(value, str):
        return value.encode()
    if isinstance(value, (bool, np.bool_)):
        return np.int32(value)
    if isinstance(value, (int, np.integer)):
        if not _INT32.min <= int(value) <= _INT32.max:
            raise ValueError(f"attribute {name!r} = {value} does not fit netCDF-3's int32")
        return np.int32(value)
    if isinstance(value, (float, np.floating)):
        return np.float64(value)
    raise TypeError(f"attribute {name!r}: cannot store a {type(value).__name__}")


def write_netcdf(
    path: str | Path,
    variables: dict[str, tuple[tuple[str, ...], np.ndarray]],
    attrs: dict[str, Any],
) -> None:
    """Write ``variables`` ({name: (dims, array)}, float64 or int32) and global ``attrs``."""
    sizes: dict[str, int] = {}
    arrays = {}
    for name, (dims, value) in variables.items():
        arr = np.asarray(value)
        if arr.dtype.kind == "f":
            arr = arr.astype(np.float64, copy=False)
        elif arr.dtype.kind in "iub":
            if (
                arr.size
                and arr.dtype.kind != "b"
                and not (_INT32.min <= int(arr.min()) and int(arr.max()) <= _INT32.max)
            ):
                raise ValueError(f"variable {name!r}: values beyond netCDF-3's int32")
            arr = arr.astype(np.int32, copy=False)
        else:
            raise TypeError(f"variable {name!r}: cannot store dtype {arr.dtype}")
        if arr.ndim != len(dims):
            raise ValueError(f"variable {name!r}: {arr.ndim} dimensions, {len(dims)} names")
        for dim, n in zip(dims, arr.shape, strict=True):
            if sizes.setdefault(dim, n) != n:
                raise ValueError(f"dimension {dim!r}: sizes {sizes[dim]} and {n}")
        arrays[name] = (dims, arr)
    with netcdf_file(path, "w", version=2) as f:
        for dim, n in sizes.items():
            f.createDimension(dim, n)
        for key, value in attrs.items():
            setattr(f, key, _attribute(key, value))
        for name, (dims, arr) in arrays.items():
            f.createVariable(name, arr.dtype.char, dims)[...] = arr


def _decoded(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.ndarray) and value.shape == (1,):
        value = value[0]
    if isinstance(value, np.generic):
        return value.item()
    return value


def read_netcdf(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The data variables (native byte order; dimension coordinates left out) and the global
    attributes (str, int or float) of a netCDF-3 file."""
    with netcdf_file(path, "r", mmap=False) as f:
        arrays = {}
        for name, var in f.variables.items():
            if var.dimensions == (name,):
                continue  # a dimension coordinate, such as time
            data = np.asarray(var.data)
            arrays[name] = data.astype(data.dtype.newbyteorder("="))
        attrs = {k: _decoded(v) for k, v in f._attributes.items()}
    return arrays, attrs

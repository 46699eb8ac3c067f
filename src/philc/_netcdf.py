"""netCDF-3 files of named arrays and attributes: written by philc, read with ``scipy.io.netcdf_file``.

The run directory's files are read by users with xarray (:func:`philc.store.open_run`); philc
itself writes and reads them here, without building an ``xarray.Dataset`` per period (whose
first construction in a process imports every installed duck-array library, dask included:
about a second). The layout is the one xarray's scipy backend writes (64-bit-offset netCDF-3,
big-endian, dimension coordinates as variables), so files from either are read by both.

:func:`write_netcdf` encodes the file itself, in memory, and writes it at once: the bytes are
those ``scipy.io.netcdf_file`` writes (tests compare them), for the subset philc stores
(fixed dimensions, float64 and int32 variables without attributes, text, int32 and float64
global attributes), in about half its time (``benchmarks/bench_store.py``: a trial file of
the arm at 10 ms, open and close included, 0.34 ms against 0.69 ms for its ~200 small writes
and seeks). Reading stays with ``netcdf_file``.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np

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
    for dim, n in sizes.items():
        if n == 0:  # netCDF-3 reserves length 0 for its record (unlimited) dimension
            raise ValueError(f"dimension {dim!r} has length 0; netCDF-3 cannot store it")
    data = _encode(sizes, {key: _attribute(key, value) for key, value in attrs.items()}, arrays)
    with open(path, "wb") as fh:
        fh.write(data)


# netCDF-3's tags: the lists (absent: 8 zero bytes) and the types philc stores
_DIMENSIONS, _VARIABLES, _ATTRIBUTES = 10, 11, 12
_CHAR, _INT, _DOUBLE = 2, 4, 6
_VAR_TYPE = {"i": (_INT, ">i4"), "d": (_DOUBLE, ">f8")}  # by dtype.char: tag, big-endian dtype


def _name(out: list[bytes], text: str) -> None:
    raw = text.encode("latin1")
    out.append(struct.pack(">i", len(raw)) + raw + b"\0" * (-len(raw) % 4))


def _encode(sizes: dict[str, int], attrs: dict[str, Any], arrays: dict[str, tuple]) -> bytes:
    """The netCDF-3 64-bit-offset file ``netcdf_file(..., version=2)`` writes, byte for byte:
    header (dimensions, global attributes, variables sorted by shape, largest first, each with
    the 8-byte offset of its data), then the data, big-endian."""
    out = [b"CDF\x02", struct.pack(">i", 0)]  # no record variables
    if sizes:
        out.append(struct.pack(">ii", _DIMENSIONS, len(sizes)))
        for dim, n in sizes.items():
            _name(out, dim)
            out.append(struct.pack(">i", n))
    else:
        out.append(b"\0" * 8)
    if attrs:
        out.append(struct.pack(">ii", _ATTRIBUTES, len(attrs)))
        for key, value in attrs.items():
            _name(out, key)
            if isinstance(value, bytes):
                raw = value or b"\0"  # numpy stores b"" as one NUL, as scipy writes it
                out.append(struct.pack(">ii", _CHAR, len(raw)) + raw + b"\0" * (-len(raw) % 4))
            elif isinstance(value, np.int32):
                out.append(struct.pack(">iii", _INT, 1, int(value)))
            else:
                out.append(struct.pack(">iid", _DOUBLE, 1, float(value)))
    else:
        out.append(b"\0" * 8)
    order = sorted(arrays, key=lambda k: arrays[k][1].shape, reverse=True)
    dim_ids = {dim: i for i, dim in enumerate(sizes)}
    blobs, offsets = [], []
    if order:
        out.append(struct.pack(">ii", _VARIABLES, len(order)))
        for name in order:
            dims, arr = arrays[name]
            tag, big = _VAR_TYPE[arr.dtype.char]
            blob = np.ascontiguousarray(arr, dtype=big).tobytes()
            blobs.append(blob)
            _name(out, name)
            out.append(struct.pack(">i", len(dims)))
            out.extend(struct.pack(">i", dim_ids[d]) for d in dims)
            out.append(b"\0" * 8)  # no variable attributes
            out.append(struct.pack(">ii", tag, len(blob)))
            offsets.append(len(out))
            out.append(b"")  # the data's offset, known once the header is
    else:
        out.append(b"\0" * 8)
    start = sum(map(len, out)) + 8 * len(offsets)
    for slot, blob in zip(offsets, blobs, strict=True):
        out[slot] = struct.pack(">q", start)
        start += len(blob)
    return b"".join(out + blobs)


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
    from scipy.io import netcdf_file  # (writing needs no scipy)

    with netcdf_file(path, "r", mmap=False) as f:
        arrays = {}
        for name, var in f.variables.items():
            if var.dimensions == (name,):
                continue  # a dimension coordinate, such as time
            data = np.asarray(var.data)
            arrays[name] = data.astype(data.dtype.newbyteorder("="))
        attrs = {k: _decoded(v) for k, v in f._attributes.items()}
    return arrays, attrs

"""Argument checks shared by the public entry points (private).

Each check names the argument, the expected form and what was given, and raises
:class:`~philc.errors.InvalidArgumentError` before any computation starts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .errors import InvalidArgumentError


def _describe(value: object) -> str:
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape}"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def real_scalar(name: str, value: object) -> float:
    """Return ``value`` as a finite float or raise naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        if not (isinstance(value, np.ndarray) and value.shape == ()):
            raise InvalidArgumentError(f"`{name}` must be a real number; got {_describe(value)}")
    out = float(value)
    if not math.isfinite(out):
        raise InvalidArgumentError(f"`{name}` must be finite; got {out}")
    return out


def positive(name: str, value: object) -> float:
    """Return ``value`` as a float > 0 or raise."""
    out = real_scalar(name, value)
    if out <= 0:
        raise InvalidArgumentError(f"`{name}` must be positive; got {out!r}")
    return out


def nonnegative(name: str, value: object) -> float:
    """Return ``value`` as a float >= 0 or raise."""
    out = real_scalar(name, value)
    if out < 0:
        raise InvalidArgumentError(f"`{name}` must be non-negative; got {out!r}")
    return out


def positive_int(name: str, value: object) -> int:
    """Return ``value`` as an int >= 1 or raise."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InvalidArgumentError(f"`{name}` must be a positive integer; got {_describe(value)}")
    return int(value)


def boolean(name: str, value: object) -> bool:
    """Return ``value`` if it is a bool (True or False) or raise."""
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidArgumentError(f"`{name}` must be true or false; got {_describe(value)}")
    return bool(value)


def nonnegative_int(name: str, value: object) -> int:
    """A whole number >= 0."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise InvalidArgumentError(f"`{name}` must be a whole number >= 0; got {_describe(value)}")
    return int(value)


def finite_array(name: str, value: object, shape: Sequence[int | None] | None = None) -> np.ndarray:
    """Return ``value`` as a finite float64 array of the given shape (None = any size).

    Raises
    ------
    InvalidArgumentError
        If it is not numeric, has the wrong shape or holds NaN/inf.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidArgumentError(
            f"`{name}` must be a numeric array; got {_describe(value)}"
        ) from None
    if shape is not None:
        ok = arr.ndim == len(shape) and all(
            s is None or s == d for s, d in zip(shape, arr.shape, strict=False)
        )
        if not ok:
            want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
            raise InvalidArgumentError(f"`{name}` must have shape {want}; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise InvalidArgumentError(
            f"`{name}` must be finite; got a non-finite value at index {tuple(int(i) for i in bad)}"
        )
    return arr


def signal(name: str, value: object, n_nodes: int, n_channels: int) -> np.ndarray:
    """Return a signal as a finite float64 array of shape (n_nodes, n_channels).

    A 1-D array of length ``n_nodes`` is accepted for a single channel.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidArgumentError(
            f"`{name}` must be a numeric array; got {_describe(value)}"
        ) from None
    if arr.ndim == 1 and n_channels == 1:
        arr = arr[:, None]
    if arr.shape != (n_nodes, n_channels):
        raise InvalidArgumentError(
            f"`{name}` must be a signal of shape (n_nodes, n_channels) = "
            f"({n_nodes}, {n_channels}); got shape {arr.shape}"
        )
    return finite_array(name, arr)

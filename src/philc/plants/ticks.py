"""One stretch of a real-time device's ticks: the readings it returned, checked, how the ticks
went, and the readings resampled onto the grid (used by :class:`philc.RealtimeDevice`)."""

from __future__ import annotations

import inspect
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InvalidArgumentError

__all__ = [
    "DeviceFault",
    "Ticks",
    "async_exchange",
    "awaited",
    "device_sender",
    "parse_reading",
]


class DeviceFault(Exception):
    """A device fault inside one trial or wait, at tick ``sample`` (retried by the caller)."""

    def __init__(self, message: str, sample: int) -> None:
        super().__init__(message)
        self.sample = sample


def device_sender(device: Any) -> Callable[[np.ndarray], object]:
    """One tick's exchange with ``device``: its ``exchange(u)``, else ``command(u)`` then
    ``read()``. A device without either, or without ``stop()``, is refused."""
    has = {a: callable(getattr(device, a, None)) for a in ("exchange", "command", "read")}
    if not (has["exchange"] or (has["command"] and has["read"])):
        raise InvalidArgumentError(
            f"`device` must have exchange(u) or command(u) and read(); "
            f"{type(device).__name__} has neither"
        )
    if not callable(getattr(device, "stop", None)):
        raise InvalidArgumentError(
            f"`device` must have stop() (the emergency stop); {type(device).__name__} has none"
        )
    if has["exchange"]:
        return device.exchange

    def command_read(u: np.ndarray) -> object:
        device.command(u)
        return device.read()

    return command_read


async def async_exchange(device: Any, u: np.ndarray) -> object:
    """One exchange with an asyncio device (any of its methods may be coroutines)."""

    async def call(fn, *args):  # noqa: ANN001, ANN202
        out = fn(*args)
        return await out if inspect.isawaitable(out) else out

    if callable(getattr(device, "exchange", None)):
        return await call(device.exchange, u)
    await call(device.command, u)
    return await call(device.read)


async def awaited(out: Awaitable[Any]) -> Any:
    """The result of an awaitable (to run a device's coroutine with ``asyncio.run``)."""
    return await out


def parse_reading(
    out: object, k: int, stamp: float, m: int
) -> tuple[float, np.ndarray, np.ndarray | None]:
    """A device's reading at tick ``k`` as ``(t, y, x)``.

    ``out`` is ``y``, ``(t, y)`` or ``(t, y, x)``; ``stamp`` is the time it returned (the
    reading's time when it has none). y must hold ``m`` finite numbers and x, when given, finite
    ones; anything else is a :class:`DeviceFault` naming the channel or entry.
    """
    t, y, x = stamp, out, None
    if isinstance(out, tuple):
        if len(out) == 2:
            t, y = out
        elif len(out) == 3:
            t, y, x = out
        else:
            raise DeviceFault(f"a reading must be y, (t, y) or (t, y, x); got {len(out)} items", k)
    try:
        ya = np.asarray(y, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise DeviceFault(f"the reading is not numeric: {y!r}", k) from None
    if ya.shape != (m,):
        raise DeviceFault(f"the reading has {ya.size} values, expected {m} (one per channel)", k)
    bad = np.flatnonzero(~np.isfinite(ya))
    if bad.size:
        raise DeviceFault(f"channel {int(bad[0])} read {ya[bad[0]]}", k)
    xa = None if x is None else np.asarray(x, dtype=float).reshape(-1)
    if xa is not None and not np.all(np.isfinite(xa)):
        bad_x = int(np.flatnonzero(~np.isfinite(xa))[0])
        raise DeviceFault(f"state entry {bad_x} is not finite", k)
    return float(t), ya, xa


@dataclass
class Ticks:
    """The readings of one stretch of ticks (times from its start) and how the ticks went."""

    t: list = field(default_factory=list)
    y: list = field(default_factory=list)
    x: list = field(default_factory=list)
    jitter: list = field(default_factory=list)
    late: int = 0
    missed: int = 0
    ticks: int = 0
    k: int = 0  # the tick under way (the period's sample index)
    unsafe: str | None = None

    def timing(self) -> dict:
        """Ticks sent, late and missed; the largest and the median lag behind the due time."""
        j = np.asarray(self.jitter) if self.jitter else np.zeros(1)
        return {
            "ticks": self.ticks,
            "late": self.late,
            "missed": self.missed,
            "max_jitter": float(np.max(j)),
            "median_jitter": float(np.median(j)),
        }

    def on_grid(self, nodes: int, dt: float) -> tuple[np.ndarray, np.ndarray | None]:
        """y (and x, if every reading had one) at the grid's ``nodes`` nodes k·dt, linearly
        interpolated in the readings' time stamps."""
        t = np.asarray(self.t)
        order = np.argsort(t, kind="stable")
        t = t[order]
        grid_t = np.arange(nodes) * dt

        def resample(rows: list) -> np.ndarray:
            a = np.asarray(rows)[order]
            return np.column_stack([np.interp(grid_t, t, a[:, c]) for c in range(a.shape[1])])

        xs = None if any(x is None for x in self.x) else resample(self.x)
        return resample(self.y), xs

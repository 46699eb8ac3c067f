"""The stepping interface every learning law follows, and learning gains.

A law is a small state machine. The driver (a scheduler, or a person at a test rig) asks it
for the next input with :meth:`Law.next_input`, runs that input on the plant for one period,
and hands the measured trial back with :meth:`Law.observe`::

    while not done:
        request = law.next_input()          # Request(u, kind), kind "nominal" or "probe"
        trial = plant.run(request.u)        # or: apply request.u on the rig, measure y
        law.observe(trial)                  # anything with a .y attribute of shape (N + 1, m)

A law whose update needs an extra experiment (the paper's law needs one probe per update)
asks for it; a law that needs none only asks for nominal trials.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError

__all__ = ["Request", "Law", "GainSchedule", "as_gain"]

TrialKind = Literal["nominal", "probe"]


@dataclass(frozen=True)
class Request:
    """The input a law asks to be applied next, and what kind of trial it is."""

    u: np.ndarray
    kind: TrialKind


@runtime_checkable
class Law(Protocol):
    """A learning law behind the stepping interface."""

    @property
    def u(self) -> np.ndarray:
        """The current nominal input."""
        ...

    @property
    def iteration(self) -> int:
        """Number of completed updates."""
        ...

    def next_input(self) -> Request: ...

    def observe(self, trial: object) -> None: ...


class GainSchedule:
    r"""A learning gain K(i) >= 0: a constant, one value per channel, or a schedule i -> K.

    Parameters
    ----------
    gain : float, array_like (m,), or callable
        A scalar, a per-channel vector, or ``gain(i)`` returning either for update i
        (i = 0, 1, ...).
    n_channels : int
        m, to check per-channel gains.
    """

    def __init__(self, gain: float | object | Callable[[int], object], n_channels: int) -> None:
        self.n_channels = v.positive_int("n_channels", n_channels)
        if callable(gain):
            self._fn: Callable[[int], object] | None = gain
            self._const = None
        else:
            self._fn = None
            self._const = self._check(gain, None)

    def _check(self, value: object, i: int | None) -> np.ndarray:
        where = "`gain`" if i is None else f"`gain({i})`"
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidArgumentError(
                f"{where} must be a number or an array; got {value!r}"
            ) from None
        if arr.ndim > 1 or (arr.ndim == 1 and arr.shape != (self.n_channels,)):
            raise InvalidArgumentError(
                f"{where} must be a scalar or one value per channel ({self.n_channels}); "
                f"got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise InvalidArgumentError(
                f"{where} must be finite and non-negative; got {arr.tolist()}"
            )
        return arr

    def __call__(self, i: int) -> np.ndarray:
        """K(i) as a scalar array or a (m,) array, broadcastable against (N + 1, m) signals."""
        if self._fn is None:
            return self._const  # type: ignore[return-value]
        return self._check(self._fn(i), i)


def as_gain(gain: object, n_channels: int) -> GainSchedule:
    """Return ``gain`` as a :class:`GainSchedule` (unchanged if it already is one)."""
    return gain if isinstance(gain, GainSchedule) else GainSchedule(gain, n_channels)


class LawBase:
    """Shared bookkeeping of the built-in laws (private to philc.laws): cost, grid, input.

    Parameters
    ----------
    cost : Cost
    grid : TimeGrid
    u0 : array_like (N + 1, m)
        The first nominal input.
    bounds : (lower, upper), optional
        Box limits on the input, each a scalar or one value per channel; every updated
        nominal input is projected onto the box (a projected-gradient step). Probe inputs
        are not projected, so that the measured gradient stays unbiased.
    support : int, optional
        Only the first ``support`` nodes of the input may be nonzero (the observation tail,
        :mod:`philc.tail`): updates are projected onto that subspace.
    """

    def __init__(
        self,
        cost: object,
        grid: object,
        u0: object,
        bounds: tuple | None = None,
        support: int | None = None,
    ) -> None:
        from ..costs import Cost
        from ..signals import TimeGrid

        if not isinstance(cost, Cost):
            raise InvalidArgumentError(f"`cost` must be a philc Cost; got {type(cost).__name__}")
        if not isinstance(grid, TimeGrid):
            raise InvalidArgumentError(f"`grid` must be a TimeGrid; got {type(grid).__name__}")
        self.cost = cost
        self.grid = grid
        self._u = v.finite_array("u0", u0, (grid.n_nodes, None)).copy()
        self.n_channels = self._u.shape[1]
        self._iteration = 0
        self.support = None
        if support is not None:
            self.support = v.positive_int("support", support)
            if self.support > grid.n_nodes:
                raise InvalidArgumentError(
                    f"`support` must be at most the grid's {grid.n_nodes} nodes; got {support}"
                )
        self.bounds = None
        if bounds is not None:
            try:
                lo, hi = bounds
            except (TypeError, ValueError):
                raise InvalidArgumentError(
                    f"`bounds` must be a pair (lower, upper); got {bounds!r}"
                ) from None
            lo = np.broadcast_to(np.asarray(lo, dtype=float), (self.n_channels,)).copy()
            hi = np.broadcast_to(np.asarray(hi, dtype=float), (self.n_channels,)).copy()
            if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
                raise InvalidArgumentError(
                    f"`bounds` must have lower <= upper; got {lo.tolist()}, {hi.tolist()}"
                )
            self.bounds = (lo, hi)
        self._u = self._project(self._u)

    def _project(self, u: np.ndarray) -> np.ndarray:
        """Project onto the input box and the support (identity without either)."""
        if self.bounds is not None:
            u = np.clip(u, self.bounds[0], self.bounds[1])
        if self.support is not None and self.support < u.shape[0]:
            u = u.copy()
            u[self.support :] = 0.0
        return u

    @property
    def u(self) -> np.ndarray:
        """The current nominal input (a copy)."""
        return self._u.copy()

    @property
    def iteration(self) -> int:
        """Number of completed updates."""
        return self._iteration

    def _measured(self, trial: object) -> np.ndarray:
        y = getattr(trial, "y", None)
        if y is None:
            raise InvalidArgumentError(
                f"`trial` must have a `.y` output signal; got {type(trial).__name__}"
            )
        return v.finite_array("trial.y", y, self._u.shape)

"""A user's own device as a :class:`~philc.plants.Plant`: two callbacks, philc does the rest."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError
from ..signals import TimeGrid
from .base import RestResult, Trial

__all__ = ["CallbackPlant"]


class CallbackPlant:
    """A plant whose experiments are run by user functions (hardware, another simulator, ...).

    Parameters
    ----------
    grid : TimeGrid
        The period and sampling of the experiments.
    n_inputs : int
        Number of input (and output) channels m.
    run : callable
        ``run(u) -> y`` or ``run(u) -> (y, x)``: apply the input u (N + 1, m) for one period,
        return the measured output (N + 1, m) and, if measured, the state (N + 1, n).
    rest : callable
        ``rest(b, max_wait) -> (delta_t, reached)`` or ``(delta_t, reached, x)``: hold u = 0
        until the state is within b of rest (or max_wait seconds), report the waiting time.
    reset : callable, optional
        ``reset(x0)``: bring the device back to its initial state (for reset-based ILC).
    rest_point : array_like (n,), optional
        The centre of the waiting step's ball, used to report the distance of a state that
        ``rest`` returns (zeros of the state's size by default).

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.01)
    >>> def experiment(u):                 # your rig: apply u for one period, return y
    ...     return 2.0 * u
    ...
    >>> def wait(b, max_wait):             # hold u = 0 until at rest: (delta_t, reached)
    ...     return 0.5, True
    ...
    >>> plant = CallbackPlant(grid, 1, experiment, wait)
    >>> plant.run(np.ones((grid.n_nodes, 1))).y[:3, 0]
    array([2., 2., 2.])
    >>> plant.rest(0.05, 10.0).delta_t
    0.5
    """

    def __init__(
        self,
        grid: TimeGrid,
        n_inputs: int,
        run: Callable,
        rest: Callable,
        reset: Callable | None = None,
        rest_point: object | None = None,
    ) -> None:
        if not isinstance(grid, TimeGrid):
            raise InvalidArgumentError(f"`grid` must be a TimeGrid; got {type(grid).__name__}")
        for name, fn in (("run", run), ("rest", rest)):
            if not callable(fn):
                raise InvalidArgumentError(f"`{name}` must be callable; got {type(fn).__name__}")
        if reset is not None and not callable(reset):
            raise InvalidArgumentError(
                f"`reset` must be callable or None; got {type(reset).__name__}"
            )
        self.grid = grid
        self.n_inputs = v.positive_int("n_inputs", n_inputs)
        self._run, self._rest, self._reset = run, rest, reset
        self._time = 0.0
        self._state: np.ndarray | None = None
        self.rest_point = (
            None if rest_point is None else v.finite_array("rest_point", rest_point, (None,))
        )

    @property
    def time(self) -> float:
        return self._time

    @property
    def state(self) -> np.ndarray | None:
        """The last measured state, if the device reports one."""
        return None if self._state is None else self._state.copy()

    def run(self, u: object) -> Trial:
        ua = self.grid.check("u", u, self.n_inputs)
        out = self._run(ua.copy())
        y, x = out if isinstance(out, tuple) else (out, None)
        ya = v.signal("the output returned by `run`", y, self.grid.n_nodes, self.n_inputs)
        xa = (
            None
            if x is None
            else v.finite_array("the state returned by `run`", x, (self.grid.n_nodes, None))
        )
        trial = Trial(self._time, self.grid.t, ua, ya, xa)
        self._state = None if xa is None else xa[-1].copy()
        self._time += self.grid.L
        return trial

    def restore(self, x: object | None, time: float, trials: int = 0) -> None:
        """Continue a stored run: the device is where it is; philc takes its clock and state."""
        self._state = None if x is None else v.finite_array("x", x, (None,)).copy()
        self._time = v.nonnegative("time", time)

    def rest(self, b: float, max_wait: float, center: object | None = None) -> RestResult:
        """Call the user's ``rest(b, max_wait)``; the distance is measured from ``center``
        (the plant's ``rest_point``, else zeros)."""
        out = self._rest(v.positive("b", b), v.positive("max_wait", max_wait))
        if not isinstance(out, tuple) or len(out) not in (2, 3):
            raise InvalidArgumentError(
                f"`rest` must return (delta_t, reached) or (delta_t, reached, x); got {out!r}"
            )
        dt = v.nonnegative("the delta_t returned by `rest`", out[0])
        x = (
            None
            if len(out) == 2 or out[2] is None
            else v.finite_array("the state returned by `rest`", out[2])
        )
        if x is not None:
            self._state = x.copy()
        self._time += dt
        if x is None:
            return RestResult(dt, bool(out[1]), None, float("nan"))
        c = self.rest_point if center is None else v.finite_array("center", center, (None,))
        c = np.zeros_like(x) if c is None else c
        if c.shape != x.shape:
            raise InvalidArgumentError(
                f"the rest point has shape {c.shape} but `rest` returned a state of shape {x.shape}"
            )
        return RestResult(dt, bool(out[1]), x, float(np.linalg.norm(x - c)))

    def reset(self, x0: object | None = None) -> None:
        if self._reset is None:
            raise InvalidArgumentError("this CallbackPlant was given no `reset` callback")
        self._reset(x0)
        self._time = 0.0

r"""A device driven in real time: philc keeps the clock, the user supplies one sample's I/O.

The device contract (any object; :class:`~philc.plants.standin.MujocoStandIn` is one):

* ``exchange(u) -> reading`` — send the command u (m,) and return the latest measurement; or
  ``command(u)`` and ``read() -> reading`` separately;
* a reading is ``y`` (m,), ``(t, y)`` or ``(t, y, x)``: t the time the sample was taken on
  :func:`time.monotonic`'s clock (philc stamps it on return when left out), x the state where
  the device measures it (the waiting step's ball is then on x, else on y);
* ``stop()`` — an emergency stop: hold a safe state (zero input) now; it may be called from
  another thread while ``exchange`` hangs;
* optional: ``rest_point`` (the state x* of the ball), ``close()``.

Any of these may be ``async def`` (an asyncio driver): the tick thread then runs them on an
event loop of its own, one ``run_until_complete`` per tick, and ``stop()`` on a fresh loop.

**Timing.** Tick k of a period is due at :math:`t_0 + k\,\Delta t` on the monotonic clock; the
loop sleeps to 0.3 ms before it and spins the rest, sends u(t_k) and stores the reading with
its time stamp. A tick sent more than ``late_after`` after its due time is *late*; a tick whose
due time passed by a whole step before it could be sent is *missed* (its command is never
sent: the loop catches up rather than bursting). The readings are resampled onto the grid by
linear interpolation in their time stamps. The wait (u = 0) runs on the same clock, the next
period starts at the tick after it. Every trial's ``timing`` (late, missed, largest and median
jitter) is stored with it; a trial with more than ``max_late`` late or missed ticks is run
again after a wait (at most :data:`LATE_REPEATS` times; its discarded attempts are counted).

**Faults.** An exception from the device, or a reading that is not finite or has the wrong
shape, stops the device (``stop()``), waits, and runs the trial again, at most ``retries``
times; then :class:`DeviceError` names the trial, the sample and the channel (the run stops
with every completed period on disk and resumes). A call that has not returned after
``timeout`` s is a hang: ``stop()`` is called from the watching thread and the run stops at
once (no retry: the driver may be wedged). Any interruption of the caller (Ctrl-C, SIGTERM)
while ticks run stops the device the same way: nothing more is sent, ``stop()`` is called.
"""

from __future__ import annotations

import asyncio
import inspect
import threading
import time as _time
from collections.abc import Callable
from typing import Any

import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError, SimulationError
from ..signals import TimeGrid
from .base import RestResult, Trial
from .ticks import DeviceFault, Ticks, async_exchange, awaited, device_sender, parse_reading

__all__ = ["RealtimeDevice", "DeviceError", "LATE_REPEATS"]

#: How often a trial with too many late ticks is run again before the run stops.
LATE_REPEATS = 3
_SPIN = 3e-4  # sleep until this long before a tick, then spin


class DeviceError(SimulationError):
    """The device failed (raised, hung, or returned a bad reading) beyond its retries.

    Examples
    --------
    >>> err = DeviceError("trial 3: the device did not answer for 1 s", trial=3)
    >>> err.trial, isinstance(err, philc.errors.PhilcError)
    (3, True)
    """


class RealtimeDevice:
    """A device behind the :class:`~philc.plants.Plant` protocol, driven at the grid rate.

    Parameters
    ----------
    device : object
        Has ``exchange(u)`` (or ``command(u)`` and ``read()``) and ``stop()``; see the module
        docstring for the readings.
    grid : TimeGrid
        One period's grid; its step is the tick.
    n_inputs : int
        m, the channels of u and y.
    rest_point : array_like, optional
        The state x* (or, for a device that reports no state, the output y*) the waiting
        step's ball is centred on; ``device.rest_point``, else zeros.
    max_late : int, optional
        Late or missed ticks a trial may have before it is run again (1 % of the ticks by
        default).
    late_after : float, optional
        How far past its due time a tick counts as late [s] (half a step by default).
    retries : int
        Runs of a trial again after a device fault (1).
    timeout : float, optional
        A device call not returned after this long is a hang [s]; max(0.5 s, L/10) by default.
    hold : float
        For a device without state: the wait ends once every output of the last ``hold`` s
        was within b of y* (0.1 s).
    clock : callable
        The monotonic clock (:func:`time.monotonic`).

    Examples
    --------
    >>> class Echo:                         # a stand-in: reads back the command as the output
    ...     def exchange(self, u):
    ...         return u
    ...     def stop(self):
    ...         pass
    ...
    >>> grid = TimeGrid(L=0.05, dt=0.005)
    >>> device = RealtimeDevice(Echo(), grid, n_inputs=1)
    >>> trial = device.run(np.ones((grid.n_nodes, 1)))
    >>> trial.y.shape, trial.timing["ticks"] + trial.timing["missed"] == grid.n_nodes
    ((11, 1), True)
    """

    def __init__(
        self,
        device: Any,
        grid: TimeGrid,
        n_inputs: int,
        *,
        rest_point: object | None = None,
        max_late: int | None = None,
        late_after: float | None = None,
        retries: int = 1,
        timeout: float | None = None,
        hold: float = 0.1,
        clock: Callable[[], float] = _time.monotonic,
    ) -> None:
        if not isinstance(grid, TimeGrid):
            raise InvalidArgumentError(f"`grid` must be a TimeGrid; got {type(grid).__name__}")
        self._send = device_sender(device)
        self.device: Any = device  # duck-typed: exchange(u), or command(u) and read(); stop()
        self.grid = grid
        self.n_inputs = v.positive_int("n_inputs", n_inputs)
        rp = getattr(device, "rest_point", None) if rest_point is None else rest_point
        self.rest_point = None if rp is None else v.finite_array("rest_point", rp, (None,))
        ticks = grid.n_nodes
        self.max_late = (
            int(np.ceil(0.01 * ticks))
            if max_late is None
            else v.nonnegative_int("max_late", max_late)
        )
        self.late_after = (
            0.5 * grid.dt if late_after is None else v.positive("late_after", late_after)
        )
        self.retries = v.nonnegative_int("retries", retries)
        self.timeout = max(0.5, 0.1 * grid.L) if timeout is None else v.positive("timeout", timeout)
        self.hold = v.nonnegative("hold", hold)
        self._clock = clock
        self._next: float | None = None  # due time of the next tick
        self._time = 0.0
        self._trials = 0
        self._state: np.ndarray | None = None
        self._y: np.ndarray | None = None
        names = ("exchange", "command", "read", "stop")
        self._async = any(inspect.iscoroutinefunction(getattr(device, a, None)) for a in names)
        self._ball: tuple | None = None

    # -- the Plant protocol ---------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._time

    @property
    def state(self) -> np.ndarray | None:
        """The last measured state, where the device reports one."""
        return None if self._state is None else self._state.copy()

    def run(self, u: object) -> Trial:
        return self.run_guarded(u, None)

    def run_guarded(self, u: object, safety: object | None) -> Trial:
        """One period under ``u``; with a :class:`~philc.Safety`, aborted (``stop()``) at the
        first reading outside its output envelope."""
        ua = self.grid.check("u", u, self.n_inputs)
        self._trials += 1
        discarded, faults = [], 0
        while True:
            t0 = self._time
            try:
                loop = self._ticks(lambda k: ua[k], self.grid.n_nodes, None, safety)
            except DeviceFault as exc:
                faults = self._recover(exc, faults, "trial")
                continue
            if loop.late + loop.missed > self.max_late and loop.unsafe is None:
                discarded.append(loop.timing())
                if len(discarded) > LATE_REPEATS:
                    raise DeviceError(
                        f"trial {self._trials}: {loop.late} of {loop.ticks} ticks were late "
                        f"(> {self.late_after * 1e3:.3g} ms) and {loop.missed} missed, in "
                        f"{len(discarded)} attempts in a "
                        f"row (max_late = {self.max_late}); this machine cannot keep "
                        f"{1 / self.grid.dt:g} Hz: free a core, or raise dt",
                        trial=self._trials,
                    )
                self._wait_quietly()
                continue
            break
        y, x = loop.on_grid(self.grid.n_nodes, self.grid.dt)
        timing = {**loop.timing(), "repeated": len(discarded), "faults": faults}
        if discarded:
            timing["discarded_late"] = [d["late"] + d["missed"] for d in discarded]
        self._time = t0 + self.grid.L
        return Trial(t0, self.grid.t, ua, y, x, unsafe=loop.unsafe, timing=timing)

    def rest(self, b: float, max_wait: float, center: object | None = None) -> RestResult:
        """u = 0 at the grid rate until the ball (on x, or on y for a device without state)."""
        b, max_wait = v.positive("b", b), v.positive("max_wait", max_wait)
        c = self.rest_point if center is None else v.finite_array("center", center, (None,))
        self._ball = (b, max_wait, c)
        faults = 0
        while True:
            try:
                return self._rest(b, max_wait, c)
            except DeviceFault as exc:
                faults = self._recover(exc, faults, "wait")

    def reset(self, x0: object | None = None) -> None:
        raise InvalidArgumentError(
            "a real-time device cannot be reset to a state; use the repetitive scheme "
            '([scheduler] kind = "repetitive"), which waits for the rest point instead'
        )

    def restore(self, x: object | None, time: float, trials: int = 0) -> None:
        """Continue a stored run: the device is where it is; philc takes the clock."""
        self._time = v.nonnegative("time", time)
        self._trials = int(trials)

    def close(self) -> None:
        """Close the device (its ``close()``, if it has one)."""
        close = getattr(self.device, "close", None)
        if callable(close):
            close()

    # -- the loop -------------------------------------------------------------------------
    def _ticks(
        self,
        command: Callable[[int], np.ndarray],
        n: int | None,
        done: Callable[[Ticks, np.ndarray, object], bool] | None,
        safety: object | None,
        limit: int | None = None,
    ) -> Ticks:
        """Run ticks (``n``, or until ``done`` or ``limit``) in a worker thread watched for hangs."""
        loop = Ticks()
        box: dict = {}
        progress = [self._clock()]
        cancel = threading.Event()

        def work() -> None:
            aloop = asyncio.new_event_loop() if self._async else None  # this thread's own
            send = (
                self._send
                if aloop is None
                else (lambda u: aloop.run_until_complete(async_exchange(self.device, u)))
            )
            try:
                self._tick_loop(loop, command, n, done, safety, limit, progress, cancel, send)
            except BaseException as exc:  # noqa: BLE001 - handed to the watching thread
                box["error"] = exc
            finally:
                if aloop is not None:
                    aloop.close()

        worker = threading.Thread(target=work, name="philc-device", daemon=True)
        worker.start()
        try:
            self._watch(worker, loop, progress, cancel)
        except BaseException as exc:  # Ctrl-C, SIGTERM, a hang: nothing more is sent, stop()
            cancel.set()
            self._safe_stop()
            worker.join(0.0 if isinstance(exc, DeviceError) else self.timeout)
            if not worker.is_alive():  # a command in flight at the stop may have landed after it
                self._safe_stop()
            raise
        if "error" in box:
            err = box["error"]
            if isinstance(err, DeviceFault):
                raise err
            raise DeviceFault(f"{type(err).__name__}: {err}", loop.k) from err
        return loop

    def _watch(self, worker: threading.Thread, loop: Ticks, progress: list, cancel) -> None:  # noqa: ANN001
        """Wait for the tick thread; a device call pending for ``timeout`` s is a hang."""
        while worker.is_alive():
            worker.join(0.05)
            if worker.is_alive() and self._clock() - progress[0] > self.timeout:
                raise DeviceError(
                    f"trial {self._trials}: the device did not answer for {self.timeout:g} s "
                    f"(sample {loop.k}); stop() was called and the run stops here "
                    f"([device] timeout)",
                    trial=self._trials,
                )

    def _tick_loop(self, loop, command, n, done, safety, limit, progress, cancel, send) -> None:  # noqa: ANN001
        clock, dt = self._clock, self.grid.dt
        start = self._next if self._next is not None and self._next >= clock() - dt else clock()
        k = 0
        while (n is None or k < n) and (limit is None or k < limit) and not cancel.is_set():
            due = start + k * dt
            now = clock()
            if now > due + dt and (n is None or k < n - 1):  # a whole step behind: skip it
                loop.missed += 1
                k += 1
                continue
            if due - now > _SPIN:
                _time.sleep(due - now - _SPIN)
            while clock() < due:
                pass
            if cancel.is_set():
                return
            sent = clock()
            loop.k = k
            out = send(np.array(command(k), dtype=float))
            stamp = clock()
            if cancel.is_set():
                return
            progress[0] = stamp
            t, y, x = parse_reading(out, k, stamp, self.n_inputs)
            lag = sent - due
            loop.jitter.append(lag)
            loop.late += lag > self.late_after
            loop.ticks += 1
            loop.t.append(t - start)
            loop.y.append(y)
            loop.x.append(x)
            if safety is not None:
                at = safety.first_violation(y[None])
                if at is not None:
                    self._safe_stop()
                    loop.unsafe = safety.describe(y[None], at, self.grid, sample=k)
                    loop.unsafe += "; stop() was called"
                    k += 1
                    break
            k += 1
            if done is not None and done(loop, y, x):
                break
        self._next = start + k * dt
        self._y = loop.y[-1] if loop.y else self._y
        if loop.x and loop.x[-1] is not None:
            self._state = loop.x[-1]

    def _rest(self, b: float, max_wait: float, c: np.ndarray | None) -> RestResult:
        dt = self.grid.dt
        hold = max(1, int(round(self.hold / dt)))
        dist = self._distance(self._state, self._y, c)
        if dist <= b and self._state is not None:
            return RestResult(0.0, True, self.state, dist, None)
        steps = max(1, int(round(max_wait / dt)))
        inside = [0]
        last = [dist]
        m = self.n_inputs

        def done(loop: Ticks, y: np.ndarray, x: object) -> bool:
            last[0] = self._distance(x, y, c)
            inside[0] = inside[0] + 1 if last[0] <= b else 0
            return inside[0] >= (1 if x is not None else hold)

        loop = self._ticks(lambda k: np.zeros(m), None, done, None, limit=steps)
        waited = (loop.ticks + loop.missed) * dt  # the clock's time: a skipped tick passed too
        self._time += waited
        ys = np.asarray(loop.y) if loop.y else None
        return RestResult(waited, last[0] <= b, self.state, last[0], ys, loop.timing())

    def _distance(self, x: object, y: object, c: np.ndarray | None) -> float:
        if x is not None:
            x = np.asarray(x)
            ref = np.zeros_like(x) if c is None or c.shape != x.shape else c
            return float(np.linalg.norm(x - ref))
        if y is None:
            return float("inf")
        y = np.asarray(y)
        ref = np.zeros_like(y) if c is None else c[: y.size]
        return float(np.linalg.norm(y - ref))

    # -- faults ---------------------------------------------------------------------------
    def _safe_stop(self) -> None:
        try:
            out = self.device.stop()
            if inspect.isawaitable(out):  # an asyncio device: run it here, on a loop of its own
                asyncio.run(awaited(out))
        except Exception:  # noqa: BLE001 - the stop is best effort; the fault is reported
            pass

    def _recover(self, exc: DeviceFault, faults: int, where: str) -> int:
        """After a fault: stop, and either give up (retries spent) or wait and go on."""
        self._safe_stop()
        what = (
            f"device fault in trial {self._trials}"
            + ("" if where == "trial" else ", in the wait after it")
            + f" at sample {exc.sample} (t = {exc.sample * self.grid.dt:.6g} s): {exc}"
        )
        if faults >= self.retries:
            raise DeviceError(
                f"{what}; stop() was called and the run stops after {faults + 1} "
                f"attempt{'s' if faults else ''} ([device] retries = {self.retries})",
                trial=self._trials,
            ) from None
        import warnings

        from ..errors import PhilcWarning

        warnings.warn(f"{what}; stop() called, retrying after a wait", PhilcWarning, stacklevel=4)
        self._next = None
        if where == "trial":
            try:
                self._wait_quietly()
            except DeviceFault as again:
                self._safe_stop()
                raise DeviceError(
                    f"{what}; stop() was called, and the wait before the retry failed too (at "
                    f"sample {again.sample}: {again}): the run stops",
                    trial=self._trials,
                ) from None
        return faults + 1

    def _wait_quietly(self) -> None:
        """The wait before a trial is run again (not a period's wait): the scheduler's ball
        when it has been seen, else u = 0 for one period."""
        b, max_wait, c = self._ball or (None, self.grid.L, self.rest_point)
        if b is None:
            m = self.n_inputs
            loop = self._ticks(lambda k: np.zeros(m), self.grid.n_nodes, None, None)
            self._time += (loop.ticks + loop.missed) * self.grid.dt
        else:
            self._rest(b, max_wait, c)

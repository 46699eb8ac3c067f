r"""The safety envelope of a rig: what may be sent, how fast it may change, where the arm may go.

Three guards, each optional, per channel c:

* **Input limits and rate** (:meth:`Safety.limit_input`), applied to every requested input
  *before* it is sent: :math:`|u_c| \le u_{max,c}` (a clip), then a slew-rate limiter
  :math:`|u_c(t_{k+1}) - u_c(t_k)| \le \dot u_{max,c}\,\Delta t` run forward through the period.
  The request is **clipped, not refused**: a refused trial would stop the run at the first
  overshoot, while a clipped one is still a safe experiment; the samples changed are counted on
  the trial (``Trial.clipped``) and reported. A clipped trial's measured gradient is
  that of the clipped input, so the learning law's own ``bounds`` (a projection the law knows
  about) are the way to keep the input inside limits *by design*; this guard is the last line
  behind the law (an overshooting step, a bug, a user's own law).
* **A trust region on learning** (``step``): each update changes the nominal input by at most
  :math:`\|\Delta\bar u\|_\infty \le` ``step``; the laws scale their step to it
  (:meth:`philc.laws.Law.with_step_limit`).
* **An output envelope** :math:`y_{lower} \le y \le y_{upper}` (:meth:`Safety.first_violation`):
  a device aborts the trial at the first sample outside it (and calls its ``stop()``); a
  simulated trial is run to the end and flagged. The trial is recorded with kind ``"unsafe"``
  and the law treats it as a failed step (:meth:`philc.laws.Law.unsafe`): it goes back to the
  last input that was safe and halves its trust region, so no step after an unsafe trial is
  larger than the one that led to it.

:class:`SafePlant` puts the first and the last guard in front of any plant.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from . import _validate as v
from .errors import InvalidArgumentError
from .plants.base import Plant, PlantWrapper, Trial
from .signals import TimeGrid

__all__ = ["Safety", "SafePlant", "UnsafeTrialError"]


class UnsafeTrialError(InvalidArgumentError):
    """A trial left the envelope and the law has no safe input to go back to.

    Examples
    --------
    >>> issubclass(UnsafeTrialError, philc.errors.PhilcError)
    True
    """


def _per_channel(name: str, value: object, m: int | None) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or (m is not None and arr.size not in (1, m)):
        raise InvalidArgumentError(
            f"`{name}` must be a number or one value per channel ({m}); got {value!r}"
        )
    if np.any(np.isnan(arr)):
        raise InvalidArgumentError(f"`{name}` must not be NaN; got {value!r}")
    return arr


@dataclass(frozen=True)
class Safety:
    r"""The envelope of a rig (every field optional; see the module docstring).

    Parameters
    ----------
    u_max : float or array_like (m,), optional
        :math:`|u_c| \le u_{max,c}` for every sample sent (> 0).
    u_rate : float or array_like (m,), optional
        :math:`|du_c/dt| \le` ``u_rate`` [input units / s] between grid nodes (> 0).
    step : float, optional
        Trust region of the learning updates, :math:`\|\Delta\bar u\|_\infty \le` ``step``.
    y_lower, y_upper : float or array_like (m,), optional
        The output envelope (±inf for an open side).

    Examples
    --------
    >>> safety = Safety(u_max=[1.0, 0.5], y_lower=[-1.0, -1.0], y_upper=[1.0, 1.0])
    >>> safety.u_max
    array([1. , 0.5])
    """

    u_max: np.ndarray | None = None
    u_rate: np.ndarray | None = None
    step: float | None = None
    y_lower: np.ndarray | None = None
    y_upper: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("u_max", "u_rate"):
            arr = _per_channel(name, getattr(self, name), None)
            if arr is not None and np.any(arr <= 0):
                raise InvalidArgumentError(f"`{name}` must be > 0; got {arr.tolist()}")
            object.__setattr__(self, name, arr)
        if self.step is not None:
            object.__setattr__(self, "step", v.positive("step", self.step))
        lo = _per_channel("y_lower", self.y_lower, None)
        hi = _per_channel("y_upper", self.y_upper, None)
        if lo is not None and hi is not None and lo.size == hi.size and np.any(lo >= hi):
            raise InvalidArgumentError(
                f"`y_lower` must be below `y_upper`; got {lo.tolist()} and {hi.tolist()}"
            )
        object.__setattr__(self, "y_lower", lo)
        object.__setattr__(self, "y_upper", hi)

    @property
    def guards_input(self) -> bool:
        return self.u_max is not None or self.u_rate is not None

    @property
    def guards_output(self) -> bool:
        return self.y_lower is not None or self.y_upper is not None

    def check_channels(self, m: int) -> None:
        """Refuse per-channel values that do not have m entries."""
        for name in ("u_max", "u_rate", "y_lower", "y_upper"):
            arr = getattr(self, name)
            if arr is not None and arr.size not in (1, m):
                raise InvalidArgumentError(
                    f"`{name}` must be a number or one value per channel ({m}); "
                    f"got {arr.size} values"
                )

    def limit_input(self, grid: TimeGrid, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The input that may be sent, and the samples changed per channel.

        Returns
        -------
        sent : ndarray (N + 1, m)
            ``u`` clipped to ``u_max``, then rate-limited forward in time.
        changed : ndarray (m,) of int
            Samples of each channel that differ from ``u``.
        """
        u = np.asarray(u, dtype=float)
        sent = u if self.u_max is None else np.clip(u, -self.u_max, self.u_max)
        if self.u_rate is not None:
            du = np.broadcast_to(self.u_rate * grid.dt, (u.shape[1],))
            if np.any(np.abs(np.diff(sent, axis=0)) > du):
                sent = sent.copy()
                for k in range(1, sent.shape[0]):
                    np.clip(sent[k], sent[k - 1] - du, sent[k - 1] + du, out=sent[k])
        return sent, np.count_nonzero(sent != u, axis=0)

    def first_violation(self, y: np.ndarray) -> tuple[int, int] | None:
        """(sample, channel) of the first output outside the envelope, or None."""
        if not self.guards_output:
            return None
        y = np.asarray(y)
        bad = np.zeros(y.shape, dtype=bool)
        if self.y_lower is not None:
            bad |= y < self.y_lower
        if self.y_upper is not None:
            bad |= y > self.y_upper
        bad |= ~np.isfinite(y)
        rows = np.flatnonzero(bad.any(axis=1))
        if not rows.size:
            return None
        k = int(rows[0])
        return k, int(np.flatnonzero(bad[k])[0])

    def describe(
        self, y: np.ndarray, at: tuple[int, int], grid: TimeGrid, sample: int | None = None
    ) -> str:
        """A message for the violation ``at`` = (row, channel) of ``y`` (the row is the
        period's sample unless ``sample`` says otherwise)."""
        row, c = at
        k = row if sample is None else sample
        lo = -np.inf if self.y_lower is None else np.broadcast_to(self.y_lower, (y.shape[1],))[c]
        hi = np.inf if self.y_upper is None else np.broadcast_to(self.y_upper, (y.shape[1],))[c]
        return (
            f"output channel {c} left the envelope [{lo:.6g}, {hi:.6g}] at sample {k} "
            f"(t = {k * grid.dt:.6g} s): y = {y[row, c]:.6g}"
        )


class SafePlant(PlantWrapper):
    """A plant behind a :class:`Safety` envelope: inputs limited before they are sent, outputs
    checked (a plant with ``run_guarded(u, safety)``, a device, aborts at the violation).

    Parameters
    ----------
    plant : Plant
    safety : Safety

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.01)
    >>> plant = SafePlant(SimulatedPlant(mass_spring_damper(), grid), Safety(u_max=[0.5]))
    >>> trial = plant.run(np.ones((grid.n_nodes, 1)))
    >>> float(np.max(trial.u))                    # the command was limited to 0.5
    0.5
    """

    def __init__(self, plant: Plant, safety: Safety) -> None:
        super().__init__(plant)
        if not isinstance(safety, Safety):
            raise InvalidArgumentError(f"`safety` must be a philc.Safety; got {safety!r}")
        safety.check_channels(plant.n_inputs)
        self.safety = safety

    def run(self, u: np.ndarray) -> Trial:
        sent, changed = self.safety.limit_input(self.grid, u)
        # only a plant that aborts itself (a device), not a wrapper that forwards attributes
        if hasattr(type(self.plant), "run_guarded") and self.safety.guards_output:
            trial = self.plant.run_guarded(sent, self.safety)  # type: ignore[attr-defined]
        else:
            trial = self.plant.run(sent)
        unsafe = trial.unsafe
        if unsafe is None:
            at = self.safety.first_violation(trial.y)
            unsafe = None if at is None else self.safety.describe(trial.y, at, self.grid)
        clipped = changed.astype(np.int64) if self.safety.guards_input else trial.clipped
        return replace(trial, clipped=clipped, unsafe=unsafe)

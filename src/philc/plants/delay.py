r"""Input delay on any plant: the actuator applies the command ``delay`` seconds late."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError
from .base import Plant, PlantWrapper, Trial

__all__ = ["DelayedPlant", "delay_signal"]


def delay_signal(t: np.ndarray, u: np.ndarray, delay: float) -> np.ndarray:
    r"""The signal :math:`u_d(t) = u(t - d)` on the nodes ``t``, zero for :math:`t < d`.

    ``t`` is a uniform grid. A delay of a whole number of steps moves the samples exactly; any
    other delay interpolates linearly between nodes (as the simulated plants read ``u``).
    """
    steps = delay / (t[1] - t[0])
    k = round(steps)
    if abs(steps - k) <= 1e-9 * max(1.0, steps):  # whole steps: move the samples exactly
        out = np.zeros_like(u, dtype=float)
        out[k:] = u[: len(u) - k]
        return out
    s = t - delay
    out = np.empty_like(u, dtype=float)
    for j in range(u.shape[1]):
        out[:, j] = np.interp(s, t, u[:, j], left=0.0)
    return out


class DelayedPlant(PlantWrapper):
    r"""Wrap ``plant`` so that its actuators apply the command late by ``delay`` seconds.

    The wrapped plant receives :math:`u_d(t) = u(t - d)` (:func:`delay_signal`): zero for
    :math:`t < d` (the input during the wait before the period is zero) and the command's last
    :math:`d` seconds never (the wait after the period sets the input to zero). The trial keeps
    the *commanded* input in ``trial.u``, as a controller that knows what it sent but not when it
    arrived; the cost is evaluated on that command.

    Parameters
    ----------
    plant : Plant
    delay : float
        :math:`d \ge 0` [s], less than the period.

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.01)
    >>> u = np.ones((grid.n_nodes, 1))
    >>> late = DelayedPlant(SimulatedPlant(mass_spring_damper(), grid), delay=0.05).run(u).y
    >>> float(np.max(np.abs(late[:5])))           # t < 0.05 s: the command has not arrived
    0.0
    >>> float(late[-1, 0]) > 0
    True
    """

    def __init__(self, plant: Plant, delay: float) -> None:
        super().__init__(plant)
        self.delay = v.nonnegative("delay", delay)
        if self.delay >= self.grid.t[-1]:
            raise InvalidArgumentError(
                f"`delay` must be shorter than the trial ({self.grid.t[-1]:g} s); got {delay!r} s"
            )

    def run(self, u: np.ndarray) -> Trial:
        command = np.asarray(u, dtype=float)
        trial = self.plant.run(delay_signal(self.grid.t, command, self.delay))
        return replace(trial, u=command)

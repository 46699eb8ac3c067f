r"""The :class:`Plant` protocol: what a learning scheduler needs from a plant.

A plant runs one period of length L on its time grid from wherever its state is, rests with
u = 0 until :math:`\|x - x_*\| \le b` (7), and can be reset. A simulated model, a MuJoCo model and
a user's hardware are all plants; the learning code never knows which.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..signals import TimeGrid

__all__ = ["Plant", "Trial", "RestResult", "PlantWrapper"]


@dataclass(frozen=True)
class Trial:
    """One period measured on a plant.

    Attributes
    ----------
    t0 : float
        Absolute start time of the period, t0(i).
    t : ndarray (N + 1,)
        Node times relative to t0.
    u : ndarray (N + 1, m)
        The input applied.
    y : ndarray (N + 1, m)
        The measured output.
    x : ndarray (N + 1, n) or None
        The state, where observable.
    saturated : ndarray (m,) of int or None
        Samples (physics steps) at which each input channel hit its actuator limit, where the
        plant has limits.
    y_true : ndarray (N + 1, m) or None
        The output without measurement noise, where the plant knows it (a simulated plant
        with simulated noise); never shown to a law.
    noise_std : ndarray (m,) or None
        The measurement noise estimated so far (:mod:`philc.noise_level`), set by
        :func:`philc.step` on the trial it hands to the law; None where nothing is known.
    clipped : ndarray (m,) of int or None
        Samples of each channel that the safety envelope changed before sending
        (:class:`philc.SafePlant`); None without input guards.
    unsafe : str or None
        Why the trial left the output envelope (aborted there on a device), or None.
    timing : dict or None
        A real-time device's timing of the trial (late ticks, largest jitter, missed samples,
        :class:`philc.RealtimeDevice`).

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.01)
    >>> trial = SimulatedPlant(mass_spring_damper(), grid).run(np.ones((grid.n_nodes, 1)))
    >>> trial.t0, trial.u.shape, trial.y.shape, trial.x.shape
    (0.0, (101, 1), (101, 1), (101, 2))
    """

    t0: float
    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    x: np.ndarray | None = None
    saturated: np.ndarray | None = None
    y_true: np.ndarray | None = None
    noise_std: np.ndarray | None = None
    clipped: np.ndarray | None = None
    unsafe: str | None = None
    timing: dict | None = None

    @property
    def x_end(self) -> np.ndarray | None:
        """The state at the end of the period, where observable."""
        return None if self.x is None else self.x[-1]


@dataclass(frozen=True)
class RestResult:
    r"""The waiting step (b) of the repetitive scheme.

    Attributes
    ----------
    delta_t : float
        :math:`\Delta t = \tau - t_L`, the excess time until the ball was reached (or the
        maximum wait, if it was not).
    reached : bool
        Whether :math:`\|x(\tau) - x_*\| \le b` was reached within the maximum wait.
    x : ndarray or None
        The state at :math:`\tau`, where observable.
    distance : float
        :math:`\|x(\tau) - x_*\|` at the end of the wait (nan where not observable).
    y : ndarray (K, m) or None
        The measured output at the K nodes of the wait, where the plant reports it (the
        noise estimate of :mod:`philc.noise_level` prefers these samples).
    timing : dict or None
        A real-time device's timing of the wait (as :attr:`Trial.timing`).

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.01)
    >>> plant = SimulatedPlant(mass_spring_damper(1.0, 4.0, 3.0), grid)
    >>> _ = plant.run(np.ones((grid.n_nodes, 1)))
    >>> rest = plant.rest(b=0.01, max_wait=20.0)
    >>> rest.reached, rest.distance <= 0.01, round(rest.delta_t, 2)
    (True, True, 2.27)
    """

    delta_t: float
    reached: bool
    x: np.ndarray | None
    distance: float
    y: np.ndarray | None = None
    timing: dict | None = None


@runtime_checkable
class Plant(Protocol):
    """A plant that runs periods, rests, resets, and reports and restores its state.

    Everything the drivers (:func:`philc.step`, the schedulers, resume) use is declared here.

    Attributes
    ----------
    grid : TimeGrid
        The time grid of one period.
    n_inputs : int
        Number of input (and output) channels m.

    Examples
    --------
    >>> plant = SimulatedPlant(mass_spring_damper(), TimeGrid(L=1.0, dt=0.01))
    >>> isinstance(plant, Plant)
    True
    """

    grid: TimeGrid
    n_inputs: int

    @property
    def time(self) -> float:
        """The plant's current absolute time."""
        ...

    @property
    def state(self) -> np.ndarray | None:
        """The current state x (a copy), or None where it is not observable."""
        ...

    def run(self, u: np.ndarray) -> Trial:
        """Apply ``u`` (N + 1, m) for one period from the current state; return the trial."""
        ...

    def rest(self, b: float, max_wait: float, center: np.ndarray | None = None) -> RestResult:
        """Apply u = 0 until :math:`\\|x - x_*\\| \\le b` (``center`` :math:`x_*`; the plant's
        rest point when None), at most ``max_wait`` s."""
        ...

    def reset(self, x0: np.ndarray | None = None) -> None:
        """Put the plant back to ``x0`` (its initial state when None) at time 0."""
        ...

    def restore(self, x: np.ndarray | None, time: float, trials: int = 0) -> None:
        """Continue a stored run: state ``x`` at absolute ``time`` after ``trials`` trials."""
        ...


class PlantWrapper:
    """Base of plants that change one aspect of another plant (noise, delay): everything not
    overridden is the wrapped plant's, attributes included."""

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        self.grid = plant.grid
        self.n_inputs = plant.n_inputs

    @property
    def time(self) -> float:
        return self.plant.time

    @property
    def state(self) -> np.ndarray | None:
        return getattr(self.plant, "state", None)

    def run(self, u: np.ndarray) -> Trial:
        return self.plant.run(u)

    def rest(self, b: float, max_wait: float, center: np.ndarray | None = None) -> RestResult:
        return self.plant.rest(b, max_wait, center)

    def reset(self, x0: np.ndarray | None = None) -> None:
        self.plant.reset(x0)

    def restore(self, x: np.ndarray | None, time: float, trials: int = 0) -> None:
        self.plant.restore(x, time, trials)

    def __getattr__(self, name: str):  # noqa: ANN204 - everything else is the wrapped plant's
        if name == "plant":
            raise AttributeError(name)
        return getattr(self.plant, name)

"""A plant simulated from a :class:`~philc.systems.PortHamiltonianSystem`."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError
from ..signals import TimeGrid
from ..simulation import simulate
from ..systems.porthamiltonian import PortHamiltonianSystem
from .base import RestResult, Trial

__all__ = ["SimulatedPlant"]


class SimulatedPlant:
    r"""A simulated plant: RK4 on the grid (:func:`philc.simulate`), state carried across calls.

    Parameters
    ----------
    system : PortHamiltonianSystem
    grid : TimeGrid
        The grid of one period; the waiting step uses the same step dt, so
        :math:`\Delta t` has a resolution of dt.
    x0 : array_like (n,), optional
        Initial state (zero by default). Step 0 of the repetitive scheme asks for a
        stationary state.
    rest_point : array_like (n,), optional
        The centre :math:`x_*` of the ball in (7); ``x0`` by default.
    state_norm : callable, optional
        ``state_norm(x) -> float`` measuring :math:`\|x - x_*\|`; Euclidean by default.

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.01)
    >>> plant = SimulatedPlant(mass_spring_damper(), grid)
    >>> y = plant.run(np.ones((grid.n_nodes, 1))).y
    >>> y.shape, plant.time
    ((101, 1), 1.0)
    """

    def __init__(
        self,
        system: PortHamiltonianSystem,
        grid: TimeGrid,
        x0: object | None = None,
        rest_point: object | None = None,
        state_norm: Callable[[np.ndarray], float] | None = None,
    ) -> None:
        if not isinstance(system, PortHamiltonianSystem):
            raise InvalidArgumentError(
                f"`system` must be a PortHamiltonianSystem; got {type(system).__name__}"
            )
        if not isinstance(grid, TimeGrid):
            raise InvalidArgumentError(f"`grid` must be a TimeGrid; got {type(grid).__name__}")
        n = system.n_states
        self.system = system
        self.grid = grid
        self.n_inputs = system.n_inputs
        self.x0 = np.zeros(n) if x0 is None else v.finite_array("x0", x0, (n,))
        self.rest_point = (
            self.x0.copy() if rest_point is None else v.finite_array("rest_point", rest_point, (n,))
        )
        if state_norm is not None and not callable(state_norm):
            raise InvalidArgumentError("`state_norm` must be a callable x -> float")
        self._norm = state_norm
        # The wait is simulated one period-length chunk at a time: the same compiled rollout
        # as the trials, so waiting costs no extra compilation.
        self._rest_grid = grid
        self._rest_u = np.zeros((grid.n_nodes, self.n_inputs))
        self.reset()

    @property
    def time(self) -> float:
        """Current absolute time."""
        return self._time

    @property
    def state(self) -> np.ndarray:
        """Current state (a copy)."""
        return self._x.copy()

    def distance(self, x: np.ndarray, center: np.ndarray | None = None) -> float:
        """:math:`\\|x - x_*\\|` in the plant's norm."""
        return float(self._distances(np.asarray(x)[None, :], center)[0])

    def _distances(self, xs: np.ndarray, center: np.ndarray | None = None) -> np.ndarray:
        dx = xs - (self.rest_point if center is None else center)
        if self._norm is None:
            return np.linalg.norm(dx, axis=1)
        return np.array([float(self._norm(row)) for row in dx])

    def reset(self, x0: object | None = None) -> None:
        """Back to ``x0`` (the initial state when None) at time 0."""
        if x0 is not None:
            self.x0 = v.finite_array("x0", x0, (self.system.n_states,))
        self._x = self.x0.copy()
        self._time = 0.0

    def restore(self, x: object, time: float, trials: int = 0) -> None:
        """Put the plant in state ``x`` at absolute time ``time`` (to resume a stored run)."""
        self._x = v.finite_array("x", x, (self.system.n_states,)).copy()
        self._time = v.nonnegative("time", time)

    def run(self, u: object) -> Trial:
        """One period under ``u`` from the current state."""
        traj = simulate(self.system, self.grid, u, self._x)
        trial = Trial(self._time, traj.t, traj.u, traj.y, traj.x)
        self._x = traj.x[-1].copy()
        self._time += self.grid.L
        return trial

    def rest(self, b: float, max_wait: float, center: object | None = None) -> RestResult:
        r"""Apply u = 0 until :math:`\|x - x_*\| \le b` at a node, or ``max_wait`` seconds.

        ``center`` is :math:`x_*` (the plant's ``rest_point`` when None).
        """
        b = v.positive("b", b)
        c = (
            self.rest_point
            if center is None
            else v.finite_array("center", center, (self.system.n_states,))
        )
        max_wait = v.positive("max_wait", max_wait)
        dt = self.grid.dt
        max_steps = max(1, int(round(max_wait / dt)))
        d = self.distance(self._x, c)
        steps = 0
        outputs = []
        while d > b and steps < max_steps:
            traj = simulate(self.system, self._rest_grid, self._rest_u, self._x)
            dist = self._distances(traj.x[1:], c)[: max_steps - steps]
            inside = np.flatnonzero(dist <= b)
            k = int(inside[0]) + 1 if inside.size else dist.size
            self._x = traj.x[k].copy()
            outputs.append(traj.y[1 : k + 1])
            steps += k
            d = float(dist[k - 1])
        waited = steps * dt
        self._time += waited
        y = np.concatenate(outputs) if outputs else None
        return RestResult(waited, d <= b, self._x.copy(), d, y)

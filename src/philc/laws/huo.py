r"""The model-free gradient ILC of Huo et al., as in IterativeLearningControl2.jl (``ModelFreeILC``).

Three trials per update: the current input :math:`u` (nominal), its time average
:math:`\hat u` (a constant signal), and :math:`\hat u + \alpha\,\mathcal{R}\,\Gamma_y(u, y)`. The
gradient is estimated from the linearisation at :math:`\hat u` instead of at u,

.. math:: u \leftarrow u - \beta\Big(\Gamma_u + \mathcal{R}\,\frac{y_3 - y_2}{\alpha}\Big),

which for tracking (:math:`\Gamma_y = y - y_d`) is the published update
:math:`a \leftarrow a - \tfrac\beta\alpha\,\mathcal{R}(G(\hat a + \alpha\tilde e) - G(\hat a))`. The
paper's law differs in linearising at u itself, so it needs two trials, not three.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..params import Param, number
from ..signals import TimeGrid, reverse
from . import keys
from .base import GainSchedule, Law, LawState, Outcome, Request, as_gain

__all__ = ["HuoModelFreeLaw"]


class HuoModelFreeLaw(Law):
    """Huo et al.'s model-free gradient ILC (nominal, mean and probe trials).

    Parameters
    ----------
    cost, grid
        As for every law.
    gain : float, array_like (m,), callable or GainSchedule
        The step size :math:`\\beta \\ge 0`.
    alpha : float
        The perturbation size :math:`\\alpha > 0`.

    Examples
    --------
    >>> grid = philc.TimeGrid(L=2.0, dt=0.01)
    >>> cost = philc.Cost(philc.Tracking(0.25 * np.sin(np.pi * grid.t / 2.0)[:, None] ** 2))
    >>> plant = philc.SimulatedPlant(philc.mass_spring_damper(1.0, 4.0, 3.0), grid)
    >>> law = HuoModelFreeLaw(cost, grid, gain=20.0)
    >>> history = philc.run_repetitive(plant, law, cost, 30, b=0.01)
    >>> f"{history.nominal_costs[0]:.3g} -> {history.final_cost:.3g}"
    '0.0234 -> 0.00046'
    """

    trials_per_update = 3
    config_kind = "huo"
    config_params = {
        "gain": keys.gain_key(120.0, "step size β ≥ 0"),
        "gain_decay": keys.DECAY,
        "alpha": Param(1.0, "perturbation size α > 0", number(positive=True), "float"),
        "bounds": keys.BOUNDS,
    }

    @classmethod
    def from_config(cls, params: dict, context: Any) -> HuoModelFreeLaw:
        return cls(
            context.cost,
            context.grid,
            keys.schedule(params),
            params["alpha"],
            bounds=keys.box(params),
        )

    def __init__(
        self,
        cost: Cost,
        grid: TimeGrid,
        gain: object | GainSchedule,
        alpha: float = 1.0,
        *,
        bounds: tuple | None = None,
    ) -> None:
        super().__init__(cost, grid, bounds=bounds)
        self.gain = as_gain(gain)
        self.alpha = v.positive("alpha", alpha)

    def initial_data(self, u0: np.ndarray) -> dict:
        return {"y_nominal": None, "y_mean": None}

    def _mean(self, u: np.ndarray) -> np.ndarray:
        w = self.grid.weights[:, None]
        return np.broadcast_to((w * u).sum(axis=0) / self.grid.L, u.shape).copy()

    def request(self, state: LawState) -> Request:
        """Stages "nominal" (u), "mean" (its time average) and "probe" (mean + alpha R Gamma_y)."""
        if state.stage == "nominal":
            return Request(state.u.copy(), "nominal")
        if state.stage == "mean":
            return Request(self._mean(state.u), "probe")
        gy = self.cost.grad_y(self.grid, state.u, state["y_nominal"])
        return Request(self._mean(state.u) + self.alpha * reverse(gy), "probe")

    def update(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        y = self.measured(state, trial)
        if state.stage == "nominal":
            return self.advance(state, Outcome("nominal"), stage="mean", data={"y_nominal": y})
        if state.stage == "mean":
            return self.advance(state, Outcome("probe"), stage="probe", data={"y_mean": y})
        u, y1 = state.u, state["y_nominal"]
        grad = self.cost.grad_u(self.grid, u, y1) + reverse(y - state["y_mean"]) / self.alpha
        k = self.gain(state.iteration, u.shape[1])
        return self.advance(
            state,
            Outcome("probe", updated=True),
            u=self.project(u - k * grad),
            iteration=state.iteration + 1,
            stage="nominal",
            data={"y_nominal": None, "y_mean": None},
        )

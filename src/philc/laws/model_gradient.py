r"""Model-based gradient ILC: law (6) with the adjoint computed from a model.

.. math:: u^{(k+1)} = u^{(k)} - K(k)\,\big(\Gamma_u + (d\Sigma_{\text{model}}(u^{(k)}))^*\,\Gamma_y\big),

with :math:`\Gamma_y` from the *measured* output and the adjoint of the model's linearisation
(:func:`philc.symmetry.model_adjoint`) along the current input, from the trial's measured
initial state where the plant reports it. One trial per update. The model is an argument of its
own, so it can differ from the plant (model mismatch).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, cast

import numpy as np

from ..costs import Cost
from ..signals import TimeGrid
from . import keys
from .base import GainSchedule, Law, LawState, Outcome, Request, as_gain

if TYPE_CHECKING:  # JAX loads when a law is built, not when its kind is validated
    from ..systems.porthamiltonian import PortHamiltonianSystem

__all__ = ["ModelGradientLaw"]


class ModelGradientLaw(Law):
    """Law (6) with the adjoint computed from a model (JAX VJP); one trial per update.

    Parameters
    ----------
    cost, grid
        As for every law.
    model : PortHamiltonianSystem or MujocoModel
        The model whose linearisation gives the adjoint (it need not be the plant); for an
        MJCF the trapezoid adjoint :math:`W^{-1}G^\top W` of MuJoCo's step Jacobians.
    gain : float, array_like (m,), callable or GainSchedule
    x0 : array_like (n,), optional
        The model's initial state when the trial does not report one (zeros by default).

    Examples
    --------
    >>> grid = philc.TimeGrid(L=2.0, dt=0.01)
    >>> cost = philc.Cost(philc.Tracking(0.25 * np.sin(np.pi * grid.t / 2.0)[:, None] ** 2))
    >>> plant = philc.SimulatedPlant(philc.mass_spring_damper(1.0, 4.0, 3.0), grid)
    >>> model = philc.mass_spring_damper(1.0, 4.4, 3.0)   # the adjoint from a model 10 % off
    >>> law = ModelGradientLaw(cost, grid, model, gain=20.0)
    >>> history = philc.run_repetitive(plant, law, cost, 30, b=0.01)
    >>> f"{history.nominal_costs[0]:.3g} -> {history.final_cost:.3g}"
    '0.0234 -> 1.6e-05'
    """

    trials_per_update = 1
    config_kind = "model-gradient"
    config_params = {
        "gain": keys.gain_key(120.0),
        "gain_decay": keys.DECAY,
        "model": keys.MODEL,
        "bounds": keys.BOUNDS,
    }

    @classmethod
    def from_config(cls, params: dict, context: Any) -> ModelGradientLaw:
        return cls(
            context.cost,
            context.grid,
            context.model,
            keys.schedule(params),
            context.x0,
            bounds=keys.box(params),
        )

    def __init__(
        self,
        cost: Cost,
        grid: TimeGrid,
        model: object,
        gain: object | GainSchedule,
        x0: object | None = None,
        *,
        bounds: tuple | None = None,
    ) -> None:
        super().__init__(cost, grid, bounds=bounds)
        from .models import law_model

        self.law_model = law_model(model, x0)
        self.model, self.x0 = self.law_model.model, self.law_model.x0
        self.gain = as_gain(gain)

    def initial_data(self, u0: np.ndarray) -> dict:
        self.law_model.check_channels(u0)
        return {}

    def request(self, state: LawState) -> Request:
        return Request(state.u.copy(), "nominal")

    def gradient(self, state: LawState, trial: object) -> np.ndarray:
        """The model-based gradient at the current input, from a measured nominal trial."""
        y = self.measured(state, trial)
        x0 = self.law_model.start(trial)
        u = state.u
        gy = self.cost.grad_y(self.grid, u, y)
        if self.law_model.is_mujoco:  # W⁻¹ Gᵀ W Γ_y from MuJoCo's step Jacobians
            W = self.grid.weights[:, None]
            adjoint = self.law_model.jacobians(self.grid, u, x0).vjp(W * gy) / W
        else:
            from ..symmetry import model_adjoint

            adjoint = model_adjoint(cast("PortHamiltonianSystem", self.model), self.grid, x0, u, gy)
        return self.cost.grad_u(self.grid, u, y) + adjoint

    def update(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        k = self.gain(state.iteration, state.u.shape[1])
        return self.advance(
            state,
            Outcome("nominal", updated=True),
            u=self.project(state.u - k * self.gradient(state, trial)),
            iteration=state.iteration + 1,
        )

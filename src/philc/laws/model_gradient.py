r"""Model-based gradient ILC: law (6) with the adjoint computed from a model.

.. math:: u^{(k+1)} = u^{(k)} - K(k)\,\big(\Gamma_u + (d\Sigma_{\text{model}}(u^{(k)}))^*\,\Gamma_y\big),

with :math:`\Gamma_y` from the *measured* output and the adjoint of the model's linearisation
(:func:`philc.symmetry.model_adjoint`) along the current input, from the trial's measured
initial state where the plant reports it. One trial per update. The model is an argument of its
own, so it can differ from the plant (model mismatch).
"""

from __future__ import annotations

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..errors import InvalidArgumentError
from ..signals import TimeGrid
from ..symmetry import model_adjoint
from ..systems.porthamiltonian import PortHamiltonianSystem
from .base import GainSchedule, LawBase, Request, as_gain

__all__ = ["ModelGradientLaw", "initial_state"]


def initial_state(trial: object, model: PortHamiltonianSystem, default: np.ndarray) -> np.ndarray:
    """The trial's measured initial state if it has one of the model's size, else ``default``."""
    x = getattr(trial, "x", None)
    if x is not None and np.shape(x)[-1:] == (model.n_states,):
        return np.asarray(x[0])
    return default


def check_model(
    model: object, n_channels: int, x0: object | None
) -> tuple[PortHamiltonianSystem, np.ndarray]:
    """Validate a law's model against the input's channels; return it and its initial state."""
    if not isinstance(model, PortHamiltonianSystem):
        raise InvalidArgumentError(
            f"`model` must be a PortHamiltonianSystem; got {type(model).__name__}"
        )
    if model.n_inputs != n_channels:
        raise InvalidArgumentError(
            f"`model` has {model.n_inputs} inputs but `u0` has {n_channels} channels"
        )
    start = np.zeros(model.n_states) if x0 is None else v.finite_array("x0", x0, (model.n_states,))
    return model, start


class ModelGradientLaw(LawBase):
    """Gradient ILC with a model adjoint (nominal trials only).

    Parameters
    ----------
    cost, grid, u0
        As for every law.
    model : PortHamiltonianSystem
        The model whose linearisation gives the adjoint (it need not be the plant).
    gain : float, array_like (m,), callable or GainSchedule
    x0 : array_like (n,), optional
        The model's initial state when the trial does not report one (zeros by default).
    """

    trials_per_update = 1

    def __init__(
        self,
        cost: Cost,
        grid: TimeGrid,
        u0: object,
        model: PortHamiltonianSystem,
        gain: object | GainSchedule,
        x0: object | None = None,
        *,
        bounds: tuple | None = None,
    ) -> None:
        super().__init__(cost, grid, u0, bounds)
        self.model, self.x0 = check_model(model, self.n_channels, x0)
        self.gain = as_gain(gain, self.n_channels)

    def next_input(self) -> Request:
        return Request(self._u.copy(), "nominal")

    def gradient(self, trial: object) -> np.ndarray:
        """The model-based gradient at the current input, from a measured nominal trial."""
        y = self._measured(trial)
        x0 = initial_state(trial, self.model, self.x0)
        gy = self.cost.grad_y(self.grid, self._u, y)
        return self.cost.grad_u(self.grid, self._u, y) + model_adjoint(
            self.model, self.grid, x0, self._u, gy
        )

    def observe(self, trial: object) -> None:
        self._u = self._project(self._u - self.gain(self._iteration) * self.gradient(trial))
        self._iteration += 1

"""A learning law of your own in one file: heavy-ball descent on gradients measured by experiment.

    u <- u - K v,   v <- beta v + g,   g = Gamma_u + R(y_probe - y) / eps   (probe u + eps R Gamma_y)

Register it once and it is a `[law] kind` like the built-in ones:

    plugins = ["momentum_law.py"]        # in the TOML file, relative to it
    [law]
    kind = "momentum"
    gain = 120.0
    beta = 0.5
"""

import numpy as np

import philc
from philc.laws import Outcome, Request
from philc.signals import reverse


class MomentumLaw(philc.Law):
    """Heavy-ball gradient descent on measured gradients (two trials per update).

    Parameters
    ----------
    gain : float
        Step K > 0.
    beta : float
        Momentum 0 <= beta < 1 (0 is the paper's law).
    eps : float
        Probe scale.
    """

    trials_per_update = 2

    def __init__(self, cost, grid, gain=120.0, beta=0.5, eps=1.0, *, bounds=None, support=None):
        super().__init__(cost, grid, bounds=bounds, support=support)
        self.gain, self.beta, self.eps = float(gain), float(beta), float(eps)

    def initial_data(self, u0):
        return {"y": None, "v": np.zeros_like(u0)}

    def request(self, state):
        if state.stage == "nominal":
            return Request(state.u.copy(), "nominal")
        gy = self.cost.grad_y(self.grid, state.u, state["y"])
        return Request(state.u + self.eps * reverse(gy), "probe")

    def update(self, state, trial):
        y = self.measured(state, trial)
        if state.stage == "nominal":
            return self.advance(state, Outcome("nominal"), stage="probe", data={"y": y})
        g = self.cost.grad_u(self.grid, state.u, state["y"]) + reverse(y - state["y"]) / self.eps
        v = self.beta * state["v"] + g
        return self.advance(
            state,
            Outcome("probe", updated=True),
            u=self.project(state.u - self.gain * v),
            iteration=state.iteration + 1,
            stage="nominal",
            data={"y": None, "v": v},
        )


philc.register_law("momentum", MomentumLaw, replace=True)

r"""The paper's learning law: gradient descent with the gradient measured by experiment.

Law (6) with the adjoint term measured through variational symmetry (4). One update takes two
trials. With :math:`\Gamma_y, \Gamma_u` the L2 gradients of the cost at the nominal trial,

.. math::

    \text{nominal (period 2i):}\quad & \bar u^{(2i)} \;\to\; y^{(2i)} \\
    \text{probe (period 2i+1):}\quad & \bar u^{(2i+1)} = \bar u^{(2i)} + \epsilon\,\mathcal{R}\,\Gamma_y(\bar u^{(2i)}, y^{(2i)})
        \;\to\; y^{(2i+1)} \\
    \text{update:}\quad & \bar u^{(2i+2)} = \bar u^{(2i)} - K(i)\Big(\Gamma_u + \mathcal{R}\,\frac{y^{(2i+1)} - y^{(2i)}}{\epsilon}\Big).

With :math:`\Gamma = \tfrac12\|y - y_d\|^2` and :math:`\epsilon = 1` this is law (9); with cost (10)
and :math:`\epsilon = 1` it is law (12), since :math:`\Gamma_u = k_u \bar u` gives
:math:`\bar u(1 - k_u K) - K\mathcal{R}(y^{(2i+1)} - y^{(2i)})`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..signals import TimeGrid, reverse
from .base import GainSchedule, Law, LawState, Outcome, Request, as_gain

__all__ = ["VariationalSymmetryLaw"]


class VariationalSymmetryLaw(Law):
    r"""Law (6) with the adjoint measured by a time-reversed probe trial (laws (9), (12)).

    Parameters
    ----------
    cost : Cost
    grid : TimeGrid
    gain : float, array_like (m,), callable or GainSchedule
        The learning gain K(i) >= 0.
    eps : float
        Probe scale :math:`\epsilon > 0`; 1 is the paper's law.
    repeats : int
        Run the nominal and the probe trial ``repeats`` times each and average the measured
        outputs (against measurement noise); 1 is the paper's law.
    bounds : (lower, upper), optional
        Box limits on the nominal input (see :class:`~philc.laws.Law`).
    support : int, optional
        Nonzero input only on the first ``support`` nodes (the observation tail,
        :mod:`philc.tail`): the measured gradient is restricted to [0, L].

    Notes
    -----
    State entries: ``y_nominal`` (the averaged nominal output, while the probe is pending),
    ``pending`` (outputs of the repeats so far), ``gradient`` (the last measured gradient).
    """

    def __init__(
        self,
        cost: Cost,
        grid: TimeGrid,
        gain: float | object | Callable[[int], Any] | GainSchedule,
        eps: float = 1.0,
        *,
        repeats: int = 1,
        bounds: tuple | None = None,
        support: int | None = None,
    ) -> None:
        super().__init__(cost, grid, bounds=bounds, support=support)
        self.repeats = v.positive_int("repeats", repeats)
        self.trials_per_update = 2 * self.repeats
        self.gain = as_gain(gain)
        self.eps = v.positive("eps", eps)

    scales_probe = True

    def initial_data(self, u0: np.ndarray) -> dict[str, Any]:
        return {"y_nominal": None, "pending": None, "gradient": None}

    def probe_restart_data(self, state: LawState) -> dict[str, Any]:
        return {"pending": None}  # the repeats of the larger probe are not averaged in

    def request(self, state: LawState) -> Request:
        """The nominal input, or, after the nominal trial(s), the probe input."""
        if state.stage == "nominal":
            return Request(state.u.copy(), "nominal")
        gy = self.cost.grad_y(self.grid, state.u, state["y_nominal"])
        return Request(state.u + self.eps * self.probe_scale(state) * reverse(gy), "probe")

    def update(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        """Take the measured trial; update the input after the probe(s)."""
        y = self.measured(state, trial)
        kind = state.stage
        prev = state["pending"]
        pending = y[None] if prev is None else np.concatenate([prev, y[None]])
        if pending.shape[0] < self.repeats:
            return self.advance(state, Outcome(kind), data={"pending": pending})
        y = np.mean(pending, axis=0)
        if kind == "nominal":
            return self.advance(
                state, Outcome(kind), stage="probe", data={"y_nominal": y, "pending": None}
            )
        y_nom = state["y_nominal"]
        eps = self.eps * self.probe_scale(state)
        grad = self.cost.grad_u(self.grid, state.u, y_nom) + reverse(y - y_nom) / eps
        u = self.project(state.u - self.gain(state.iteration, state.u.shape[1]) * grad)
        return self.advance(
            state,
            Outcome(kind, updated=True),
            u=u,
            iteration=state.iteration + 1,
            stage="nominal",
            data={"y_nominal": None, "pending": None, "gradient": grad},
        )

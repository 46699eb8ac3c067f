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

**Annealing against noise** (``anneal=True``). Under measurement noise n the measured gradient
carries :math:`\mathcal{R}(n^{(2i+1)} - n^{(2i)})/\epsilon`, white and of zero mean, so a fixed
gain leaves the input fluctuating about the optimum with a variance proportional to K (a
stationary floor). Once the cost stalls against the noise, i.e. the nominal cost has fallen by
less than two standard deviations of a difference of two measured costs over the last
``ANNEAL_WINDOW`` updates (:func:`philc.noise_level.cost_sd`, from the estimated σ), the gain
becomes the Robbins–Monro schedule

.. math:: K(i) = \frac{K}{1 + (i - i_0)/\tau}, \qquad \tau = \texttt{ANNEAL\_WINDOW},

with :math:`i_0` the update where it stalled: :math:`\sum K(i) = \infty`,
:math:`\sum K(i)^2 < \infty`, and the input error's covariance falls as :math:`1/i` (Saab,
IEEE TAC 2001, for P-type ILC under measurement noise). Before the stall, and without noise
(the stall test then asks for any decrease at all), this is the paper's law.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..noise_level import cost_sd
from ..params import Param, boolean, integer
from ..signals import TimeGrid, reverse
from . import keys
from .base import GainSchedule, Law, LawState, Outcome, Request, as_gain

__all__ = ["VariationalSymmetryLaw", "ANNEAL_WINDOW"]

#: Updates over which a stall is judged, and the time constant τ of the annealed gain.
ANNEAL_WINDOW = 5
#: The gain anneals only once the measured cost is within this factor of the noise floor.
ANNEAL_FLOOR = 3.0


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
    anneal : bool
        Decrease the gain as :math:`1/(1 + (i - i_0)/\tau)` once the cost stalls against the
        measured noise (module docstring); False is the paper's law.

    Notes
    -----
    State entries: ``y_nominal`` (the averaged nominal output, while the probe is pending),
    ``pending`` (outputs of the repeats so far), ``gradient`` (the last measured gradient),
    ``costs`` and ``cost_sd`` (the last nominal costs and their noise standard deviations),
    ``anneal_from`` (:math:`i_0`, None before the stall).

    Examples
    --------
    >>> grid = TimeGrid(L=2.0, dt=0.01)
    >>> cost = Cost(Tracking(0.25 * np.sin(np.pi * grid.t / 2.0)[:, None] ** 2))  # rest to rest
    >>> plant = SimulatedPlant(mass_spring_damper(1.0, 4.0, 3.0), grid)
    >>> law = VariationalSymmetryLaw(cost, grid, gain=20.0)
    >>> history = run_repetitive(plant, law, cost, periods=30, b=0.01)
    >>> c = history.nominal_costs
    >>> f"{c[0]:.3g} -> {c[-1]:.3g} in {len(history.records)} periods"
    '0.0234 -> 4.32e-05 in 30 periods'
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
        anneal: bool = False,
    ) -> None:
        super().__init__(cost, grid, bounds=bounds, support=support)
        self.anneal = v.boolean("anneal", anneal)
        self.repeats = v.positive_int("repeats", repeats)
        self.trials_per_update = 2 * self.repeats
        self.gain = as_gain(gain)
        self.eps = v.positive("eps", eps)

    scales_probe = True
    config_kind = "variational-symmetry"
    config_params = {
        "gain": keys.gain_key(120.0),
        "gain_decay": keys.DECAY,
        "eps": keys.EPS,
        "repeats": Param(
            1, "average this many nominal and probe trials (against noise)", integer(1), "int"
        ),
        "anneal": Param(
            False,
            "once the cost stalls against the measured noise, decrease the gain as "
            "K / (1 + (i − i0)/5) (Robbins–Monro; docs/noise.md)",
            boolean(),
            "bool",
        ),
        "bounds": keys.BOUNDS,
    }

    @classmethod
    def from_config(cls, params: dict, context: Any) -> VariationalSymmetryLaw:
        return cls(
            context.cost,
            context.grid,
            keys.schedule(params),
            params["eps"],
            repeats=params["repeats"],
            bounds=keys.box(params),
            support=context.support,
            anneal=params["anneal"],
        )

    def initial_data(self, u0: np.ndarray) -> dict[str, Any]:
        return {
            "y_nominal": None,
            "pending": None,
            "gradient": None,
            "costs": np.zeros(0),
            "cost_sd": np.zeros(0),
            "anneal_from": None,
        }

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
            data = {"y_nominal": y, "pending": None}
            if self.anneal:
                data.update(self._stall(state, y, self.noise_of(trial, y) / np.sqrt(self.repeats)))
            return self.advance(state, Outcome(kind), stage="probe", data=data)
        y_nom = state["y_nominal"]
        eps = self.eps * self.probe_scale(state)
        grad = self.cost.grad_u(self.grid, state.u, y_nom) + reverse(y - y_nom) / eps
        gain = self.gain(state.iteration, state.u.shape[1])
        if state["anneal_from"] is not None:
            gain = gain / (1.0 + (state.iteration - state["anneal_from"]) / ANNEAL_WINDOW)
        u = self.project(state.u - gain * grad)
        return self.advance(
            state,
            Outcome(kind, updated=True),
            u=u,
            iteration=state.iteration + 1,
            stage="nominal",
            data={"y_nominal": None, "pending": None, "gradient": grad},
        )

    def _stall(self, state: LawState, y: np.ndarray, sigma: np.ndarray) -> dict[str, Any]:
        """Record the nominal cost; set ``anneal_from`` once it has stalled (module docstring)."""
        w = ANNEAL_WINDOW + 1
        costs = np.append(state["costs"], self.cost.value(self.grid, state.u, y).total)[-w:]
        sds = np.append(state["cost_sd"], cost_sd(self.cost, self.grid, state.u, y, sigma))[-w:]
        data: dict[str, Any] = {"costs": costs, "cost_sd": sds}
        if state["anneal_from"] is None and costs.size == w:
            floor = self.cost.noise_moments(self.grid, sigma)[0]
            stalled = costs[0] - costs[-1] <= 2.0 * float(np.hypot(sds[0], sds[-1]))
            if stalled and float(np.mean(costs)) <= ANNEAL_FLOOR * floor:
                data["anneal_from"] = state.iteration
        return data

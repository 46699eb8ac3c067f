r"""P-type (Arimoto) iterative learning control, with an optional zero-phase Q-filter.

.. math:: u^{(k+1)} = Q\big[u^{(k)} - \gamma\,(\Gamma_y + \Gamma_u)\big],

which for the tracking cost (:math:`\Gamma_y = y - y_d`, :math:`\Gamma_u = 0`) is the classical
:math:`u^{(k+1)} = Q[u^{(k)} + \gamma e^{(k)}]`, :math:`e = y_d - y`. For other costs it is the
natural generalisation that takes the plant's adjoint to be the identity. Q is a zero-phase
Butterworth low-pass (``scipy.signal.filtfilt``) or the identity. One trial per update.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..params import Param, integer, number, optional
from ..signals import TimeGrid
from . import keys
from .base import GainSchedule, Law, LawState, Outcome, Request, as_gain

__all__ = ["PTypeLaw"]


class PTypeLaw(Law):
    """P-type (Arimoto) ILC u ← Q[u − γ(Γ_y + Γ_u)], optional zero-phase Butterworth Q-filter.

    Parameters
    ----------
    cost, grid
        As for every law.
    gain : float, array_like (m,), callable or GainSchedule
        The learning gain :math:`\\gamma \\ge 0`.
    cutoff : float, optional
        Q-filter cut-off frequency in Hz (None: no filter). Must lie below the Nyquist
        frequency 1 / (2 dt).
    order : int
        Butterworth order of the Q-filter (applied forwards and backwards: zero phase).

    Examples
    --------
    >>> grid = philc.TimeGrid(L=2.0, dt=0.01)
    >>> cost = philc.Cost(philc.Tracking(0.25 * np.sin(np.pi * grid.t / 2.0)[:, None] ** 2))
    >>> plant = philc.SimulatedPlant(philc.mass_spring_damper(1.0, 4.0, 3.0), grid)
    >>> law = PTypeLaw(cost, grid, gain=1.0)   # u <- u - K (y - y_d): no probe trial, and it stalls
    >>> history = philc.run_repetitive(plant, law, cost, 30, b=0.01)
    >>> f"{history.nominal_costs[0]:.3g} -> {history.final_cost:.3g}"
    '0.0234 -> 0.0126'
    """

    trials_per_update = 1
    config_kind = "ptype"
    config_params = {
        "gain": keys.gain_key(1.0, "γ ≥ 0 (a number, or one per channel)"),
        "gain_decay": keys.DECAY,
        "cutoff": Param(
            None,
            "Q-filter cut-off [Hz]; no filter when left out",
            optional(number(positive=True)),
            "float",
        ),
        "order": Param(2, "Butterworth order of the Q-filter", integer(1), "int"),
        "bounds": keys.BOUNDS,
    }

    @classmethod
    def from_config(cls, params: dict, context: Any) -> PTypeLaw:
        return cls(
            context.cost,
            context.grid,
            keys.schedule(params),
            params["cutoff"],
            params["order"],
            bounds=keys.box(params),
        )

    def __init__(
        self,
        cost: Cost,
        grid: TimeGrid,
        gain: object | GainSchedule,
        cutoff: float | None = None,
        order: int = 2,
        *,
        bounds: tuple | None = None,
    ) -> None:
        super().__init__(cost, grid, bounds=bounds)
        self.gain = as_gain(gain)
        self.cutoff = cutoff
        self._filter = None
        if cutoff is not None:
            fc = v.positive("cutoff", cutoff)
            nyq = 0.5 / grid.dt
            if fc >= nyq:
                from ..errors import InvalidArgumentError

                raise InvalidArgumentError(
                    f"`cutoff` must lie below the Nyquist frequency {nyq:g} Hz; got {fc:g}"
                )
            from scipy.signal import butter  # imported here: scipy.signal takes ~0.8 s to import

            self._filter = butter(v.positive_int("order", order), fc / nyq)

    def _q(self, u: np.ndarray) -> np.ndarray:
        if self._filter is None:
            return u
        from scipy.signal import filtfilt

        b, a = self._filter
        return filtfilt(b, a, u, axis=0)

    def request(self, state: LawState) -> Request:
        return Request(state.u.copy(), "nominal")

    def update(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        y = self.measured(state, trial)
        u = state.u
        step = self.cost.grad_y(self.grid, u, y) + self.cost.grad_u(self.grid, u, y)
        k = self.gain(state.iteration, u.shape[1])
        return self.advance(
            state,
            Outcome("nominal", updated=True),
            u=self.project(self._q(u - k * step)),
            iteration=state.iteration + 1,
        )

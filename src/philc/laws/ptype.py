r"""P-type (Arimoto) iterative learning control, with an optional zero-phase Q-filter.

.. math:: u^{(k+1)} = Q\big[u^{(k)} - \gamma\,(\Gamma_y + \Gamma_u)\big],

which for the tracking cost (:math:`\Gamma_y = y - y_d`, :math:`\Gamma_u = 0`) is the classical
:math:`u^{(k+1)} = Q[u^{(k)} + \gamma e^{(k)}]`, :math:`e = y_d - y`. For other costs it is the
natural generalisation that takes the plant's adjoint to be the identity. Q is a zero-phase
Butterworth low-pass (``scipy.signal.filtfilt``) or the identity. One trial per update.
"""

from __future__ import annotations

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..signals import TimeGrid
from .base import GainSchedule, LawBase, Request, as_gain

__all__ = ["PTypeLaw"]


class PTypeLaw(LawBase):
    """P-type ILC behind the stepping interface (nominal trials only).

    Parameters
    ----------
    cost, grid, u0
        As for every law.
    gain : float, array_like (m,), callable or GainSchedule
        The learning gain :math:`\\gamma \\ge 0`.
    cutoff : float, optional
        Q-filter cut-off frequency in Hz (None: no filter). Must lie below the Nyquist
        frequency 1 / (2 dt).
    order : int
        Butterworth order of the Q-filter (applied forwards and backwards: zero phase).
    """

    trials_per_update = 1

    def __init__(
        self,
        cost: Cost,
        grid: TimeGrid,
        u0: object,
        gain: object | GainSchedule,
        cutoff: float | None = None,
        order: int = 2,
        *,
        bounds: tuple | None = None,
    ) -> None:
        super().__init__(cost, grid, u0, bounds)
        self.gain = as_gain(gain, self.n_channels)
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

    def next_input(self) -> Request:
        return Request(self._u.copy(), "nominal")

    def observe(self, trial: object) -> None:
        y = self._measured(trial)
        step = self.cost.grad_y(self.grid, self._u, y) + self.cost.grad_u(self.grid, self._u, y)
        self._u = self._project(self._q(self._u - self.gain(self._iteration) * step))
        self._iteration += 1

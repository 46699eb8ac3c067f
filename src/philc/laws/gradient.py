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
from .base import GainSchedule, LawBase, Request, as_gain

__all__ = ["VariationalSymmetryLaw"]


class VariationalSymmetryLaw(LawBase):
    r"""Law (6) with the adjoint measured by a time-reversed probe trial (laws (9), (12)).

    Parameters
    ----------
    cost : Cost
    grid : TimeGrid
    u0 : array_like (N + 1, m)
        The first nominal input.
    gain : float, array_like (m,), callable or GainSchedule
        The learning gain K(i) >= 0.
    eps : float
        Probe scale :math:`\epsilon > 0`; 1 is the paper's law.
    repeats : int
        Run the nominal and the probe trial ``repeats`` times each and average the measured
        outputs (against measurement noise); 1 is the paper's law.
    bounds : (lower, upper), optional
        Box limits on the nominal input (see :class:`~philc.laws.base.LawBase`).
    support : int, optional
        Nonzero input only on the first ``support`` nodes (the observation tail,
        :mod:`philc.tail`): the measured gradient is restricted to [0, L].
    """

    trials_per_update = 2

    def __init__(
        self,
        cost: Cost,
        grid: TimeGrid,
        u0: object,
        gain: float | object | Callable[[int], Any] | GainSchedule,
        eps: float = 1.0,
        *,
        repeats: int = 1,
        bounds: tuple | None = None,
        support: int | None = None,
    ) -> None:
        super().__init__(cost, grid, u0, bounds, support)
        self.repeats = v.positive_int("repeats", repeats)
        self.trials_per_update = 2 * self.repeats
        self._pending: list[np.ndarray] = []
        self.gain = as_gain(gain, self.n_channels)
        self.eps = v.positive("eps", eps)
        self._y_nominal: np.ndarray | None = None
        self._last_gradient: np.ndarray | None = None

    @property
    def expects(self) -> str:
        """The kind of trial the law waits for: "nominal" or "probe"."""
        return "nominal" if self._y_nominal is None else "probe"

    @property
    def last_gradient(self) -> np.ndarray | None:
        r"""The measured gradient :math:`\Gamma_u + d\Sigma^*\Gamma_y` of the last update."""
        return None if self._last_gradient is None else self._last_gradient.copy()

    def next_input(self) -> Request:
        """The nominal input, or, after a nominal trial, the probe input."""
        if self._y_nominal is None:
            return Request(self._u.copy(), "nominal")
        gy = self.cost.grad_y(self.grid, self._u, self._y_nominal)
        return Request(self._u + self.eps * reverse(gy), "probe")

    def observe(self, trial: object) -> None:
        """Take the measured trial of the kind :attr:`expects`; update after the probes."""
        self._pending.append(self._measured(trial))
        if len(self._pending) < self.repeats:
            return
        y = np.mean(self._pending, axis=0)
        self._pending = []
        if self._y_nominal is None:
            self._y_nominal = y
            return
        grad = (
            self.cost.grad_u(self.grid, self._u, self._y_nominal)
            + reverse(y - self._y_nominal) / self.eps
        )
        self._u = self._project(self._u - self.gain(self._iteration) * grad)
        self._last_gradient = grad
        self._y_nominal = None
        self._iteration += 1

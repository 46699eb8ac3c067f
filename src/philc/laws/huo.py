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

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..signals import TimeGrid, reverse
from .base import GainSchedule, LawBase, Request, as_gain

__all__ = ["HuoModelFreeLaw"]


class HuoModelFreeLaw(LawBase):
    """Huo et al.'s model-free gradient ILC (nominal, mean and probe trials).

    Parameters
    ----------
    cost, grid, u0
        As for every law.
    gain : float, array_like (m,), callable or GainSchedule
        The step size :math:`\\beta \\ge 0`.
    alpha : float
        The perturbation size :math:`\\alpha > 0`.
    """

    trials_per_update = 3

    def __init__(
        self,
        cost: Cost,
        grid: TimeGrid,
        u0: object,
        gain: object | GainSchedule,
        alpha: float = 1.0,
        *,
        bounds: tuple | None = None,
    ) -> None:
        super().__init__(cost, grid, u0, bounds)
        self.gain = as_gain(gain, self.n_channels)
        self.alpha = v.positive("alpha", alpha)
        self._stage = 0
        self._y1: np.ndarray | None = None
        self._y2: np.ndarray | None = None

    def _mean(self) -> np.ndarray:
        w = self.grid.weights[:, None]
        return np.broadcast_to((w * self._u).sum(axis=0) / self.grid.L, self._u.shape).copy()

    def next_input(self) -> Request:
        if self._stage == 0:
            return Request(self._u.copy(), "nominal")
        if self._stage == 1:
            return Request(self._mean(), "probe")
        gy = self.cost.grad_y(self.grid, self._u, self._y1)
        return Request(self._mean() + self.alpha * reverse(gy), "probe")

    def observe(self, trial: object) -> None:
        y = self._measured(trial)
        if self._stage == 0:
            self._y1, self._stage = y.copy(), 1
            return
        if self._stage == 1:
            self._y2, self._stage = y.copy(), 2
            return
        grad = self.cost.grad_u(self.grid, self._u, self._y1) + reverse(y - self._y2) / self.alpha
        self._u = self._project(self._u - self.gain(self._iteration) * grad)
        self._iteration += 1
        self._stage = 0

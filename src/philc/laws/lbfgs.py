r"""Accelerated experiment-only laws: L-BFGS and Barzilai–Borwein steps on measured gradients.

The gradient :math:`g(u) = \Gamma_u + (d\Sigma(u))^*\Gamma_y` is measured exactly as by the
paper's law (a nominal trial, then a time-reversed probe). Instead of the fixed step
:math:`u - K g`, the next candidate is :math:`u_c = u + \alpha d` with

* L-BFGS: :math:`d = -H g`, H from the last ``memory`` pairs
  :math:`s = u_{k+1} - u_k`, :math:`y = g_{k+1} - g_k` (two-loop recursion, inner products of
  the grid), initial scaling :math:`\gamma = \langle s, y\rangle / \langle y, y\rangle` (BB);
* BB: :math:`d = -\gamma g` with the same :math:`\gamma`.

The first step, and every step after ``max_rejections`` rejections in a row, is the plain
:math:`d = -K_0 g`. A candidate whose measured cost exceeds the last accepted cost is
**rejected** (its trial is recorded with kind "rejected") and the step is halved. Accepted costs
therefore never increase, and every trial, rejected ones included, counts as a period.
No stability bound on :math:`K_0` is needed: too long a step is simply rejected and shortened.
"""

from __future__ import annotations

from collections import deque
from typing import Literal

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..errors import InvalidArgumentError
from ..signals import TimeGrid, inner, reverse
from .base import LawBase, Request

__all__ = ["LBFGSLaw"]


class LBFGSLaw(LawBase):
    """L-BFGS (or BB) steps on experiment gradients, with rejection of cost increases.

    Parameters
    ----------
    cost, grid, u0
        As for every law.
    gain : float
        :math:`K_0 > 0`, the plain step used first and as the fall-back.
    eps : float
        Probe scale, as in the paper's law.
    memory : int
        Number of (s, y) pairs kept (L-BFGS).
    method : {"lbfgs", "bb"}
    max_rejections : int
        Rejections in a row after which the plain step is used.
    bounds : (lower, upper), optional
        Box limits; candidates are projected onto the box.
    support : int, optional
        Nonzero input only on the first ``support`` nodes (the observation tail).
    """

    def __init__(
        self,
        cost: Cost,
        grid: TimeGrid,
        u0: object,
        gain: float,
        eps: float = 1.0,
        *,
        memory: int = 10,
        method: Literal["lbfgs", "bb"] = "lbfgs",
        max_rejections: int = 3,
        bounds: tuple | None = None,
        support: int | None = None,
    ) -> None:
        super().__init__(cost, grid, u0, bounds, support)
        self.gain = v.positive("gain", gain)
        self.eps = v.positive("eps", eps)
        self.memory = v.positive_int("memory", memory)
        if method not in ("lbfgs", "bb"):
            raise InvalidArgumentError(f"`method` must be 'lbfgs' or 'bb'; got {method!r}")
        self.method = method
        self.max_rejections = v.positive_int("max_rejections", max_rejections)
        self.trials_per_update = 2
        self._pairs: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=self.memory)
        self._stage = "nominal"  # nominal (of the accepted point) -> probe -> candidate ...
        self._y: np.ndarray | None = None  # output at the accepted point
        self._cost: float | None = None  # its measured cost
        self._g: np.ndarray | None = None  # its measured gradient
        self._d: np.ndarray | None = None  # current search direction
        self._alpha = 1.0
        self._rejections = 0
        self._candidate: np.ndarray | None = None
        self._prev_u: np.ndarray | None = None  # the previous accepted input (for s)
        self.last_kind = "nominal"
        self.rejected = 0

    def _ip(self, a: np.ndarray, b: np.ndarray) -> float:
        return inner(self.grid, a, b)

    def _direction(self, g: np.ndarray) -> np.ndarray:
        plain = not self._pairs or self._rejections >= self.max_rejections
        if plain:
            return -self.gain * g
        s_last, y_last = self._pairs[-1]
        gamma = self._ip(s_last, y_last) / self._ip(y_last, y_last)
        if self.method == "bb":
            return -gamma * g
        q = g.copy()
        alphas = []
        for s, y in reversed(self._pairs):
            rho = 1.0 / self._ip(y, s)
            a = rho * self._ip(s, q)
            alphas.append((a, rho, s, y))
            q = q - a * y
        r = gamma * q
        for a, rho, s, y in reversed(alphas):
            b = rho * self._ip(y, r)
            r = r + (a - b) * s
        return -r

    def next_input(self) -> Request:
        if self._stage == "nominal":
            return Request(self._u.copy(), "nominal")
        if self._stage == "probe":
            gy = self.cost.grad_y(self.grid, self._u, self._y)
            return Request(self._u + self.eps * reverse(gy), "probe")
        self._candidate = self._project(self._u + self._alpha * self._d)
        return Request(self._candidate.copy(), "nominal")

    def observe(self, trial: object) -> None:
        y = self._measured(trial)
        if self._stage == "nominal":
            self._y, self._cost = y, self.cost.value(self.grid, self._u, y).total
            self._stage, self.last_kind = "probe", "nominal"
            return
        if self._stage == "probe":
            g = self.cost.grad_u(self.grid, self._u, self._y) + reverse(y - self._y) / self.eps
            if self._g is not None and self._prev_u is not None:
                s, yy = self._u - self._prev_u, g - self._g
                if self._ip(s, yy) > 1e-300:
                    self._pairs.append((s, yy))
            self._g = g
            self._d = self._direction(g)
            self._alpha, self._stage, self.last_kind = 1.0, "candidate", "probe"
            return
        value = self.cost.value(self.grid, self._candidate, y).total
        if value > self._cost:  # rejected: shorten the step, fall back after repeated failures
            self.rejected += 1
            self._rejections += 1
            self.last_kind = "rejected"
            if self._rejections == self.max_rejections:
                self._d, self._alpha = -self.gain * self._g, 1.0
            else:
                self._alpha *= 0.5
            return
        self._prev_u = self._u
        self._u, self._y, self._cost = self._candidate, y, value
        self._rejections = 0
        self._iteration += 1
        self._stage, self.last_kind = "probe", "nominal"

r"""Accelerated experiment-only laws: L-BFGS and Barzilai–Borwein steps on measured gradients.

The gradient :math:`g(u) = \Gamma_u + (d\Sigma(u))^*\Gamma_y` is measured exactly as by the
paper's law (a nominal trial, then a time-reversed probe). Instead of the fixed step
:math:`u - K g`, the next candidate is :math:`u_c = u + \alpha d` with

* L-BFGS: :math:`d = -H g`, H from the last ``memory`` pairs
  :math:`s = u_{k+1} - u_k`, :math:`y = g_{k+1} - g_k` (two-loop recursion, inner products of
  the grid), initial scaling :math:`\gamma = \langle s, y\rangle / \langle y, y\rangle` (BB);
* BB: :math:`d = -\gamma g` with the same :math:`\gamma`.

The first step, and every step after ``max_rejections`` rejections in a row, is the plain
:math:`d = -K_0 g`. Without a given gain, :math:`K_0` is measured at every probe: the probe
applied :math:`p = R\,\Gamma_y` and the plant answered :math:`w = (y_{probe} - y)/\epsilon
= d\Sigma\, p`, so the cost's (Gauss–Newton) curvature along p is

.. math:: \kappa = \frac{\langle p, \Gamma_{uu} p\rangle + \langle w, \Gamma_{yy} w\rangle}
                       {\langle p, p\rangle}, \qquad K_0 = 1/\kappa,

the exact minimising step for a static linear plant and a Rayleigh-quotient estimate otherwise
(a step that is too long is rejected and halved). If the plant did not answer (κ ≤ 0), the
Polyak step :math:`K_0 = \Gamma / \|g\|^2` is used. A candidate whose measured cost exceeds the last accepted cost is
**rejected** (its trial is recorded with kind "rejected") and the step is halved. Accepted costs
therefore never increase, and every trial, rejected ones included, counts as a period.
No stability bound on :math:`K_0` is needed: too long a step is simply rejected and shortened.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..errors import InvalidArgumentError
from ..signals import TimeGrid, inner, reverse
from .base import Law, LawState, Outcome, Request

__all__ = ["LBFGSLaw"]


class LBFGSLaw(Law):
    """L-BFGS (or BB) steps on experiment gradients, with rejection of cost increases.

    Parameters
    ----------
    cost, grid
        As for every law.
    gain : float, optional
        :math:`K_0 > 0`, the plain step used first and as the fall-back; None (the default)
        measures it from each probe (see the module docstring).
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

    Notes
    -----
    Stages: "nominal" (the first trial of the accepted input), "probe", "candidate". State
    entries: ``y`` and ``cost`` (output and measured cost at the accepted input), ``g`` (its
    measured gradient), ``d`` and ``alpha`` (search direction and step), ``rejections`` (in a
    row), ``rejected`` (in all), ``prev_u`` (the previous accepted input), ``S`` and ``Y``
    (the L-BFGS pairs, shape (k, N + 1, m), oldest first).
    """

    trials_per_update = 2

    def __init__(
        self,
        cost: Cost,
        grid: TimeGrid,
        gain: float | None = None,
        eps: float = 1.0,
        *,
        memory: int = 10,
        method: Literal["lbfgs", "bb"] = "lbfgs",
        max_rejections: int = 3,
        bounds: tuple | None = None,
        support: int | None = None,
    ) -> None:
        super().__init__(cost, grid, bounds=bounds, support=support)
        self.gain = None if gain is None else v.positive("gain", gain)
        self.eps = v.positive("eps", eps)
        self.memory = v.positive_int("memory", memory)
        if method not in ("lbfgs", "bb"):
            raise InvalidArgumentError(f"`method` must be 'lbfgs' or 'bb'; got {method!r}")
        self.method = method
        self.max_rejections = v.positive_int("max_rejections", max_rejections)

    def initial_data(self, u0: np.ndarray) -> dict[str, Any]:
        empty = np.zeros((0, *u0.shape))
        return {
            "y": None,
            "cost": None,
            "g": None,
            "d": None,
            "alpha": 1.0,
            "k0": np.nan if self.gain is None else self.gain,
            "rejections": 0,
            "rejected": 0,
            "prev_u": None,
            "S": empty,
            "Y": empty,
        }

    def _ip(self, a: np.ndarray, b: np.ndarray) -> float:
        return inner(self.grid, a, b)

    def _first_step(
        self, u: np.ndarray, y: np.ndarray, y_probe: np.ndarray, g: np.ndarray, value: float
    ) -> float:
        """K0 = 1/κ from the probe's response (module docstring); the given gain if any."""
        if self.gain is not None:
            return self.gain
        p = reverse(self.cost.grad_y(self.grid, u, y))
        w = (y_probe - y) / self.eps
        pp = self._ip(p, p)
        kappa = (
            (self._ip(p, self.cost.hess_u(p)) + self._ip(w, self.cost.hess_y(w))) / pp
            if pp > 0
            else 0.0
        )
        if np.isfinite(kappa) and kappa > 0:
            return 1.0 / kappa
        gg = self._ip(g, g)
        return value / gg if gg > 0 else 1.0

    def _direction(
        self, g: np.ndarray, S: np.ndarray, Y: np.ndarray, rejections: int, k0: float
    ) -> np.ndarray:
        if S.shape[0] == 0 or rejections >= self.max_rejections:
            return -k0 * g
        s_last, y_last = S[-1], Y[-1]
        gamma = self._ip(s_last, y_last) / self._ip(y_last, y_last)
        if self.method == "bb":
            return -gamma * g
        q = g.copy()
        alphas = []
        for s, y in zip(S[::-1], Y[::-1], strict=True):
            rho = 1.0 / self._ip(y, s)
            a = rho * self._ip(s, q)
            alphas.append((a, rho, s, y))
            q = q - a * y
        r = gamma * q
        for a, rho, s, y in reversed(alphas):
            b = rho * self._ip(y, r)
            r = r + (a - b) * s
        return -r

    def _candidate(self, state: LawState) -> np.ndarray:
        return self.project(state.u + state["alpha"] * state["d"])

    def request(self, state: LawState) -> Request:
        if state.stage == "nominal":
            return Request(state.u.copy(), "nominal")
        if state.stage == "probe":
            gy = self.cost.grad_y(self.grid, state.u, state["y"])
            return Request(state.u + self.eps * reverse(gy), "probe")
        return Request(self._candidate(state), "candidate")

    def update(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        y = self.measured(state, trial)
        if state.stage == "nominal":
            value = self.cost.value(self.grid, state.u, y).total
            return self.advance(
                state, Outcome("nominal"), stage="probe", data={"y": y, "cost": value}
            )
        if state.stage == "probe":
            g = (
                self.cost.grad_u(self.grid, state.u, state["y"])
                + reverse(y - state["y"]) / self.eps
            )
            S, Y = state["S"], state["Y"]
            if state["g"] is not None and state["prev_u"] is not None:
                s, yy = state.u - state["prev_u"], g - state["g"]
                if self._ip(s, yy) > 1e-300:
                    S = np.concatenate([S, s[None]])[-self.memory :]
                    Y = np.concatenate([Y, yy[None]])[-self.memory :]
            k0 = self._first_step(state.u, state["y"], y, g, state["cost"])
            d = self._direction(g, S, Y, state["rejections"], k0)
            return self.advance(
                state,
                Outcome("probe", info={"k0": k0}),
                stage="candidate",
                data={"g": g, "d": d, "alpha": 1.0, "S": S, "Y": Y, "k0": k0},
            )
        candidate = self._candidate(state)
        value = self.cost.value(self.grid, candidate, y).total
        if value > state["cost"]:  # rejected: shorten the step, fall back after repeated failures
            rejections = state["rejections"] + 1
            if rejections == self.max_rejections:
                d, alpha = -state["k0"] * state["g"], 1.0
            else:
                d, alpha = state["d"], state["alpha"] * 0.5
            return self.advance(
                state,
                Outcome("rejected"),
                data={
                    "rejections": rejections,
                    "rejected": state["rejected"] + 1,
                    "d": d,
                    "alpha": alpha,
                },
            )
        return self.advance(
            state,
            Outcome("nominal", updated=True),
            u=candidate,
            iteration=state.iteration + 1,
            stage="probe",
            data={"prev_u": state.u, "y": y, "cost": value, "rejections": 0},
        )

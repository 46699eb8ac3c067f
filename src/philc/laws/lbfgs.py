r"""Accelerated experiment-only laws: L-BFGS and Barzilai–Borwein steps on measured gradients.

The gradient :math:`g(u) = \Gamma_u + (d\Sigma(u))^*\Gamma_y` is measured exactly as by the
paper's law (a nominal trial, then a time-reversed probe). Instead of the fixed step
:math:`u - K g`, the next candidate is :math:`u_c = u + \alpha d` with

* L-BFGS: :math:`d = -H g`, H from the last ``memory`` pairs
  :math:`s = u_{k+1} - u_k`, :math:`y = g_{k+1} - g_k` (two-loop recursion, inner products of
  the grid), initial scaling :math:`\gamma = \langle s, y\rangle / \langle y, y\rangle` (BB);
* BB: :math:`d = -\gamma g` with the same :math:`\gamma`.

The first step, and the first after a restart (below), is the plain :math:`d = -K_0 g`.
Without a given gain, :math:`K_0` is measured at every probe: the probe
applied :math:`p = R\,\Gamma_y` and the plant answered :math:`w = (y_{probe} - y)/\epsilon
= d\Sigma\, p`, so the cost's (Gauss–Newton) curvature along p is

.. math:: \kappa = \frac{\langle p, \Gamma_{uu} p\rangle + \langle w, \Gamma_{yy} w\rangle}
                       {\langle p, p\rangle}, \qquad K_0 = 1/\kappa,

the exact minimising step for a static linear plant and a Rayleigh-quotient estimate otherwise
(a step that is too long is rejected and shortened). If the plant did not answer (κ ≤ 0), the
Polyak step :math:`K_0 = \Gamma / \|g\|^2` is used. A candidate whose measured cost exceeds the last accepted cost is
**rejected** (its trial is recorded with kind "rejected") and the step shortened to the
minimiser of the quadratic through the accepted cost, the slope :math:`\langle g, d\rangle`
and the rejected cost, safeguarded to [0.1, 0.5] × the step (Nocedal & Wright, §3.5). Every
trial, rejected ones included, counts as a period.
No stability bound on :math:`K_0` is needed: too long a step is simply rejected and shortened.

Two rules of :mod:`philc.laws.probing` (its docstring has the maths) fit a robot: each channel's
step by its own curvature (``scaling = "channels"``) and probes held above dry friction
(``probe_min``); ``philc init`` writes both.

**Under measurement noise** (every real rig) three things change, each from the noise level
:math:`\hat\sigma` the driver hands the law (:attr:`philc.Trial.noise_std`, estimated by
:mod:`philc.noise_level` from the waits; the law falls back on the pseudo-residuals of the trial
itself when it is given none), and a fourth follows the scheme's own variation:

* *Acceptance relaxed by what noise explains* (as Shi, Xie, Byrd & Nocedal, SIAM J. Optim.
  2022, relax Armijo by the noise level of f). A measured cost is
  :math:`\Gamma + \langle\Gamma_y, n\rangle + \tfrac12\langle n, \Gamma_{yy}n\rangle`, so the
  difference of two measured costs has variance
  :math:`\sum_{j=1,2}\big(\sum_{k,c}\sigma_c^2 w_k^2\Gamma_{y,kc}^{(j)2} + s^2\big)` with s the
  spread of the quadratic part (:meth:`philc.Cost.noise_moments`). A candidate is rejected
  only when its cost exceeds the accepted one by more than ``noise_tolerance`` standard
  deviations of that difference (2: an equally good candidate is rejected 2.3 % of the time).
* *Probes large enough to be heard* (``probe = "snr"``, the default). The measured gradient
  carries the white noise :math:`\mathcal{R}(n_{probe} - n)/\epsilon`; with the paper's fixed
  :math:`\epsilon` the probe :math:`\epsilon\mathcal{R}\Gamma_y` shrinks with the error until
  its answer drowns in that noise, and the noise, integrated by the steps, sets a floor far
  above the sensor's. The law measures the plant's gain along each probe,
  :math:`\gamma = \sqrt{\max(\|y_{probe} - y\|^2 - 2\sum_c\sigma_c^2 L, 0)}/\|\epsilon\Gamma_y\|`,
  and takes :math:`\epsilon_k = \max(\epsilon, 3\sqrt{2\sum_c\sigma_c^2 L}/(\gamma\|\Gamma_y\|))`:
  the probe's answer stays at least 3 × the noise of a difference of two trials. Without noise
  this is the paper's fixed :math:`\epsilon`. It also divides the start-state mismatch of the
  repetitive scheme (which enters divided by :math:`\epsilon`). ``probe = "fixed"`` holds every
  probe at the first probe's size, :math:`\epsilon_k = \epsilon\|\Gamma_y^{(1)}\|/\|\Gamma_y^{(k)}\|`;
  ``probe = "scaled"`` keeps :math:`\epsilon` fixed, as the paper does.

* *The spread of repeated measurements.* In the repetitive scheme every trial starts elsewhere
  in the b-ball, so even without noise two measurements of one input differ. Each restart
  measures the accepted input a second time; what the noise does not explain of the squared
  difference gives a sample of the relative spread,
  :math:`r^2 = \max(\Delta^2 - \operatorname{var}_{noise}, 0)/(\Gamma_1^2 + \Gamma_2^2)`, and the
  variance of a candidate's cost difference gains :math:`2\bar r^2\Gamma_{acc}^2` (the mean of
  the last ``memory`` samples): the spread of two measurements of the accepted cost, which is
  what the difference has if the candidate is no worse, the hypothesis the test rejects. (With :math:`\bar r^2(\Gamma_{acc}^2 + \Gamma_{cand}^2)` a candidate's own cost would widen its
  tolerance: once ``noise_tolerance`` × r̄ ≥ 1 every candidate would pass;
  ``tests/test_lbfgs.py``.) A relative spread keeps the
  tolerance below the cost as the cost falls (a spread growing as :math:`\sqrt\Gamma`, the
  first-order term :math:`\langle\Gamma_y, \Phi\,\delta x_0\rangle` alone, did not: it let
  candidates 13 % worse through and stalled). Before the first restart, and with
  ``noise_tolerance = 0``, accepted costs never rise except at a restart's new measurement;
  after it they may rise by less than that tolerance.

Curvature pairs are kept as they come (only :math:`\langle s, y\rangle > 0` is required): the
last ``memory`` (10) of them, and the last ``floor_memory`` (5) once the accepted cost is within
:data:`NEAR_FLOOR` (100) × the noise floor :math:`\tfrac12\sum_c\sigma_c^2 L` (of the configured
cost, :meth:`philc.Cost.noise_moments`). The rule is measured, not derived: near the floor the
full step of a long memory overshoots (on planar 6-link arms at σ = 1 mrad, accepted steps were
0.1–0.4 of it and 11–13 % of the trials were rejected candidates whose noise-free cost had truly
risen; with the shorter memory near the floor 4–5 %), while far from it the long memory
converges faster (a 4-joint servo arm without noise: 1047× in 150 periods with 10 pairs, 533×
with 5 throughout). Without noise the estimated floor is at rounding level (1.5e-21 on the
paper's tracking problem) and ``memory`` holds throughout.

A run of candidates rejected ``max_rejections`` times in a row (the reference cost may be
stale: in the repetitive scheme every trial starts from another point of the b-ball) restarts
the iteration: the accepted input is measured again (a nominal trial), the memory is cleared
and the plain step follows, shortened where the halving had left off (so repeated restarts
cannot cycle through the same too-long steps).
"""

from __future__ import annotations

from typing import Any, ClassVar, Literal

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..errors import InvalidArgumentError
from ..noise_level import cost_sd
from ..params import Param, gain, integer, number, optional, text
from ..signals import TimeGrid, inner, reverse
from . import keys
from .base import Law, LawState, Outcome, Request
from .probing import ProbeRules, probe_min_array

__all__ = ["LBFGSLaw", "BarzilaiBorweinLaw", "QUASI_NEWTON_KEYS"]

#: ``floor_memory`` pairs are kept once the accepted cost is within this factor of the floor.
NEAR_FLOOR = 100.0


#: The ``[law]`` keys of the quasi-Newton laws on measured gradients (L-BFGS, BB).
QUASI_NEWTON_KEYS = {
    "gain": Param(
        None,
        "K0 > 0: the first step and the fall-back step; measured from each probe when left out",
        optional(number(positive=True)),
        "float",
    ),
    "eps": keys.EPS,
    "max_rejections": Param(
        3,
        "rejections in a row before the iteration restarts (the accepted input measured again, "
        "the memory cleared, the plain step K0 g)",
        integer(1),
        "int",
    ),
    "noise_tolerance": Param(
        2.0,
        "reject a candidate only when its cost rose by more than this many standard deviations "
        "of what the estimated measurement noise explains; 0 rejects every rise",
        number(nonnegative=True),
        "float",
    ),
    "probe": Param(
        "snr",
        '"snr": ε_k = max(ε, the ε that makes the probe\'s answer 3 × the noise of the '
        'difference of two trials), against noise; "fixed": every probe as large as the first '
        '(ε_k = ε‖Γ_y⁽¹⁾‖/‖Γ_y⁽ᵏ⁾‖); "scaled": ε fixed (as in the paper)',
        text(("snr", "fixed", "scaled")),
        "str",
    ),
    "scaling": Param(
        "scalar",
        '"channels": each channel\'s step scaled by its own curvature, measured by the probe '
        '(Jacobi); "scalar": one K0 for all',
        text(("channels", "scalar")),
        "str",
    ),
    "probe_min": Param(
        0.0,
        "the probe's largest sample at least the largest of these (input units; one per "
        "channel or one for all): philc init writes 3 × each joint's dry friction, so probes "
        "cross the stiction band",
        gain(),
        "float or list",
    ),
    "bounds": keys.BOUNDS,
}


class LBFGSLaw(Law, ProbeRules):
    r"""L-BFGS steps on measured gradients; a candidate whose cost rises is rejected, the step halved.

    Parameters
    ----------
    cost, grid
        As for every law.
    gain : float, optional
        :math:`K_0 > 0`, the plain step used first and after a restart; None (the default)
        measures it from each probe (see the module docstring).
    eps : float
        Probe scale of the first probe, as in the paper's law (later ones: ``probe``).
    memory : int
        Number of (s, y) pairs kept (L-BFGS).
    floor_memory : int
        Pairs kept once the measured cost is within :data:`NEAR_FLOOR` × the noise floor
        (module docstring); ``floor_memory >= memory`` keeps ``memory`` throughout.
    method : {"lbfgs", "bb"}
    max_rejections : int
        Rejections in a row after which the iteration restarts (module docstring).
    noise_tolerance : float
        z >= 0: reject a candidate only when its cost rose by more than z standard deviations
        of what the measurement noise and the spread of repeated measurements explain; 0
        rejects every rise (no allowance for noise or spread).
    probe : {"snr", "fixed", "scaled"}
        How :math:`\epsilon` follows the noise (module docstring): large enough for a
        signal-to-noise ratio of 3 ("snr"), the first probe's size ("fixed"), or fixed
        ("scaled", as in the paper).
    scaling : {"channels", "scalar"}
        Each channel's step scaled by its own measured curvature, or one :math:`K_0` for all
        (the default; module docstring).
    probe_min : float or array_like (m,)
        The probe's largest sample is at least the largest of these, in input units (module
        docstring); 0 (the default) leaves the probe to ``eps`` and ``probe``.
    bounds : (lower, upper), optional
        Box limits; candidates are projected onto the box.
    support : int, optional
        Nonzero input only on the first ``support`` nodes (the observation tail).

    Notes
    -----
    Stages: "nominal" (the first trial of the accepted input, and after a restart), "probe",
    "candidate". State entries: ``y`` and ``cost`` (output and measured cost at the accepted
    input), ``g`` (its measured gradient), ``d`` and ``alpha`` (search direction and step),
    ``rejections`` (in a row), ``rejected`` (in all), ``prev_u`` (the previous accepted input),
    ``S`` and ``Y`` (the L-BFGS pairs, shape (k, N + 1, m), oldest first), ``scale``
    (:math:`D`, per channel, or None), ``probe_size``
    (the first probe's size), ``probe_gain`` (:math:`\gamma`), ``eps`` (:math:`\epsilon` of the last probe), ``noise`` (the noise
    level last used, per channel), ``restarts``, ``alpha0`` (the next line search's
    first step), ``repeat_spread`` (the samples of :math:`r^2`).

    Examples
    --------
    >>> grid = philc.TimeGrid(L=2.0, dt=0.01)
    >>> cost = philc.Cost(philc.Tracking(0.25 * np.sin(np.pi * grid.t / 2.0)[:, None] ** 2))
    >>> plant = philc.SimulatedPlant(philc.mass_spring_damper(1.0, 4.0, 3.0), grid)
    >>> law = LBFGSLaw(cost, grid)                 # no gain to tune: the first step is a line search
    >>> history = philc.run_repetitive(plant, law, cost, 30, b=0.01)
    >>> f"{history.nominal_costs[0]:.3g} -> {history.final_cost:.3g}"
    '0.0234 -> 1.52e-05'
    >>> history.kinds.count("rejected")
    4
    """

    trials_per_update = 2
    config_kind = "lbfgs"
    #: The ``method`` its ``[law]`` table builds (BB: ``"bb"``).
    config_method: ClassVar[Literal["lbfgs", "bb"]] = "lbfgs"
    config_params = {
        **QUASI_NEWTON_KEYS,
        "memory": Param(10, "number of (s, y) pairs kept", integer(1), "int"),
        "floor_memory": Param(
            5,
            "pairs kept once the accepted cost is within 100x of the noise floor (a long memory "
            "overshoots there); >= memory keeps memory throughout",
            integer(1),
            "int",
        ),
    }

    @classmethod
    def from_config(cls, params: dict, context: Any) -> LBFGSLaw:
        return cls(
            context.cost,
            context.grid,
            params["gain"],
            params["eps"],
            memory=params.get("memory", 1),
            floor_memory=params.get("floor_memory", 1),
            method=cls.config_method,
            scaling=params["scaling"],
            **cls.probing_config(params, context),
        )

    @staticmethod
    def probing_config(params: dict, context: Any) -> dict[str, Any]:
        """The keyword arguments every law measuring gradients by probes takes from its
        ``[law]`` table: the rejection and probe keys, the box and the tail's support."""
        return {
            "max_rejections": params["max_rejections"],
            "noise_tolerance": params["noise_tolerance"],
            "probe": params["probe"],
            "probe_min": params["probe_min"],
            "bounds": keys.box(params),
            "support": context.support,
        }

    def __init__(
        self,
        cost: Cost,
        grid: TimeGrid,
        gain: float | None = None,
        eps: float = 1.0,
        *,
        memory: int = 10,
        floor_memory: int = 5,
        method: Literal["lbfgs", "bb"] = "lbfgs",
        max_rejections: int = 3,
        noise_tolerance: float = 2.0,
        probe: Literal["snr", "fixed", "scaled"] = "snr",
        scaling: Literal["channels", "scalar"] = "scalar",
        probe_min: float | np.ndarray = 0.0,
        bounds: tuple | None = None,
        support: int | None = None,
    ) -> None:
        super().__init__(cost, grid, bounds=bounds, support=support)
        self.noise_tolerance = v.nonnegative("noise_tolerance", noise_tolerance)
        if probe not in ("snr", "fixed", "scaled"):
            raise InvalidArgumentError(f"`probe` must be 'snr', 'fixed' or 'scaled'; got {probe!r}")
        self.probe = probe
        if scaling not in ("channels", "scalar"):
            raise InvalidArgumentError(f"`scaling` must be 'channels' or 'scalar'; got {scaling!r}")
        self.scaling = scaling
        self.probe_min = probe_min_array(probe_min)
        self.gain = None if gain is None else v.positive("gain", gain)
        self.eps = v.positive("eps", eps)
        self.memory = v.positive_int("memory", memory)
        self.floor_memory = v.positive_int("floor_memory", floor_memory)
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
            "probe_size": None,
            "scale": None,
            "eps": self.eps,
            "noise": None,
            "restarts": 0,
            "alpha0": 1.0,
            "probe_gain": None,
            "repeat_spread": np.zeros(0),
        }

    def _ip(self, a: np.ndarray, b: np.ndarray) -> float:
        return inner(self.grid, a, b)

    def _direction(
        self,
        g: np.ndarray,
        S: np.ndarray,
        Y: np.ndarray,
        k0: float,
        scale: np.ndarray | None = None,
    ) -> np.ndarray:
        """The search direction: the plain step, or L-BFGS's (BB's) on the pairs, in the
        variables ``scale``:sup:`-1/2` u when a per-channel ``scale`` is given."""
        if scale is not None:
            if S.shape[0] == 0:
                return -scale * g
            r = np.sqrt(scale)
            return r * self._direction(r * g, S / r, Y * r, 1.0)
        if S.shape[0] == 0:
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

    def _backtrack(self, state: LawState, value: float) -> float:
        """The next step after a rejection: the minimiser of the quadratic through the accepted
        cost, the slope ⟨g, d⟩ and the rejected cost, kept within [0.1, 0.5] × the step."""
        a, f0 = state["alpha"], state["cost"]
        slope = self._ip(state["g"], state["d"])
        curv = value - f0 - slope * a
        if not (slope < 0 and curv > 0):
            return 0.5 * a
        return float(np.clip(-slope * a * a / (2.0 * curv), 0.1 * a, 0.5 * a))

    def _candidate(self, state: LawState) -> np.ndarray:
        return self.project(state.u + state["alpha"] * state["d"])

    scales_probe = True

    def _pair_var(
        self, u1: np.ndarray, y1: np.ndarray, u2: np.ndarray, y2: np.ndarray, sigma: np.ndarray
    ) -> float:
        """Variance of the difference of two measured costs explained by the noise ``sigma``."""
        return (
            cost_sd(self.cost, self.grid, u1, y1, sigma) ** 2
            + cost_sd(self.cost, self.grid, u2, y2, sigma) ** 2
        )

    def _tolerance(
        self, state: LawState, candidate: np.ndarray, y: np.ndarray, value: float, sigma: np.ndarray
    ) -> float:
        """How much a candidate's cost may exceed the accepted one before it is rejected:
        ``noise_tolerance`` standard deviations of what the noise and the spread of repeated
        measurements explain of the difference (module docstring); 0 with
        ``noise_tolerance = 0``."""
        if self.noise_tolerance <= 0:
            return 0.0
        var = self._pair_var(state.u, state["y"], candidate, y, sigma)
        r2 = state["repeat_spread"]
        if r2.size:
            # two measurements of the accepted cost: the spread if the candidate is no worse
            var += float(np.mean(r2)) * 2.0 * state["cost"] ** 2
        return self.noise_tolerance * float(np.sqrt(var))

    def _memory(self, state: LawState, sigma: np.ndarray) -> int:
        """Pairs kept: ``memory``, or ``floor_memory`` once the measured cost is within
        :data:`NEAR_FLOOR` of the noise floor that ``sigma`` implies (module docstring)."""
        if self.floor_memory < self.memory and np.any(sigma > 0):
            floor = self.cost.noise_moments(self.grid, sigma)[0]
            if state["cost"] <= NEAR_FLOOR * floor:
                return self.floor_memory
        return self.memory

    def _repeat_sample(
        self, state: LawState, value: float, y: np.ndarray, sigma: np.ndarray
    ) -> np.ndarray:
        r"""Add one sample of :math:`r^2` (module docstring) from the accepted input measured
        twice: what the noise does not explain of the squared difference, over the sum of the
        costs' squares."""
        diff2 = (value - state["cost"]) ** 2
        excess = max(diff2 - self._pair_var(state.u, state["y"], state.u, y, sigma), 0.0)
        total = value**2 + state["cost"] ** 2
        r2 = excess / total if total > 0 else 0.0
        return np.concatenate([state["repeat_spread"], [r2]])[-self.memory :]

    def request(self, state: LawState) -> Request:
        if state.stage == "nominal":
            return Request(state.u.copy(), "nominal")
        if state.stage == "probe":
            gy = self.cost.grad_y(self.grid, state.u, state["y"])
            return Request(state.u + self._probe_eps(state, gy) * reverse(gy), "probe")
        return Request(self._candidate(state), "candidate")

    def unsafe(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        """An unsafe candidate is a failed step: rejected, the step halved, the trust region
        halved to half the candidate's change (a restart after ``max_rejections`` in a row);
        an unsafe nominal or probe trial goes back as every law does (:meth:`Law.unsafe`)."""
        if state.stage != "candidate":
            return super().unsafe(state, trial)
        change = float(np.max(np.abs(self._candidate(state) - state.u)))
        cap = min(0.5 * change, self.step_limit(state))
        new, outcome = self._reject(state, None, np.asarray(state["noise"]), cap)
        return new, Outcome("unsafe", info={**outcome.info, "step_cap": cap})

    def _reject(
        self, state: LawState, value: float | None, sigma: np.ndarray, cap: float | None = None
    ) -> tuple[LawState, Outcome]:
        """A failed candidate (its cost rose by ``value``, or None: it was unsafe): shorten the
        step, or restart after a run of ``max_rejections``."""
        rejections = state["rejections"] + 1
        common: dict[str, Any] = {"rejected": state["rejected"] + 1, "noise": sigma}
        if cap is not None:
            common["step_cap"] = cap
        if rejections >= self.max_rejections:
            empty = np.zeros((0, *state.u.shape))
            return self.advance(
                state,
                Outcome("rejected", info={"restart": True}),
                stage="nominal",
                data={
                    **common,
                    "rejections": 0,
                    "alpha0": state["alpha"] * 0.5,  # the plain step after it goes on shorter
                    "S": empty,
                    "Y": empty,
                    "g": None,
                    "prev_u": None,
                    "restarts": state["restarts"] + 1,
                },
            )
        alpha = 0.5 * state["alpha"] if value is None else self._backtrack(state, value)
        return self.advance(
            state,
            Outcome("rejected"),
            data={**common, "rejections": rejections, "alpha": alpha},
        )

    def update(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        y = self.measured(state, trial)
        sigma = self.noise_of(trial, y)
        if state.stage == "nominal":
            value = self.cost.value(self.grid, state.u, y).total
            data: dict[str, Any] = {"y": y, "cost": value, "noise": sigma}
            if state["cost"] is not None:  # a restart measured the accepted input again
                data["repeat_spread"] = self._repeat_sample(state, value, y, sigma)
            if state["probe_size"] is None:
                gy = self.cost.grad_y(self.grid, state.u, y)
                data["probe_size"] = self.eps * float(np.sqrt(self._ip(gy, gy)))
            return self.advance(state, Outcome("nominal"), stage="probe", data=data)
        if state.stage == "probe":
            gy = self.cost.grad_y(self.grid, state.u, state["y"])
            eps = self._probe_eps(state, gy)
            dy = y - state["y"]
            g = self.cost.grad_u(self.grid, state.u, state["y"]) + reverse(dy) / eps
            S, Y = state["S"], state["Y"]
            if state["g"] is not None and state["prev_u"] is not None:
                s, yy = state.u - state["prev_u"], g - state["g"]
                if self._ip(s, yy) > 1e-300:
                    keep = self._memory(state, sigma)
                    S = np.concatenate([S, s[None]])[-keep:]
                    Y = np.concatenate([Y, yy[None]])[-keep:]
            k0 = self._first_step(gy, dy, g, state["cost"], eps)
            gain = self._probe_gain(dy, gy, eps, sigma)
            scale = self._channel_scale(gy, dy, eps, sigma, k0)
            d = self._direction(g, S, Y, k0, scale)
            alpha = state["alpha0"]
            size = float(np.max(np.abs(d))) * alpha
            if size > self.step_limit(state):  # the trust region scales the step, not clips it
                alpha *= self.step_limit(state) / size
            return self.advance(
                state,
                Outcome("probe", info={"k0": k0, "eps": eps}),
                stage="candidate",
                data={
                    "g": g,
                    "d": d,
                    "alpha": alpha,
                    "S": S,
                    "Y": Y,
                    "k0": k0,
                    "scale": scale,
                    "eps": eps,
                    "probe_gain": gain if gain > 0 else state["probe_gain"],
                    "noise": sigma,
                },
            )
        candidate = self._candidate(state)
        value = self.cost.value(self.grid, candidate, y).total
        tol = self._tolerance(state, candidate, y, value, sigma)
        if value > state["cost"] + tol:  # rejected: shorten the step, restart after a run of them
            return self._reject(state, value, sigma)
        return self.advance(
            state,
            Outcome("nominal", updated=True, info={"tolerance": tol} if tol > 0 else {}),
            u=candidate,
            iteration=state.iteration + 1,
            stage="probe",
            data={
                "prev_u": state.u,
                "y": y,
                "cost": value,
                "rejections": 0,
                "noise": sigma,
                "alpha0": 1.0,
            },
        )


class BarzilaiBorweinLaw(LBFGSLaw):
    """Barzilai–Borwein steps on measured gradients, with the same rejection as lbfgs.

    :class:`LBFGSLaw` with ``method = "bb"`` (one curvature pair, the step
    :math:`\\langle s, s\rangle / \\langle s, y\rangle`), as ``[law] kind = "bb"`` builds it.
    """

    config_kind = "bb"
    config_method = "bb"
    config_params = dict(QUASI_NEWTON_KEYS)

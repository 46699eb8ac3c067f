r"""The measured gradient, the model's curvature: a Levenberg–Marquardt step on experiments.

The gradient :math:`g` is measured as by the paper's law (a nominal trial, then the
time-reversed probe), so it is the real plant's, whatever the model. The model gives only the
curvature: with :math:`G_m` its linearisation along the accepted trial (the model run from the
trial's measured start) and :math:`P = W H_y`, :math:`S = W H_u` the cost's Hessians, the
candidate is :math:`u + \delta u` with

.. math::

    (G_m^\top P\,G_m + S + \lambda W)\,\delta u = -W g,

solved exactly by one band factorisation (:func:`philc.quadratic_step.minimize_linearized`).
The matrix is positive definite for every :math:`\lambda > 0`, so
:math:`\langle g, \delta u\rangle_W < 0`: **a descent direction however wrong the model is**.
With the model right, :math:`\lambda \to 0` gives the Gauss–Newton step of the plant's own
cost, which is norm-optimal ILC's (Amann–Owens) with the plant's exact gradient in place of the
model's. With the model wrong, :math:`\lambda` grows and the step tends to the gradient step
:math:`-g/\lambda`.

:math:`\lambda` **is chosen by the run**, by the rule of Levenberg–Marquardt (Nielsen 1999;
Madsen, Nielsen & Tingleff, *Methods for non-linear least squares problems*, 2004, eq. 3.15):
the model predicts the decrease
:math:`\Delta_m = -\langle g, \delta u\rangle_W - \tfrac12\delta u^\top(G_m^\top PG_m + S)\delta u
= \tfrac12(-\langle g, \delta u\rangle_W + \lambda\|\delta u\|_W^2)`, the candidate trial
measures :math:`\Delta`, and with :math:`\rho = \Delta/\Delta_m`

* accepted (:math:`\Delta` not below what noise explains, as for :class:`~philc.laws.LBFGSLaw`):
  :math:`\lambda \leftarrow \lambda\max(1/3,\, 1 - (2\rho - 1)^3)`, :math:`\nu \leftarrow 2`
  (a good prediction, ρ ≈ 1, shrinks λ threefold; a poor one keeps it);
* rejected: :math:`\lambda \leftarrow \nu\lambda`, :math:`\nu \leftarrow 2\nu`, the direction
  solved again at the same measured gradient (no new probe); after ``max_rejections`` in a row
  the accepted input is measured again (a restart, as L-BFGS's).

The first :math:`\lambda_0 = \tau\kappa + |\kappa_m - \kappa|`, :math:`\tau = 10^{-3}`
(Madsen et al.'s choice for a start not known to be near the optimum), with :math:`\kappa` the
cost's curvature the first probe measured along the gradient p (the Rayleigh quotient of
:class:`~philc.laws.LBFGSLaw`'s first step) and :math:`\kappa_m` the model's along the same p:
λ in the units of the plant's own curvature, so the rule holds at any scale, and raised by
what the model is seen to get wrong before its first step is taken.

**The start state is taken out.** In the repetitive scheme every trial starts elsewhere in
the ball b. The probe's and the candidate's outputs are referred to the accepted trial's start
:math:`x_{0,acc}` with the model's free response, :math:`y - \Phi(x_0 - x_{0,acc})`
(:meth:`philc.linearize.StepJacobians.jvp` with ``dx0``), so the ball enters neither the
measured gradient nor the acceptance test, to second order in the offset; an accepted trial
is the reference of the next ones as it was measured.

**Under noise** the measured gradient carries the white noise
:math:`z = \mathcal{R}(n_{probe} - n)/\epsilon`. A small λ amplifies it in the directions the
plant barely answers, and repeated steps then keep a noise floor of their own: per mode of
curvature h a stationary cost :math:`c/(2(h + 2\lambda))`, in all
:math:`\tfrac12 E\langle z, (H + 2\lambda W)^{-1}W z\rangle_W`. λ is raised by factors of
:data:`NOISE_FACTOR` until that floor, estimated from :data:`NOISE_SAMPLES` draws of z through
the same factorisation (a Hutchinson estimate), is at most :data:`NOISE_SHARE` (a tenth) of
the accepted cost's excess over the sensor's noise floor: each update's own noise an order of
magnitude below what it is to remove. The gain ratio ρ, a ratio of noisy differences, changes
λ only when :math:`\Delta_m` exceeds the acceptance test's noise tolerance.

**How far the model is from the plant** is measured at every probe: the model's gradient
:math:`g_m = \Gamma_u + W^{-1}G_m^\top W\Gamma_y` against the measured one,
:math:`\|g - g_m\|_W / \|g\|_W` (0 for an exact model, up to the probe's own error), reported in
each probe's outcome and the run's summary.

**When the two gradients disagree** by :data:`DISAGREE` or more (‖g − g_m‖ ≥ ‖g‖: then either
may point uphill for the other, while below it ⟨g, g_m⟩ > 0), the law cannot tell which is
wrong: the measured one is wrong where the plant is not the smooth port-Hamiltonian system the
variational symmetry needs (dry friction, contacts), the model's where the model is. The plant
decides: a step on one gradient whose cost rose is tried once on the other at the same λ (an
unsafe step is only too long: it is shortened on its own gradient), and the gradient whose
step was accepted goes first at the next update while they still disagree.
Every accepted step is still one the plant measured to lower the cost.

Noise, the probe's size, the acceptance test and unsafe trials are L-BFGS's
(:class:`~philc.laws.LBFGSLaw`), with which this law shares its nominal and probe stages.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..params import Param, number, optional
from ..signals import TimeGrid, reverse
from . import keys
from .base import LawState, Outcome
from .lbfgs import QUASI_NEWTON_KEYS, LBFGSLaw

if TYPE_CHECKING:  # JAX and SciPy load when a law is built, not when its kind is validated
    from .models import LawModel

__all__ = ["ModelCurvatureLaw", "TAU"]

#: λ0 = TAU × the measured curvature (module docstring).
TAU = 1e-3
#: At this distance of the model's gradient from the measured one, ‖g − g_m‖/‖g‖ ≥ 1, either
#: may point uphill for the other (⟨g, g_m⟩ > 0 needs less): a rejected step on one is then
#: tried once on the other, and the plant decides; the one it confirmed goes first next time.
DISAGREE = 1.0
#: Draws of the gradient's noise that estimate what noise makes up of a predicted decrease.
NOISE_SAMPLES = 4
#: Under noise, λ is chosen among λ_LM × NOISE_FACTOR**k, k < NOISE_GRID (module docstring).
NOISE_FACTOR = 4.0
NOISE_GRID = 12
#: The steps' stationary noise cost may use this share of the cost's excess over the floor.
NOISE_SHARE = 0.1
NOISE_SEED = 38


class ModelCurvatureLaw(LBFGSLaw):
    r"""The measured gradient with the model's curvature: Levenberg–Marquardt steps, λ by the run.

    Parameters
    ----------
    cost, grid
        As for every law.
    model : PortHamiltonianSystem, MujocoModel or LawModel
        The model whose linearisation gives the curvature (it need not be the plant).
    x0 : array_like (n,), optional
        The model's start when a trial reports no state.
    eps : float
        The first probe's scale (later ones: ``probe``, as for L-BFGS).
    damping : float, optional
        A fixed λ > 0 instead of the rule (module docstring); for studies of the rule.
    max_rejections, noise_tolerance, probe, probe_min, bounds, support
        As for :class:`~philc.laws.LBFGSLaw`.

    Notes
    -----
    State entries beyond L-BFGS's: ``x`` (the accepted trial's measured start, or None),
    ``lam`` and ``nu`` (λ and its growth factor), ``lam_used`` (the λ of the last solve, the
    noise's included), ``predicted`` (:math:`\Delta_m` of the candidate), ``disagreement``
    (:math:`\|g - g_m\|_W/\|g\|_W` at the last probe), ``g_model`` (:math:`g_m`), ``source``
    ("measured" or "model": the gradient of the candidate), ``accepted_source`` (of the last
    accepted step), ``switched`` (whether this update has tried the other gradient).

    Examples
    --------
    >>> grid = philc.TimeGrid(L=2.0, dt=0.01)
    >>> cost = philc.Cost(philc.Tracking(0.25 * np.sin(np.pi * grid.t / 2.0)[:, None] ** 2))
    >>> plant = philc.SimulatedPlant(philc.mass_spring_damper(1.0, 4.0, 3.0), grid)
    >>> model = philc.mass_spring_damper(1.3, 4.0, 6.0)    # 30 % heavier, twice the damping
    >>> law = ModelCurvatureLaw(cost, grid, model)
    >>> history = philc.run_repetitive(plant, law, cost, 12, b=1e-4)
    >>> f"{history.nominal_costs[0]:.3g} -> {history.nominal_costs[1]:.3g} -> {history.final_cost:.3g}"
    '0.0234 -> 0.00206 -> 2.41e-05'
    """

    config_kind = "model-curvature"
    config_params = {
        "eps": keys.EPS,
        "damping": Param(
            None,
            "a fixed λ > 0 instead of the Levenberg–Marquardt rule (for studies of the rule)",
            optional(number(positive=True)),
            "float",
        ),
        "max_rejections": QUASI_NEWTON_KEYS["max_rejections"],
        "noise_tolerance": QUASI_NEWTON_KEYS["noise_tolerance"],
        "probe": QUASI_NEWTON_KEYS["probe"],
        "probe_min": QUASI_NEWTON_KEYS["probe_min"],
        "model": keys.MODEL,
        "bounds": keys.BOUNDS,
    }

    @classmethod
    def from_config(cls, params: dict, context: Any) -> ModelCurvatureLaw:
        return cls(
            context.cost,
            context.grid,
            context.model,
            context.x0,
            params["eps"],
            damping=params["damping"],
            **cls.probing_config(params, context),
        )

    def __init__(
        self,
        cost: Cost,
        grid: TimeGrid,
        model: object,
        x0: object | None = None,
        eps: float = 1.0,
        *,
        damping: float | None = None,
        max_rejections: int = 3,
        noise_tolerance: float = 2.0,
        probe: str = "snr",
        probe_min: float | np.ndarray = 0.0,
        bounds: tuple | None = None,
        support: int | None = None,
    ) -> None:
        super().__init__(
            cost,
            grid,
            None,
            eps,
            max_rejections=max_rejections,
            noise_tolerance=noise_tolerance,
            probe=probe,  # type: ignore[arg-type]
            probe_min=probe_min,
            bounds=bounds,
            support=support,
        )
        import scipy.sparse as sp

        from ..quadratic_step import node_blocks
        from .models import law_model, support_penalty

        self.model: LawModel = law_model(model, x0)
        self.damping = None if damping is None else v.positive("damping", damping)
        m = self.model.n_inputs
        hy, hu = cost.hess_matrices(grid.n_nodes, m)
        self._w = np.repeat(grid.weights, m)
        w = sp.diags(self._w)
        P, S = w @ hy, w @ hu
        penalty = support_penalty(grid, m, support)  # δu = 0 off the support
        if penalty is not None:
            S = S + penalty
        self._hessians = (P, S)
        self._blocks = node_blocks(P, S, grid.n_nodes, m)
        self._cache: dict = {}  # the last accepted trial's linearisation (a memo, not state)

    def initial_data(self, u0: np.ndarray) -> dict[str, Any]:
        self.model.check_channels(u0)
        return {
            **super().initial_data(u0),
            "x": None,
            "lam": self.damping,
            "nu": 2.0,
            "predicted": None,
            "lam_used": None,
            "disagreement": None,
            "g_model": None,
            "source": "measured",
            "accepted_source": "measured",
            "switched": False,
        }

    # -- the model's part ------------------------------------------------------------------
    def _jacobians(self, u: np.ndarray, x0: np.ndarray | None) -> Any:
        """The linearisation along the model's trial from the accepted trial's measured start
        ``x0`` (the model's own start where the plant reports none) under ``u``, kept for the
        trials that follow it (recomputed, identically, after a resume: the start is what a
        run stores of a trial's state)."""
        key = (hash(u.tobytes()), None if x0 is None else hash(x0.tobytes()))
        cache = self._cache
        if key not in cache:
            cache.clear()
            cache[key] = self.model.jacobians(self.grid, u, x0)
        return cache[key]

    def _referred(self, y: np.ndarray, trial: object, state: LawState, jac: Any) -> np.ndarray:
        r"""The output referred to the accepted trial's start :math:`x_{0,acc}`:
        :math:`y - \Phi\,(x_0 - x_{0,acc})` (module docstring); ``y`` where either trial
        reports no state."""
        x0 = state["x"]
        dx0 = None if x0 is None else self.model.offset(trial, x0)
        return y if dx0 is None else y - jac.jvp(None, dx0)

    def _predicted(self, g: np.ndarray, du: np.ndarray, lam: float, alpha: float) -> float:
        r"""The model's decrease at :math:`\alpha\,\delta u`: with
        :math:`\delta u^\top H\delta u = -\langle g,\delta u\rangle_W - \lambda\|\delta u\|_W^2`
        from the solve, :math:`-\alpha(1 - \alpha/2)\langle g,\delta u\rangle_W
        + \tfrac12\alpha^2\lambda\|\delta u\|_W^2`."""
        gd, dd = self._ip(g, du), self._ip(du, du)
        return -alpha * (1.0 - 0.5 * alpha) * gd + 0.5 * alpha * alpha * lam * dd

    def _noise_samples(self, state: LawState, sigma: np.ndarray, eps: float) -> np.ndarray:
        r""":data:`NOISE_SAMPLES` draws of the measured gradient's noise
        :math:`\mathcal{R}(n_{probe} - n)/\epsilon`: white, per node and channel of variance
        :math:`2\sigma_c^2/\epsilon^2` (seeded by the update: a law is a pure function of its
        state), zero off the support."""
        rng = np.random.default_rng([NOISE_SEED, state.iteration, state["rejections"]])
        scale = np.sqrt(2.0) * np.asarray(sigma, dtype=float) / eps
        z = rng.standard_normal((NOISE_SAMPLES, *state.u.shape)) * scale
        if self.support is not None:
            z[:, self.support :] = 0.0
        return z

    def _solve_many(self, jac: Any, gs: np.ndarray, lam: float) -> np.ndarray:
        """δu of the module docstring at λ for each gradient of the stack ``gs`` (one
        factorisation)."""
        import scipy.sparse as sp

        from ..quadratic_step import minimize_linearized

        P, S = self._hessians
        Wg = self.grid.weights[None, :, None] * gs
        zero = np.zeros_like(gs)
        if self._blocks is not None:
            Pb, Sb = self._blocks
            m = gs.shape[2]
            Sl = Sb + lam * self.grid.weights[:, None, None] * np.eye(m)
            out = minimize_linearized(jac, P, S, zero, Wg, blocks=(Pb, Sl))
        else:
            out = minimize_linearized(jac, P, S + lam * sp.diags(self._w), zero, Wg, blocks=None)
        if self.support is not None:
            out[:, self.support :] = 0.0
        return out

    def _noise_damping(
        self, state: LawState, jac: Any, lam: float, sigma: np.ndarray, eps: float
    ) -> float:
        r"""The smallest :math:`\lambda_k = \lambda\,4^k` whose stationary noise cost
        :math:`\tfrac12 E\langle z, (H + 2\lambda_k W)^{-1}W z\rangle_W` is at most
        :data:`NOISE_SHARE` of the accepted cost's excess over the noise floor (module
        docstring); 0 without noise."""
        if not float(np.sum(np.asarray(sigma, dtype=float) ** 2)) > 0:
            return 0.0
        floor = self.cost.noise_moments(self.grid, sigma)[0]
        budget = NOISE_SHARE * max(state["cost"] - floor, 0.0)
        z = self._noise_samples(state, sigma, eps)
        for k in range(NOISE_GRID):
            lk = lam * NOISE_FACTOR**k
            d = self._solve_many(jac, z, 2.0 * lk)
            cost = -0.5 * float(np.mean([self._ip(zi, di) for zi, di in zip(z, d, strict=True)]))
            if cost <= budget:
                return lk
        return lk

    def _step(
        self, state: LawState, jac: Any, g: np.ndarray, lam: float, sigma: np.ndarray, eps: float
    ) -> dict[str, Any]:
        """The candidate's entries: the direction at the λ chosen (module docstring), its scale
        in the trust region, the prediction."""
        lam = max(lam, self._noise_damping(state, jac, lam, sigma, eps))
        du = self._solve_many(jac, g[None], lam)[0]
        alpha, size, limit = 1.0, float(np.max(np.abs(du))), self.step_limit(state)
        if size > limit:  # the trust region scales the step, not clips it
            alpha = limit / size
        return {
            "d": du,
            "alpha": alpha,
            "predicted": self._predicted(g, du, lam, alpha),
            "lam_used": lam,
        }

    def _model_gradient(self, jac: Any, state: LawState) -> np.ndarray:
        r"""The model's gradient at the accepted trial,
        :math:`g_m = \Gamma_u + W^{-1}G_m^\top W\Gamma_y` (on the support)."""
        W = self.grid.weights[:, None]
        y = state["y"]
        gy = self.cost.grad_y(self.grid, state.u, y)
        return self.project(self.cost.grad_u(self.grid, state.u, y) + jac.vjp(W * gy) / W)

    def _disagreement(self, g: np.ndarray, gm: np.ndarray) -> float:
        r""":math:`\|g - g_m\|_W / \|g\|_W`."""
        norm = np.sqrt(self._ip(g, g))
        return float(np.sqrt(self._ip(g - gm, g - gm)) / norm) if norm > 0 else 0.0

    def _curvature_gap(self, jac: Any, p: np.ndarray, w: np.ndarray) -> float:
        r"""How far the model's curvature along the probe p is from the measured one:
        :math:`|\langle Gp, H_y Gp\rangle - \langle w, H_y w\rangle| / \langle p, p\rangle`,
        w the plant's answer (the part of the curvature the output carries)."""
        gp = jac.jvp(p)
        pp = self._ip(p, p)
        if not pp > 0:
            return 0.0
        hy = self.cost.hess_y
        return abs(self._ip(gp, hy(gp)) - self._ip(w, hy(w))) / pp

    # -- the stages ----------------------------------------------------------------------------
    def update(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        if state.stage == "nominal":
            return self._nominal(state, trial)
        if state.stage == "probe":
            return self._probe(state, trial)
        return self._judge(state, trial)

    def _nominal(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        # L-BFGS's nominal stage; the accepted input's own start is the reference from now on
        new, outcome = super().update(state, trial)
        return new.evolve(data={"x": self.model.measured_start(trial)}), outcome

    def _probe(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        jac = self._jacobians(state.u, state["x"])
        y = self._referred(self.measured(state, trial), trial, state, jac)
        sigma = self.noise_of(trial, y)
        gy = self.cost.grad_y(self.grid, state.u, state["y"])
        eps = self._probe_eps(state, gy)
        dy = y - state["y"]
        g = self.project(self.cost.grad_u(self.grid, state.u, state["y"]) + reverse(dy) / eps)
        lam = state["lam"]
        kappa = 1.0 / self._first_step(gy, dy, g, state["cost"], eps)  # measured along p
        if lam is None:  # τκ, raised by what the model gets wrong of the curvature along p
            lam = TAU * kappa + self._curvature_gap(jac, reverse(gy), dy / eps)
        g_model = self._model_gradient(jac, state)
        disagreement = self._disagreement(g, g_model)
        # while the two disagree, the gradient the plant confirmed last goes first
        source = state["accepted_source"] if disagreement >= DISAGREE else "measured"
        step = self._step(state, jac, g_model if source == "model" else g, lam, sigma, eps)
        gain = self._probe_gain(dy, gy, eps, sigma)
        return self.advance(
            state,
            Outcome(
                "probe",
                info={
                    "eps": eps,
                    "lam": step["lam_used"],
                    "curvature": kappa,
                    "disagreement": disagreement,
                },
            ),
            stage="candidate",
            data={
                "g": g,
                **step,
                "lam": lam,
                "eps": eps,
                "disagreement": disagreement,
                "g_model": g_model,
                "source": source,
                "switched": False,
                "probe_gain": gain if gain > 0 else state["probe_gain"],
                "noise": sigma,
            },
        )

    def _judge(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        raw = self.measured(state, trial)
        y = self._referred(raw, trial, state, self._jacobians(state.u, state["x"]))
        sigma = self.noise_of(trial, y)
        candidate = self._candidate(state)
        value = self.cost.value(self.grid, candidate, y).total
        # how much the trial's own start moved its cost (the referral's size)
        start_effect = abs(self.cost.value(self.grid, candidate, raw).total - value)
        tol = self._tolerance(state, candidate, y, value, sigma)
        if value > state["cost"] + tol:
            return self._reject(state, value, sigma)
        lam = state["lam"]
        predicted = state["predicted"]
        if self.damping is None and predicted is not None and predicted > tol:
            rho = (state["cost"] - value) / predicted
            lam = lam * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
        x = self.model.measured_start(trial)
        return self.advance(
            state,
            Outcome(
                "nominal",
                updated=True,
                info={
                    **({"tolerance": tol} if tol > 0 else {}),
                    "source": state["source"],
                    "start_effect": start_effect,
                },
            ),
            u=candidate,
            iteration=state.iteration + 1,
            stage="probe",
            data={
                "prev_u": state.u,
                "y": raw,  # accepted: its own start is the reference from now on
                "x": x,
                "cost": self.cost.value(self.grid, candidate, raw).total,
                "rejections": 0,
                "noise": sigma,
                "lam": lam,
                "nu": 2.0,
                "accepted_source": state["source"],
            },
        )

    def _reject(
        self, state: LawState, value: float | None, sigma: np.ndarray, cap: float | None = None
    ) -> tuple[LawState, Outcome]:
        """A failed candidate: λ ← νλ, ν ← 2ν and the direction solved again at the same
        measured gradient; a restart (the accepted input measured again) after
        ``max_rejections`` in a row."""
        lam = state["lam"] if self.damping is not None else state["lam"] * state["nu"]
        nu = 2.0 * state["nu"]
        switch = (  # a rise in cost, not an unsafe trial (that is a step too long)
            value is not None
            and not state["switched"]
            and state["g_model"] is not None
            and state["disagreement"] is not None
            and state["disagreement"] >= DISAGREE
        )
        if switch:  # the plant decides which gradient to believe: the other one, at the same λ
            lam, nu = state["lam"], state["nu"]
        if state["rejections"] + 1 >= self.max_rejections:
            new, outcome = super()._reject(state, value, sigma, cap)
            return new.evolve(data={"lam": lam, "nu": nu}), outcome
        capped = state if cap is None else state.evolve(data={"step_cap": cap})
        jac = self._jacobians(state.u, state["x"])
        source = state["source"]
        if switch:
            source = "model" if source == "measured" else "measured"
        g = state["g_model"] if source == "model" else state["g"]
        data: dict[str, Any] = {
            "rejected": state["rejected"] + 1,
            "rejections": state["rejections"] + 1,
            "noise": sigma,
            "lam": lam,
            "nu": nu,
            "source": source,
            "switched": state["switched"] or switch,
            **self._step(capped, jac, g, lam, sigma, state["eps"]),
        }
        if cap is not None:
            data["step_cap"] = cap
        return self.advance(state, Outcome("rejected"), data=data)

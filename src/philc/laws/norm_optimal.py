r"""Norm-optimal ILC (Amann–Owens) on the lifted linearisation of a model.

Each update solves, with :math:`G` the model's linearisation along the current input,

.. math::

    \Delta u = \arg\min_{\Delta u}\; \Gamma\big(u + \Delta u,\; y + G\Delta u\big)
               + \tfrac{r}{2}\|\Delta u\|^2,

exactly for the quadratic costs of :mod:`philc.costs.terms`:
:math:`(G^\top W H_y G + W H_u + r W)\,\Delta u = -(G^\top W \Gamma_y + W \Gamma_u)`, W the
trapezoid weights, :math:`H_y, H_u` the cost's (constant) Hessians. For the tracking cost this
is Amann–Owens NOILC with error weight 1 and input-change weight r:
:math:`u^{(k+1)} = u^{(k)} + (G^* G + r)^{-1} G^* e^{(k)}`. One trial per update.

Two solvers, both on the model's linearisation along the current input:

* ``"direct"`` (default): the exact minimiser by one factorisation of the problem's KKT
  system in the states and inputs (:func:`philc.quadratic_step.minimize_linearized`, from the
  model's step Jacobians, :func:`philc.linearize.step_jacobians`; no dense G is formed). On
  the paper's arm, tracking at dt = 0.01 s (802 unknowns), an update took 5.0 ms where CG to
  ``rtol = 1e-8`` took 23.7 ms (``benchmarks/bench_noilc.py``; a time-symmetry cost 19.7 ms
  against 39.6 ms).
* ``"cg"``: conjugate gradients on products with G and Gᵀ (:func:`philc.linearize.linearization`),
  matrix-free, stopped at ``rtol`` or ``maxiter`` (a capped solve is a valid, shorter step). CG
  starts from zero: a warm start from the previous step changed the 200-period tracking cost
  by under 0.3 % and no solve stopped before ``maxiter`` with it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, cast

import numpy as np

from .. import _validate as v
from ..costs import Cost
from ..errors import InvalidArgumentError, SimulationError
from ..params import Param, integer, number, text
from ..signals import TimeGrid
from . import keys
from .base import Law, LawState, Outcome, Request

if TYPE_CHECKING:  # JAX and SciPy load when a law is built, not when its kind is validated
    from ..systems.porthamiltonian import PortHamiltonianSystem

__all__ = ["NormOptimalLaw"]


class NormOptimalLaw(Law):
    """Norm-optimal ILC (Amann–Owens) on the model's linearisation: an exact solve, or CG.

    Parameters
    ----------
    cost, grid
        As for every law.
    model : PortHamiltonianSystem or MujocoModel
        The model whose linearisation is used (it need not be the plant); an MJCF
        (:class:`philc.plants.MujocoModel`) with the direct solver only.
    input_weight : float
        r > 0, the weight of the input change :math:`\\tfrac r2\\|\\Delta u\\|^2`.
    x0 : array_like (n,), optional
        The model's initial state when the trial does not report one.
    rtol : float
        Relative tolerance of the CG solve (``solver = "cg"``).
    maxiter : int
        CG iterations at most (each costs one JVP and one VJP of the model).
    solver : {"direct", "cg"}
        The exact sparse solve, or conjugate gradients.
    bounds : (lower, upper), optional
        Box limits; every update is projected onto the box.
    support : int, optional
        Nonzero input only on the first ``support`` nodes (the observation tail): the solve
        holds the change at zero beyond.

    Examples
    --------
    >>> grid = philc.TimeGrid(L=2.0, dt=0.01)
    >>> cost = philc.Cost(philc.Tracking(0.25 * np.sin(np.pi * grid.t / 2.0)[:, None] ** 2))
    >>> plant = philc.SimulatedPlant(philc.mass_spring_damper(1.0, 4.0, 3.0), grid)
    >>> law = NormOptimalLaw(cost, grid, philc.mass_spring_damper(1.0, 4.0, 3.0), input_weight=1e-4)
    >>> history = philc.run_repetitive(plant, law, cost, 30, b=0.01)
    >>> f"{history.nominal_costs[0]:.3g} -> {history.final_cost:.3g}"
    '0.0234 -> 4.1e-07'
    """

    trials_per_update = 1
    config_kind = "norm-optimal"
    config_params = {
        "input_weight": Param(
            1e-4, "r > 0, the weight of the input change", number(positive=True), "float"
        ),
        "solver": Param(
            "direct",
            '"direct" (the exact minimiser, one sparse factorisation) or "cg" (matrix-free '
            "conjugate gradients to rtol or maxiter)",
            text(("direct", "cg")),
            "str",
        ),
        "rtol": Param(
            1e-8,
            'relative tolerance of the CG solve (solver = "cg")',
            number(positive=True),
            "float",
        ),
        "maxiter": Param(
            200, 'CG iterations at most per update (solver = "cg")', integer(1), "int"
        ),
        "model": keys.MODEL,
        "bounds": keys.BOUNDS,
    }

    @classmethod
    def from_config(cls, params: dict, context: Any) -> NormOptimalLaw:
        return cls(
            context.cost,
            context.grid,
            context.model,
            params["input_weight"],
            context.x0,
            params["rtol"],
            params["maxiter"],
            solver=params["solver"],
            bounds=keys.box(params),
            support=context.support,
        )

    def __init__(
        self,
        cost: Cost,
        grid: TimeGrid,
        model: object,
        input_weight: float,
        x0: object | None = None,
        rtol: float = 1e-8,
        maxiter: int = 200,
        *,
        solver: str = "direct",
        bounds: tuple | None = None,
        support: int | None = None,
    ) -> None:
        import scipy.sparse as sp

        from ..quadratic_step import node_blocks
        from .models import law_model, support_penalty

        super().__init__(cost, grid, bounds=bounds, support=support)
        self.law_model = law_model(model, x0)
        self.model, self.x0 = self.law_model.model, self.law_model.x0
        self.r = v.positive("input_weight", input_weight)
        self.rtol = v.positive("rtol", rtol)
        self.maxiter = v.positive_int("maxiter", maxiter)
        if solver not in ("direct", "cg"):
            raise InvalidArgumentError(f'`solver` must be "direct" or "cg"; got {solver!r}')
        if solver == "cg" and self.law_model.is_mujoco:
            raise InvalidArgumentError(
                '`solver = "cg"` needs a JAX model (products with G by JAX); an MJCF model '
                'takes solver = "direct"'
            )
        self.solver = solver
        if solver == "direct":  # the quadratic's constant Hessians, W H_y and W H_u + r W
            m = self.model.n_inputs
            hy, hu = cost.hess_matrices(grid.n_nodes, m)
            w = sp.diags(np.repeat(grid.weights, m))
            S = w @ hu + self.r * w
            penalty = support_penalty(grid, m, support)  # δu = 0 off the support
            self._hessians = (w @ hy, S if penalty is None else S + penalty)
            self._blocks = node_blocks(*self._hessians, grid.n_nodes, m)  # split once

    def initial_data(self, u0: np.ndarray) -> dict:
        self.law_model.check_channels(u0)
        return {"cg_iterations": 0, "cg_converged": True}

    def request(self, state: LawState) -> Request:
        return Request(state.u.copy(), "nominal")

    def solve(self, state: LawState, trial: object) -> tuple[np.ndarray, int, bool]:
        r"""The update :math:`\Delta u` for a measured nominal trial, CG's iterations (0 for
        the direct solve) and whether the solve met its tolerance (a capped CG solve is a
        valid, shorter step)."""
        y = self.measured(state, trial)
        x0 = self.law_model.start(trial)
        if self.solver == "direct":
            return self._solve_direct(state.u, y, x0), 0, True
        return self._solve_cg(state.u, y, x0)

    def _solve_direct(self, u: np.ndarray, y: np.ndarray, x0: np.ndarray) -> np.ndarray:
        from ..quadratic_step import minimize_linearized

        g, c = self.grid, self.cost
        P, S = self._hessians
        jac = self.law_model.jacobians(g, u, x0)  # along the model's own trajectory from x0
        W = g.weights[:, None]
        return minimize_linearized(
            jac, P, S, W * c.grad_y(g, u, y), W * c.grad_u(g, u, y), blocks=self._blocks
        )

    def _solve_cg(
        self, u: np.ndarray, y: np.ndarray, x0: np.ndarray
    ) -> tuple[np.ndarray, int, bool]:
        from scipy.sparse.linalg import LinearOperator, cg

        from .. import linearize

        g = self.grid
        shape = u.shape
        W = g.weights[:, None]
        c = self.cost
        lin = linearize.linearization(cast("PortHamiltonianSystem", self.model), g, x0, u)

        def apply(du: np.ndarray) -> np.ndarray:
            return lin.vjp(W * c.hess_y(lin.jvp(du))) + W * (c.hess_u(du) + self.r * du)

        def matvec(flat: np.ndarray) -> np.ndarray:  # on the support; the identity off it
            du = flat.reshape(shape)
            on = self.project(du)
            return (self.project(apply(on)) + (du - on)).ravel()

        rhs = -self.project(lin.vjp(W * c.grad_y(g, u, y)) + W * c.grad_u(g, u, y))
        count = [0]

        def counter(_: np.ndarray) -> None:
            count[0] += 1

        op = LinearOperator((u.size, u.size), matvec=matvec, dtype=np.float64)
        sol, info = cg(
            op, rhs.ravel(), rtol=self.rtol, atol=0.0, maxiter=self.maxiter, callback=counter
        )
        if info < 0:
            raise SimulationError(f"norm-optimal ILC: conjugate gradients broke down (info {info})")
        return sol.reshape(shape), count[0], info == 0

    def update(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        du, iterations, converged = self.solve(state, trial)
        info = {"cg_iterations": iterations, "cg_converged": converged}
        return self.advance(
            state,
            Outcome("nominal", updated=True, info=info),
            u=self.project(state.u + du),
            iteration=state.iteration + 1,
            data=info,
        )

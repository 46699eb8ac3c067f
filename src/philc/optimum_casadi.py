r"""A second, independent optimiser for the two-link arm: CasADi + IPOPT, direct multiple shooting.

Decision variables are the states :math:`x_k` and inputs :math:`u_k` at every node; the
constraints :math:`x_{k+1} = \Phi_{RK4}(x_k, u_k, u_{k+1})` are one RK4 step of the closed-loop
arm with the input linearly interpolated (philc's convention), written here again in CasADi
symbols from M(q), D, K_P, K_D — not from philc's JAX Hamiltonian — so that it checks the model
as well as the optimiser. The cost is the same trapezoid-rule sum as :mod:`philc.costs.terms`.
Needs the optional dependency ``casadi`` (``pip install philc[casadi]``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .costs import Cost, InputEnergy, TimeSymmetry, Tracking, ViaPoints
from .errors import InvalidArgumentError, MissingDependencyError
from .signals import TimeGrid
from .systems.arm import TwoLinkArm

__all__ = ["solve_optimum_casadi"]


def _arm_rhs(ca, arm: TwoLinkArm):  # noqa: ANN001, ANN202
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 2)
    q, p = x[:2], x[2:]
    c = ca.cos(q[1])
    M = ca.vertcat(
        ca.horzcat(arm.b1 + arm.b2 + 2 * arm.b3 * c, arm.b2 + arm.b3 * c),
        ca.horzcat(arm.b2 + arm.b3 * c, arm.b2),
    )
    kinetic = 0.5 * ca.mtimes([p.T, ca.inv(M), p])
    H = kinetic + 0.5 * (arm.KP[0] * q[0] ** 2 + arm.KP[1] * q[1] ** 2) - ca.dot(q, u)
    dH = ca.gradient(H, x)
    damping = [arm.friction[0] + arm.KD[0], arm.friction[1] + arm.KD[1]]
    qdot = dH[2:]
    pdot = -dH[:2] - ca.vertcat(damping[0] * qdot[0], damping[1] * qdot[1])
    return ca.Function("f", [x, u], [ca.vertcat(qdot, pdot)])


def solve_optimum_casadi(
    arm: TwoLinkArm,
    grid: TimeGrid,
    cost: Cost,
    x0: object | None = None,
    u0: np.ndarray | None = None,
    *,
    tol: float = 1e-10,
    max_iter: int = 500,
    verbose: bool = False,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Solve the learning problem on the arm with IPOPT; return (u, y, cost).

    Parameters
    ----------
    arm : TwoLinkArm
    grid : TimeGrid
    cost : Cost
        Made of philc's four term types.
    x0 : array_like (4,), optional
    u0 : ndarray (N + 1, 2), optional
        Initial guess of the input (the states are initialised by simulating it).
    tol, max_iter
        IPOPT options.
    """
    try:
        import casadi as ca
    except ImportError as exc:  # pragma: no cover - exercised only without casadi
        raise MissingDependencyError(
            "CasADi is not installed: pip install 'philc[casadi]'"
        ) from exc
    N, h = grid.n_steps, grid.dt
    f = _arm_rhs(ca, arm)
    xk, u0s, u1s = ca.SX.sym("xk", 4), ca.SX.sym("u0", 2), ca.SX.sym("u1", 2)
    um = 0.5 * (u0s + u1s)
    k1 = f(xk, u0s)
    k2 = f(xk + 0.5 * h * k1, um)
    k3 = f(xk + 0.5 * h * k2, um)
    k4 = f(xk + h * k3, u1s)
    step = ca.Function("rk4", [xk, u0s, u1s], [xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)]).map(N)

    opti = ca.Opti()
    X = opti.variable(4, N + 1)
    U = opti.variable(2, N + 1)
    start = np.zeros(4) if x0 is None else np.asarray(x0, dtype=float)
    opti.subject_to(X[:, 0] == start)
    opti.subject_to(X[:, 1:] == step(X[:, :-1], U[:, :-1], U[:, 1:]))
    w = ca.DM(grid.weights).T
    Y = X[:2, :]
    total: Any = 0
    for term in cost.terms:
        if isinstance(term, Tracking):
            e = Y - ca.DM(np.asarray(term.reference).T)
            total += 0.5 * term.weight * ca.sum2(w * ca.sum1(e**2))
        elif isinstance(term, ViaPoints):
            F2 = ca.DM((np.asarray(term.window) ** 2)[None, :])
            e = Y - ca.DM(np.asarray(term.reference).T)
            total += 0.5 * term.weight * ca.sum2(w * F2 * ca.sum1(e**2))
        elif isinstance(term, TimeSymmetry):
            e = Y - Y[:, list(range(N, -1, -1))]
            total += 0.5 * term.weight * ca.sum2(w * ca.sum1(e**2))
        elif isinstance(term, InputEnergy):
            total += 0.5 * term.weight * ca.sum2(w * ca.sum1(U**2))
        else:
            raise InvalidArgumentError(
                f"CasADi transcription knows no cost term {type(term).__name__}"
            )
    opti.minimize(total)
    if u0 is not None:
        from .simulation import simulate

        opti.set_initial(U, np.asarray(u0).T)
        opti.set_initial(X, simulate(arm.closed_loop(), grid, u0, start).x.T)
    opti.solver(
        "ipopt",
        {"print_time": verbose},
        {"tol": tol, "max_iter": max_iter, "print_level": 5 if verbose else 0, "sb": "yes"},
    )
    sol = opti.solve()
    u = np.asarray(sol.value(U)).T
    return u, np.asarray(sol.value(Y)).T, float(sol.value(total))

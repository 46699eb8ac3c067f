"""What learning reaches, as measured figures: the numbers the docs quote for the tail, the
third-party reacher and L-BFGS's acceptance of the start-state spread.

The tests assert the properties behind these figures (Δt exactly 0 over the second half of
the run with the tail and not without it; more than 1e4 on the reacher; fewer rejections with
the spread than without, and no worse a learned cost); the figures themselves are one run's,
printed here side by side so that a change shows as a changed row:

* rest-to-rest reference, the paper's law (K = 120, ε = 1, b = 0.05), 200 periods, with the
  observation tail (T = 2 s, w = 1) and without: the final cost, the first period from which
  every wait is ≤ 0.05 s and the first from which every wait is 0; Δt∞ without the tail;
* optimal control, L-BFGS + tail (K0 = 2, ε = 0.1, b = 0.02), 100 periods: the cost over the
  CasADi/IPOPT optimum at periods 30 and 100, the rejected trials;
* gymnasium's reacher.xml (docs/blackbox.md), the paper's law, 200 periods: first and final
  cost, the ratio, the rises and the worst rise over the best so far;
* the paper's tracking problem, L-BFGS without noise, 200 periods, with ``noise_tolerance``
  2 (default) and 0: rejected share, learned cost, the first period 1000x below the first.

Run: ``python benchmarks/bench_learning.py`` (about 30 s on 2 cores).
"""

from __future__ import annotations

import time
from importlib import resources

import numpy as np

import philc
from philc.config import RunSpec
from philc.engine.runner import run_spec
from philc.experiments import optimal_problem, tracking_problem, tracking_reference
from philc.experiments.reproduce import paper_config_path
from philc.laws import LBFGSLaw
from philc.tail import ObservationTail, extend

TAIL = ObservationTail(duration=2.0, weight=1.0)


def _from(h: philc.History, level: float) -> int | None:
    """First period from which every nominal period's wait is <= level (None: never)."""
    nominal = h.nominal
    dts = np.array([r.delta_t for r in nominal])
    return next((r.index for k, r in enumerate(nominal) if np.all(dts[k:] <= level)), None)


def tail_rows() -> list[tuple[str, str]]:
    p = tracking_problem(variant="rest-to-rest")
    ext, cost, support = extend(p.cost, p.grid, TAIL)
    plant = philc.SimulatedPlant(p.arm.closed_loop(), ext)
    law = philc.VariationalSymmetryLaw(cost, ext, 120.0, eps=1.0, support=support)
    h = philc.run_repetitive(plant, law, cost, 200, 0.05)
    law = philc.VariationalSymmetryLaw(p.cost, p.grid, 120.0, eps=1.0)
    plain = philc.run_repetitive(
        philc.SimulatedPlant(p.arm.closed_loop(), p.grid), law, p.cost, 200, 0.05
    )
    return [
        (
            "rest-to-rest, paper's law + tail, 200 periods",
            f"cost {h.final_cost:.4g}; Δt <= 0.05 s from period {_from(h, 0.05)}, 0 from "
            f"period {_from(h, 0.0)}; monotone: {bool(np.all(np.diff(h.nominal_costs) < 0))}",
        ),
        (
            "rest-to-rest, paper's law without tail",
            f"Δt∞ {np.median(np.asarray(plain.delta_t)[-10:]):.4g} s (median of the last 10)",
        ),
    ]


def optimal_row() -> tuple[str, str]:
    from philc.optimum_casadi import solve_optimum_casadi

    p = optimal_problem()
    _, _, optimum = solve_optimum_casadi(p.arm, p.grid, p.cost)
    ext, cost, support = extend(p.cost, p.grid, TAIL)
    plant = philc.SimulatedPlant(p.arm.closed_loop(), ext)
    h = philc.run_repetitive(
        plant, LBFGSLaw(cost, ext, 2.0, eps=0.1, support=support), cost, 100, 0.02
    )
    ratio = {r.index: (r.cost - r.parts["tail"]) / optimum for r in h.nominal}
    by30 = min(v for k, v in ratio.items() if k <= 30)
    return (
        "optimal control, L-BFGS + tail, 100 periods",
        f"{by30:.5g} x optimum by period 30, {ratio[max(ratio)]:.5g} x at period 100; "
        f"{h.kinds.count('rejected')} rejected",
    )


def reacher_row() -> tuple[str, str]:
    from philc.plants.mujoco_plant import MujocoPlant

    path = str(resources.files("gymnasium").joinpath("envs/mujoco/assets/reacher.xml"))
    g = philc.TimeGrid(4.0, 0.01)
    plant = MujocoPlant(
        path, g, [0, 1], ["joint0", "joint1"], (20.0, 10.0), (12.0, 3.5), substeps=10
    )
    cost = philc.Cost(philc.Tracking(tracking_reference(g.t, 4.0, "rest-to-rest")))
    h = philc.run_repetitive(plant, philc.VariationalSymmetryLaw(cost, g, 120.0), cost, 200, 0.05)
    c = np.asarray(h.nominal_costs)
    best = np.minimum.accumulate(c)
    return (
        "gymnasium reacher, paper's law, 200 periods",
        f"{c[0]:.5g} -> {c[-1]:.3g} ({c[0] / c[-1]:.3g} x); {int(np.sum(np.diff(c) > 0))} rises, "
        f"the worst {np.max(c[1:] / best[:-1]):.3g} x the best so far; "
        f"{sum(int(r.saturated.sum()) for r in h.records)} saturated samples",
    )


def spread_rows() -> list[tuple[str, str]]:
    d = RunSpec.from_toml(paper_config_path("tracking")).to_dict()
    d["scheduler"]["periods"] = 200
    rows = []
    for tol in (2.0, 0.0):
        d["law"] = {"kind": "lbfgs", "noise_tolerance": tol}
        h = run_spec(RunSpec.from_dict(d), progress=False)
        c0 = h.nominal_costs[0]
        first = next((r.index for r in h.nominal if r.cost <= c0 / 1000), None)
        rows.append(
            (
                f"paper tracking, L-BFGS, noise_tolerance = {tol:g}",
                f"{100 * np.mean([k == 'rejected' for k in h.kinds]):.1f} % rejected; learned "
                f"{h.learned.cost:.3g}; 1000x by period {first}",
            )
        )
    return rows


def main() -> None:
    t = time.perf_counter()
    rows = [*tail_rows(), optimal_row(), reacher_row(), *spread_rows()]
    width = max(len(name) for name, _ in rows)
    print(f"{'case':<{width}}  measured")
    for name, text in rows:
        print(f"{name:<{width}}  {text}")
    print(f"\n({time.perf_counter() - t:.0f} s)")


if __name__ == "__main__":
    main()

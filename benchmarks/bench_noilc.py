"""Norm-optimal ILC's inner solve: products with G and Gᵀ from one-shot JVP/VJP (each integrates
the nominal trajectory again) against a linearisation computed once per update, on the paper's
arm (4 s at 1 ms), side by side in one run; then one whole update (``NormOptimalLaw.solve``) with
the direct sparse solve against CG (rtol 1e-8, the default) on the paper's tracking and optimal
problems at dt = 10 ms and 1 ms; then the step Jacobians the direct solve needs, in compiled
C against XLA's ``jacfwd`` of the step. Medians of ``--repeats`` calls.

    .venv/bin/python benchmarks/bench_noilc.py [--repeats 20]
"""

from __future__ import annotations

import argparse

import numpy as np
from _timing import median_ms  # benchmarks/_timing.py (the script's folder)

import philc
from philc import linearize


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    grid = philc.TimeGrid(4.0, 1e-3)
    system = philc.TwoLinkArm().closed_loop()
    x0 = np.zeros(4)
    u = np.stack([10 * np.sin(grid.t), 5 * np.cos(grid.t)], -1)
    d = np.stack([np.cos(3 * grid.t), np.sin(2 * grid.t)], -1)
    lin = linearize.linearization(system, grid, x0, u)
    r = args.repeats
    primal = median_ms(lambda: linearize.output(system, grid, x0, u), r)
    once = median_ms(lambda: linearize.linearization(system, grid, x0, u), r)
    old_j = median_ms(lambda: linearize.jvp(system, grid, x0, u, d), r)
    old_v = median_ms(lambda: linearize.vjp(system, grid, x0, u, d), r)
    new_j = median_ms(lambda: lin.jvp(d), r)
    new_v = median_ms(lambda: lin.vjp(d), r)
    diff = max(
        np.max(np.abs(lin.jvp(d) - linearize.jvp(system, grid, x0, u, d))),
        np.max(np.abs(lin.vjp(d) - linearize.vjp(system, grid, x0, u, d))),
    )
    k = 10  # compare's NOILC: 10 CG iterations per update, plus the right-hand side
    old_update = (k + 1) * old_v + k * old_j
    new_update = once + (k + 1) * new_v + k * new_j
    print(f"one trial (output only)             {primal:8.2f} ms")
    print(f"linearise once                      {once:8.2f} ms")
    print("product        one-shot   linearised   ratio")
    print(f"G v            {old_j:7.2f} ms  {new_j:7.2f} ms   {new_j / old_j:5.2f}")
    print(f"G^T w          {old_v:7.2f} ms  {new_v:7.2f} ms   {new_v / old_v:5.2f}")
    print(
        f"NOILC update ({k} CG its)  {old_update:7.1f} ms  {new_update:7.1f} ms   "
        f"{new_update / old_update:5.2f}"
    )
    print(f"largest difference of the products: {diff:.2e}")
    print()
    print(
        "one NOILC update (r 1e-4)   direct      CG (iterations)    ratio   |du_d - du_cg|/|du_cg|"
    )
    for name in ("tracking", "optimal"):
        for dt in (1e-2, 1e-3):
            direct, cg, its, rel = _update(name, dt, r)
            print(
                f"{name:9s} dt {dt:g} s      {direct:7.1f} ms  {cg:7.1f} ms ({its:3d})   "
                f"{direct / cg:5.2f}   {rel:.1e}"
            )
    _jacobians(r)


def _jacobians(repeats: int) -> None:
    from philc.systems.planar_arm import PlanarArm

    print()
    print("step Jacobians (4 s)        C           XLA        ratio   max rel. difference")
    arm3 = PlanarArm([0.5] * 3, [1.0, 1.1, 1.2], [0.01] * 3, gravity=9.81)
    models = {
        "paper arm": philc.TwoLinkArm().closed_loop(),
        "planar 3 links": arm3.closed_loop([30.0] * 3, [5.0] * 3, gravity_compensation=True),
    }
    for name, system in models.items():
        for dt in (1e-2, 1e-3) if name == "paper arm" else (2e-3,):  # (3 links: stiff at 10 ms)
            grid = philc.TimeGrid(4.0, dt)
            t = grid.t[:, None]
            u = 0.5 * np.sin(2 * np.pi * t / grid.L * np.arange(1, system.n_inputs + 1))
            x = philc.simulate(system, grid, u, np.zeros(system.n_states)).x
            c = median_ms(
                lambda s=system, g=grid, x=x, u=u: linearize.step_jacobians(s, g, x, u), repeats
            )
            xla = median_ms(
                lambda s=system, g=grid, x=x, u=u: linearize._step_jacobians_xla(s, g, x, u),
                repeats,
            )
            a = linearize.step_jacobians(system, grid, x, u)
            b = linearize._step_jacobians_xla(system, grid, x, u)
            rel = max(
                np.max(np.abs(getattr(a, k) - getattr(b, k))) / np.max(np.abs(getattr(b, k)))
                for k in ("A", "B0", "B1", "C", "D")
                if np.any(getattr(b, k))  # (the arm's D is zero)
            )
            print(
                f"{name:15s} dt {dt:g} s  {c:7.2f} ms  {xla:7.2f} ms   {c / xla:5.2f}   {rel:.1e}"
            )


def _update(name: str, dt: float, repeats: int) -> tuple[float, float, int, float]:
    from philc.config import RunSpec, build
    from philc.experiments.reproduce import paper_spec

    spec = paper_spec(name)
    raw = spec.to_dict()
    raw["grid"]["dt"] = dt
    steps = {}
    times = {}
    its = 0
    for solver in ("direct", "cg"):
        raw["law"] = {"kind": "norm-optimal", "solver": solver}
        setup = build(RunSpec.from_dict(raw, name, None, spec.base_dir))
        law, grid = setup.law(), setup.grid
        rng = np.random.default_rng(0)
        t = grid.t[:, None]
        u = 0.3 * np.sin(2 * np.pi * t / grid.L * np.array([1.0, 2.0]) + rng.uniform(0, 6, 2))
        y = philc.simulate(law.model, grid, u, law.x0).y
        trial = philc.Trial(0.0, grid.t, u, y)
        state = law.init(u)
        times[solver] = median_ms(
            lambda law=law, state=state, trial=trial: law.solve(state, trial), max(3, repeats // 4)
        )
        steps[solver], n, _ = law.solve(state, trial)
        its = n if solver == "cg" else its
    rel = np.linalg.norm(steps["direct"] - steps["cg"]) / np.linalg.norm(steps["cg"])
    return times["direct"], times["cg"], its, float(rel)


if __name__ == "__main__":
    main()

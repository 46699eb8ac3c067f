"""MuJoCo trials of the paper's arm, side by side in one run: the rollout engine (PD as MuJoCo
actuators, trials in C, momenta from sensors) with each integrator, with the constraint pipeline
forced on (philc skips it for a model that has nothing for it to do), computing M(q) q̇ node by
node (a compiled MjModel, which cannot take the sensors), and the Python engine (PD in Python at
each physics step). Columns: median 4 s trial (0.5 ms physics steps), its ratio
to the first row, a median wait (ū = 0 until ‖x - x*‖ ≤ 0.05) and the largest state difference
from philc's own RK4 simulation at 1 ms.

    .venv/bin/python benchmarks/bench_mujoco.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import philc
from philc.plants import MujocoPlant, mujoco_plant, paper_arm_mjcf

# the last column: whether the constraint pipeline is skipped (the arm has no contacts, limits
# or equality constraints, so philc disables it; "kept" forces it on, for comparison)
ROWS = (
    ("rollout", "RK4", "sensors", "skipped"),
    ("rollout", "RK4", "sensors", "kept"),
    ("rollout", "implicitfast", "sensors", "skipped"),
    ("rollout", "Euler", "sensors", "skipped"),
    ("rollout", "RK4", "per node", "skipped"),
    ("python", "RK4", "per node", "skipped"),
)


def _make(source, grid, arm, integrator, engine):  # noqa: ANN001, ANN202
    return MujocoPlant(
        source,
        grid,
        ["tau1", "tau2"],
        ["theta1", "theta2"],
        arm.KP,
        arm.KD,
        integrator=integrator,
        engine=engine,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    import mujoco

    grid = philc.TimeGrid(4.0, 1e-3)
    u = np.stack([10 * np.sin(grid.t), 5 * np.cos(grid.t)], -1)
    arm = philc.TwoLinkArm()
    ref = philc.simulate(arm.closed_loop(), grid, u, np.zeros(4)).x
    plants = []
    for engine, integrator, momenta, constraints in ROWS:
        source = paper_arm_mjcf()
        if momenta == "per node":
            source = mujoco.MjModel.from_xml_path(str(source))
        free = mujoco_plant.constraint_free
        if constraints == "kept":
            mujoco_plant.constraint_free = lambda m: False
        try:
            plant = _make(source, grid, arm, integrator, engine)
        finally:
            mujoco_plant.constraint_free = free
        sensed = engine == "rollout" and plant._rollout.sensors is not None
        assert sensed == (momenta == "sensors"), (engine, momenta)
        plants.append(plant)
    trial = [[] for _ in ROWS]
    wait = [[] for _ in ROWS]
    err = [0.0 for _ in ROWS]
    for _ in range(args.repeats):  # interleaved, so that a slow spell of the machine hits all
        for i, plant in enumerate(plants):
            plant.reset()
            t = time.perf_counter()
            x = plant.run(u).x
            trial[i].append(time.perf_counter() - t)
            t = time.perf_counter()
            plant.rest(0.05, 20.0)
            wait[i].append(time.perf_counter() - t)
            err[i] = float(np.max(np.abs(x - ref)))
    base = np.median(trial[0])
    print(
        f"{'engine':8s} {'integrator':12s} {'momenta':9s} {'constraints':11s} {'4 s trial':>10s} "
        f"{'ratio':>6s} "
        f"{'wait':>9s} {'max |x - x_JAX|':>16s}"
    )
    for i, (engine, integrator, momenta, constraints) in enumerate(ROWS):
        tr = np.median(trial[i])
        print(
            f"{engine:8s} {integrator:12s} {momenta:9s} {constraints:11s} {tr * 1e3:7.1f} ms "
            f"{tr / base:5.2f}x "
            f"{np.median(wait[i]) * 1e3:6.1f} ms {err[i]:16.2e}"
        )
    m = mujoco.MjModel.from_xml_path(str(paper_arm_mjcf()))
    d = mujoco.MjData(m)
    step = {}
    for name in ("RK4", "EULER", "IMPLICITFAST"):
        m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{name}")
        t = time.perf_counter()
        for _ in range(8000):
            mujoco.mj_step(m, d)
        step[name] = (time.perf_counter() - t) / 8000
    print(
        "mj_step alone (Python loop): "
        + ", ".join(f"{k} {v * 1e6:.1f} us" for k, v in step.items())
        + f" -> RK4 floor for 8000 steps: {step['RK4'] * 8000 * 1e3:.0f} ms"
    )


if __name__ == "__main__":
    main()

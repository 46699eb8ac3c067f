"""MuJoCo trials of the paper's arm, side by side in one run: the rollout engine (PD as MuJoCo
actuators, trials in C, momenta from sensors) with each integrator, the rollout engine computing
M(q) q̇ node by node (a compiled MjModel, which cannot take the sensors), and the Python engine
(PD in Python at each physics step). Columns: median 4 s trial (0.5 ms physics steps), its ratio
to the first row, a median wait (ū = 0 until ‖x - x*‖ ≤ 0.05) and the largest state difference
from philc's own RK4 simulation at 1 ms.

    .venv/bin/python benchmarks/bench_mujoco.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import philc
from philc.plants import MujocoPlant, paper_arm_mjcf

ROWS = (
    ("rollout", "RK4", "sensors"),
    ("rollout", "implicitfast", "sensors"),
    ("rollout", "Euler", "sensors"),
    ("rollout", "RK4", "per node"),
    ("python", "RK4", "per node"),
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
    for engine, integrator, momenta in ROWS:
        source = paper_arm_mjcf()
        if momenta == "per node":
            source = mujoco.MjModel.from_xml_path(str(source))
        plant = MujocoPlant(
            source,
            grid,
            ["tau1", "tau2"],
            ["theta1", "theta2"],
            arm.KP,
            arm.KD,
            integrator=integrator,
            engine=engine,
        )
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
        f"{'engine':8s} {'integrator':12s} {'momenta':9s} {'4 s trial':>10s} {'ratio':>6s} "
        f"{'wait':>9s} {'max |x - x_JAX|':>16s}"
    )
    for i, (engine, integrator, momenta) in enumerate(ROWS):
        tr = np.median(trial[i])
        print(
            f"{engine:8s} {integrator:12s} {momenta:9s} {tr * 1e3:7.1f} ms {tr / base:5.2f}x "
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

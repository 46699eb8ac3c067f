"""MuJoCo trials: the rollout engine (PD as MuJoCo actuators, trials in C) against the Python
engine (PD in Python at each physics step), on the paper's arm, side by side in one run.

    .venv/bin/python benchmarks/bench_mujoco.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import philc
from philc.plants import MujocoPlant, paper_arm_mjcf


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    import mujoco

    grid = philc.TimeGrid(4.0, 1e-3)
    u = np.stack([10 * np.sin(grid.t), 5 * np.cos(grid.t)], -1)
    arm = philc.TwoLinkArm()
    ref = philc.simulate(arm.closed_loop(), grid, u, np.zeros(4)).x
    rows = []
    for engine in ("rollout", "python"):
        plant = MujocoPlant(
            paper_arm_mjcf(),
            grid,
            ["tau1", "tau2"],
            ["theta1", "theta2"],
            arm.KP,
            arm.KD,
            engine=engine,
        )
        trial, wait, err = [], [], 0.0
        for _ in range(args.repeats):
            plant.reset()
            t = time.perf_counter()
            x = plant.run(u).x
            trial.append(time.perf_counter() - t)
            t = time.perf_counter()
            plant.rest(0.05, 20.0)
            wait.append(time.perf_counter() - t)
            err = float(np.max(np.abs(x - ref)))
        rows.append((engine, np.median(trial), np.median(wait), err))
    m = mujoco.MjModel.from_xml_path(str(paper_arm_mjcf()))
    d = mujoco.MjData(m)
    step = {}
    for name in ("RK4", "EULER", "IMPLICITFAST"):
        m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{name}")
        t = time.perf_counter()
        for _ in range(8000):
            mujoco.mj_step(m, d)
        step[name] = (time.perf_counter() - t) / 8000
    base = rows[0][1]
    print(
        f"{'engine':10s} {'4 s trial':>10s} {'vs rollout':>10s} {'wait':>9s} {'max |x - x_JAX|':>16s}"
    )
    for engine, tr, wt, err in rows:
        print(f"{engine:10s} {tr * 1e3:8.1f} ms {tr / base:9.2f}x {wt * 1e3:6.1f} ms {err:16.2e}")
    print(
        "mj_step alone (Python loop): "
        + ", ".join(f"{k} {v * 1e6:.1f} us" for k, v in step.items())
        + f" -> RK4 floor for 8000 steps: {step['RK4'] * 8000 * 1e3:.0f} ms"
    )


if __name__ == "__main__":
    main()

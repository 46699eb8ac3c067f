"""How to linearise an MJCF along a trial: MuJoCo's finite differences against MJX's autodiff.

A model-based law needs, once per update, the Jacobians of every physics step along a trial
(a 3 s trial at 2 ms with 4 substeps has 6 000). Two ways, timed side by side on the same arm,
the same states and controls:

* ``philc.plants.MujocoModel`` (what philc uses): finite differences of MuJoCo's own step,
  2 nv + na + m + 1 perturbed one-step rollouts per physics step, all of a trial in one
  batched ``mujoco.rollout`` call (threads: the CPU count, at most 4; also timed on one);
* MJX (``mujoco-mjx``, MuJoCo in JAX): ``jax.jacfwd`` of a jitted ``mjx.step``, one state
  at a time and vmapped over a batch of states (the compile time reported apart).

Printed per arm: the time per physics step of each, the time of one trial's linearisation,
and the ratio. MJX needs ``pip install mujoco-mjx`` (it pins its own MuJoCo and JAX); without
it its rows say so. Medians of ``--repeat`` runs (default 5).

Run: ``python benchmarks/bench_mjcf_model.py [--repeat R] [--batch B] [ARM ...]``
(ARM: ``paper-arm``, ``pusher`` (gymnasium), or an MJCF path).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from philc.config.plant_kinds import mjcf_path
from philc.experiments.init_robot import inspect_model
from philc.plants import MujocoModel, MujocoPlant
from philc.signals import TimeGrid

ARMS = {"paper-arm": "paper-arm", "pusher": "package:gymnasium/envs/mujoco/assets/pusher.xml"}


def _plant(source: str) -> tuple[MujocoPlant, TimeGrid]:
    init = inspect_model(source)
    grid = TimeGrid(3.0, init.dt)
    plant = MujocoPlant(
        mjcf_path(source),
        grid,
        init.actuators,
        init.joints,
        init.KP,
        init.KD,
        substeps=init.substeps,
        setpoint=init.setpoint,
        gravity_compensation=init.gravity,
    )
    return plant, grid


def finite_differences(source: str, repeat: int) -> dict:
    plant, grid = _plant(source)
    u = 0.1 * np.sin(np.outer(grid.t, np.arange(1, plant.n_inputs + 1)))
    trial = plant.run(u)
    medians = {}
    for threads in (1, None):  # one thread, and the default (the CPU count, at most 4)
        model = MujocoModel(plant, threads=threads)
        times = []
        for _ in range(repeat):
            t = time.perf_counter()
            model.jacobians(grid, u, trial.x[0])
            times.append(time.perf_counter() - t)
        medians[threads] = float(np.median(times))
    steps = grid.n_steps * plant.substeps
    trial_s = medians[None]
    return {
        "steps": steps,
        "trial": trial_s,
        "one_thread": medians[1],
        "per_step": trial_s / steps,
        "plant": plant,
    }


def mjx_times(plant: MujocoPlant, repeat: int, batch: int) -> dict | None:
    try:
        import jax
        from mujoco import mjx
    except ImportError:
        return None
    m = plant.model
    mx = mjx.put_model(m)
    dx = mjx.put_data(m, plant.data)

    def step(qpos, qvel, ctrl):
        return mjx.step(mx, dx.replace(qpos=qpos, qvel=qvel, ctrl=ctrl))

    def flat(qpos, qvel, ctrl):
        d = step(qpos, qvel, ctrl)
        return jax.numpy.concatenate([d.qpos, d.qvel])

    jstep = jax.jit(step)
    jac = jax.jit(jax.jacfwd(flat, argnums=(0, 1, 2)))
    vjac = jax.jit(jax.vmap(jax.jacfwd(flat, argnums=(0, 1, 2))))
    q, v, c = (np.asarray(a) for a in (plant.data.qpos, plant.data.qvel, plant.data.ctrl))
    out = {}
    t = time.perf_counter()
    jax.block_until_ready(jac(q, v, c))
    out["compile"] = time.perf_counter() - t
    for name, fn, args in (
        ("step", jstep, (q, v, c)),
        ("jacfwd", jac, (q, v, c)),
        ("vmapped", vjac, tuple(np.repeat(a[None], batch, axis=0) for a in (q, v, c))),
    ):
        jax.block_until_ready(fn(*args))  # compiled
        times = []
        for _ in range(repeat):
            t = time.perf_counter()
            jax.block_until_ready(fn(*args))
            times.append(time.perf_counter() - t)
        out[name] = float(np.median(times)) / (batch if name == "vmapped" else 1)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("arms", nargs="*", default=list(ARMS))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--batch", type=int, default=256)
    args = ap.parse_args()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs")
    print("| arm | nv | physics steps / trial | FD per step | FD per trial | FD, 1 thread | "
          "MJX step | MJX jacfwd per state | vmapped per state | MJX per trial | MJX / FD |")  # fmt: skip
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for arm in args.arms:
        fd = finite_differences(ARMS.get(arm, arm), args.repeat)
        mj = mjx_times(fd["plant"], args.repeat, args.batch)
        nv = fd["plant"].model.nv
        row = [
            arm,
            str(nv),
            str(fd["steps"]),
            f"{fd['per_step'] * 1e6:.1f} µs",
            f"{fd['trial']:.3f} s",
            f"{fd['one_thread']:.3f} s",
        ]
        if mj is None:
            row += ["not installed"] * 4 + ["–"]
        else:
            best = min(mj["jacfwd"], mj["vmapped"])
            per_trial = best * fd["steps"]
            row += [
                f"{mj['step'] * 1e3:.2f} ms",
                f"{mj['jacfwd'] * 1e3:.2f} ms",
                f"{mj['vmapped'] * 1e3:.3f} ms",
                f"{per_trial:.1f} s",
                f"{per_trial / fd['trial']:.0f}",
            ]
            row[0] += f" (compile {mj['compile']:.0f} s)"
        print("| " + " | ".join(row) + " |", flush=True)


if __name__ == "__main__":
    main()

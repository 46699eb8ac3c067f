"""Speed of one arm trial and of a whole learning run: philc against the usual alternatives.

Prints one table; every row is the median of repeated runs (these machines are shared and
noisy, so compare the ratios, not the absolute numbers). The rows "XLA option off" run in a
fresh process with ``PHILC_XLA_FLAGS=0`` (XLA reads its flags once, at start-up), and the
table says whether the small-while-loop option fired (its trials at least 1.5x faster) and
how far the two trajectories differ. numba (``pip install 'philc[bench]'``) gives the
compiled-code reference: the same RK4 of the same equations, in one loop.

    .venv/bin/python benchmarks/bench_simulate.py [--repeats 15]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import jax
import numpy as np
from scipy.integrate import solve_ivp

import philc
from philc.simulation import _compiled


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def _numpy_arm(arm: philc.TwoLinkArm):
    b1, b2, b3 = arm.b1, arm.b2, arm.b3
    damp = np.array(arm.friction) + np.array(arm.KD)
    kp = np.array(arm.KP)

    def f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        q2, p1, p2 = x[1], x[2], x[3]
        c, s = np.cos(q2), np.sin(q2)
        m11, m12 = b1 + b2 + 2 * b3 * c, b2 + b3 * c
        det = m11 * b2 - m12 * m12
        v = np.array([(b2 * p1 - m12 * p2) / det, (m11 * p2 - m12 * p1) / det])
        dT2 = -0.5 * (-2 * b3 * s * v[0] ** 2 - 2 * b3 * s * v[0] * v[1])
        return np.concatenate([v, -np.array([0.0, dT2]) - kp * x[:2] + u - damp * v])

    return f


def _numpy_rk4(f, grid: philc.TimeGrid, u: np.ndarray, x0: np.ndarray) -> np.ndarray:
    h = grid.dt
    x = np.empty((grid.n_nodes, x0.size))
    x[0] = x0
    for k in range(grid.n_steps):
        um = 0.5 * (u[k] + u[k + 1])
        k1 = f(x[k], u[k])
        k2 = f(x[k] + 0.5 * h * k1, um)
        k3 = f(x[k] + 0.5 * h * k2, um)
        k4 = f(x[k] + h * k3, u[k + 1])
        x[k + 1] = x[k] + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def _numba_rk4(arm: philc.TwoLinkArm):  # noqa: ANN202 - None when numba is not installed
    try:
        import numba
    except ImportError:
        return None
    b1, b2, b3 = arm.b1, arm.b2, arm.b3
    d1, d2 = (f + k for f, k in zip(arm.friction, arm.KD, strict=True))
    k1_, k2_ = arm.KP

    @numba.njit(cache=False, fastmath=False)
    def f(x, u0, u1, out):  # noqa: ANN001, ANN202
        q1, q2, p1, p2 = x[0], x[1], x[2], x[3]
        c, s = np.cos(q2), np.sin(q2)
        m11, m12 = b1 + b2 + 2 * b3 * c, b2 + b3 * c
        det = m11 * b2 - m12 * m12
        v1 = (b2 * p1 - m12 * p2) / det
        v2 = (m11 * p2 - m12 * p1) / det
        dT2 = b3 * s * (v1 * v1 + v1 * v2)
        out[0] = v1
        out[1] = v2
        out[2] = -k1_ * q1 + u0 - d1 * v1
        out[3] = -dT2 - k2_ * q2 + u1 - d2 * v2

    @numba.njit(cache=False, fastmath=False)
    def rk4(u, x0, h):  # noqa: ANN001, ANN202
        n = u.shape[0]
        x = np.empty((n, 4))
        x[0] = x0
        a = np.empty(4)
        b = np.empty(4)
        c = np.empty(4)
        d = np.empty(4)
        tmp = np.empty(4)
        for k in range(n - 1):
            um0 = 0.5 * (u[k, 0] + u[k + 1, 0])
            um1 = 0.5 * (u[k, 1] + u[k + 1, 1])
            f(x[k], u[k, 0], u[k, 1], a)
            tmp[:] = x[k] + 0.5 * h * a
            f(tmp, um0, um1, b)
            tmp[:] = x[k] + 0.5 * h * b
            f(tmp, um0, um1, c)
            tmp[:] = x[k] + h * c
            f(tmp, u[k + 1, 0], u[k + 1, 1], d)
            x[k + 1] = x[k] + h / 6 * (a + 2 * b + 2 * c + d)
        return x

    return rk4


_ONE_TRIAL = """
import sys, time, numpy as np, philc
grid = philc.TimeGrid(4.0, 1e-3)
u = np.stack([np.sin(grid.t), 0.5 * np.cos(2 * grid.t)], axis=1)
system = philc.TwoLinkArm().closed_loop()
x = philc.simulate(system, grid, u, np.zeros(4)).x
times = []
for _ in range(int(sys.argv[2])):
    t = time.perf_counter(); philc.simulate(system, grid, u, np.zeros(4)); times.append(time.perf_counter() - t)
np.save(sys.argv[1], x)
U = np.broadcast_to(u, (256, *u.shape)) * np.linspace(0.5, 1.5, 256)[:, None, None]
philc.simulate_batch(system, grid, U, np.zeros(4))
bt = []
for _ in range(3):
    t = time.perf_counter(); philc.simulate_batch(system, grid, U, np.zeros(4)); bt.append(time.perf_counter() - t)
print(float(np.median(times)), float(np.median(bt)) / 256)
"""


def _trial_in_process(env_flag: str, repeats: int) -> tuple[float, float, np.ndarray]:
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "x.npy")
        env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
        env["PHILC_XLA_FLAGS"] = env_flag
        out = subprocess.run(
            [sys.executable, "-c", _ONE_TRIAL, path, str(repeats)],
            capture_output=True,
            text=True,
            check=True,
            env=env,
        )
        single, per_trial = (float(v) for v in out.stdout.split()[-2:])
        return single, per_trial, np.load(path)


_FULL_RUN = (
    "import time; t = time.perf_counter(); import philc;"
    "from philc.experiments import tracking_problem;"
    "h = tracking_problem().run(200); print(time.perf_counter() - t, h.final_cost)"
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    arm = philc.TwoLinkArm()
    system = arm.closed_loop()
    grid = philc.TimeGrid(4.0, 1e-3)
    u = np.stack([np.sin(grid.t), 0.5 * np.cos(2 * grid.t)], axis=1)
    x0 = np.zeros(4)

    t = time.perf_counter()
    philc.simulate(system, grid, u, x0)
    compile_s = time.perf_counter() - t
    rows: list[tuple[str, float]] = []
    rows.append(
        (
            "philc.simulate, one 4 s trial at 1 ms",
            _median_time(lambda: philc.simulate(system, grid, u, x0), args.repeats),
        )
    )
    raw = _compiled(system, grid.dt, batched=False)
    rows.append(
        (
            "  of which the compiled RK4 scan",
            _median_time(lambda: jax.block_until_ready(raw(x0, u)), args.repeats),
        )
    )
    f = jax.jit(system.dynamics)
    f(x0, u[0])

    def ivp() -> None:
        solve_ivp(
            lambda tt, x: np.asarray(f(x, np.array([np.sin(tt), 0.5 * np.cos(2 * tt)]))),
            (0, grid.L),
            x0,
            method="RK45",
            rtol=1e-6,
            t_eval=grid.t,
        )

    rows.append(
        (
            "scipy solve_ivp RK45 (rtol 1e-6), jitted vector field",
            _median_time(ivp, max(3, args.repeats // 5)),
        )
    )
    nb = _numba_rk4(arm)
    numba_x = None
    if nb is not None:
        numba_x = nb(u, x0, grid.dt)
        rows.append(
            (
                "numba RK4 of the same equations (compiled loop)",
                _median_time(lambda: nb(u, x0, grid.dt), args.repeats),
            )
        )
    fn = _numpy_arm(arm)
    rows.append(("plain numpy RK4 loop", _median_time(lambda: _numpy_rk4(fn, grid, u, x0), 3)))
    on_s, on_batch, x_on = _trial_in_process("1", args.repeats)
    off_s, off_batch, x_off = _trial_in_process("0", args.repeats)
    U = np.broadcast_to(u, (256, *u.shape)) * np.linspace(0.5, 1.5, 256)[:, None, None]
    philc.simulate_batch(system, grid, U, x0)
    batch = _median_time(
        lambda: philc.simulate_batch(system, grid, U, x0), max(3, args.repeats // 5)
    )

    out = subprocess.run(
        [sys.executable, "-c", _FULL_RUN], capture_output=True, text=True, check=True
    )
    full_s, final_cost = (float(s) for s in out.stdout.split())

    rows.append(("philc.simulate, fresh process, XLA option on (default)", on_s))
    rows.append(("philc.simulate, fresh process, XLA option off", off_s))
    base = rows[0][1]
    flags = os.environ.get("XLA_FLAGS", "")
    print(f"XLA_FLAGS in this process: {flags or '(unset)'}")
    print(f"{'what':58s} {'median':>12s} {'vs philc':>9s}")
    for name, sec in rows:
        print(f"{name:58s} {sec * 1e3:9.2f} ms {sec / base:8.2f}x")
    fired = off_s / on_s >= 1.5
    print(
        f"small-while-loop option fired: {'yes' if fired else 'NO'} (off / on = {off_s / on_s:.2f}x); "
        f"trajectories differ by {np.max(np.abs(x_on - x_off)):.2e}"
    )
    print(
        f"simulate_batch (256) per trial, fresh process: option on {on_batch * 1e3:.2f} ms, "
        f"off {off_batch * 1e3:.2f} ms"
    )
    if numba_x is not None:
        x_philc = philc.simulate(system, grid, u, x0).x
        print(f"numba vs philc trajectory: max difference {np.max(np.abs(numba_x - x_philc)):.2e}")
    print(
        f"{'philc.simulate_batch, 256 trials (per trial)':58s} {batch * 1e3:9.1f} ms"
        f" ({batch / 256 * 1e3:.2f} ms per trial, {batch / 256 / base:.2f}x)"
    )
    print(f"{'first call (trace + compile + run)':58s} {compile_s:9.2f} s")
    print(
        f"{'200-period tracking run, fresh process incl. import':58s} {full_s:9.2f} s"
        f"  (final cost {final_cost:.3g})"
    )


if __name__ == "__main__":
    main()

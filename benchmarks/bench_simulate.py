"""Speed of one arm trial and of a whole learning run: philc against the usual alternatives.

Prints one table; every row is the median of repeated runs (these machines are shared and
noisy, so compare the ratios, not the absolute numbers). philc's trials run as C generated
from the model's jaxprs (the default when a C compiler is present) or as XLA's scan
(``PHILC_C_KERNELS=0``); both are timed in this process, and again in fresh processes, where
the XLA rows are run with and without XLA's small-while-loop option (``PHILC_XLA_FLAGS=0``;
XLA reads its flags once, at start-up): the table says whether the option fired (its trials
at least 1.5x faster) and how far the trajectories differ. numba (``pip install
'philc[bench]'``) gives the compiled-code reference: the same RK4 of the same equations,
written by hand, in one loop.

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
from philc import _ckernel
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
t = time.perf_counter()
x = philc.simulate(system, grid, u, np.zeros(4)).x
first = time.perf_counter() - t
times = []
for _ in range(int(sys.argv[2])):
    t = time.perf_counter(); philc.simulate(system, grid, u, np.zeros(4)); times.append(time.perf_counter() - t)
np.save(sys.argv[1], x)
U = np.broadcast_to(u, (256, *u.shape)) * np.linspace(0.5, 1.5, 256)[:, None, None]
philc.simulate_batch(system, grid, U, np.zeros(4))
bt = []
for _ in range(3):
    t = time.perf_counter(); philc.simulate_batch(system, grid, U, np.zeros(4)); bt.append(time.perf_counter() - t)
print(float(np.median(times)), float(np.median(bt)) / 256, first, philc.trial_backend(system))
"""


def _trial_in_process(c_kernels: bool, xla_flag: str, repeats: int):  # noqa: ANN202
    """(one trial, batch per trial, first call, backend, x) in a fresh process; the C rows
    compile into an empty kernel directory, so their first call includes the compilation."""
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "x.npy")
        env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
        env["PHILC_XLA_FLAGS"] = xla_flag
        env["PHILC_C_KERNELS"] = os.path.join(tmp, "c") if c_kernels else "0"
        out = subprocess.run(
            [sys.executable, "-c", _ONE_TRIAL, path, str(repeats)],
            capture_output=True,
            text=True,
            check=True,
            env=env,
        )
        single, per_trial, first, backend = out.stdout.splitlines()[-1].split(" ", 3)
        return float(single), float(per_trial), float(first), backend, np.load(path)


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
            f"philc.simulate, one 4 s trial at 1 ms ({philc.trial_backend(system)})",
            _median_time(lambda: philc.simulate(system, grid, u, x0), args.repeats),
        )
    )
    kernel = _ckernel.kernel_for(system)
    if kernel is not None:
        rows.append(
            (
                "  of which the C kernel",
                _median_time(lambda: kernel.rollout(x0[None], u[None], grid.dt), args.repeats),
            )
        )
    raw = _compiled(system, grid.dt, batched=False)
    raw(x0, u)
    rows.append(
        (
            "philc's XLA scan (PHILC_C_KERNELS=0), this process",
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
    fresh = {
        "C (default)": _trial_in_process(True, "1", args.repeats),
        "XLA, small-while-loop option on": _trial_in_process(False, "1", args.repeats),
        "XLA, small-while-loop option off": _trial_in_process(False, "0", args.repeats),
    }
    U = np.broadcast_to(u, (256, *u.shape)) * np.linspace(0.5, 1.5, 256)[:, None, None]
    philc.simulate_batch(system, grid, U, x0)
    batch = _median_time(
        lambda: philc.simulate_batch(system, grid, U, x0), max(3, args.repeats // 5)
    )

    out = subprocess.run(
        [sys.executable, "-c", _FULL_RUN], capture_output=True, text=True, check=True
    )
    full_s, final_cost = (float(s) for s in out.stdout.split())

    for name, (single, *_rest) in fresh.items():
        rows.append((f"philc.simulate, fresh process, {name}", single))
    base = rows[0][1]
    flags = os.environ.get("XLA_FLAGS", "")
    print(f"XLA_FLAGS in this process: {flags or '(unset)'}")
    print(f"{'what':62s} {'median':>12s} {'vs philc':>9s}")
    for name, sec in rows:
        print(f"{name:62s} {sec * 1e3:9.3f} ms {sec / base:8.2f}x")
    if numba_x is not None:
        ratios = []
        for _ in range(9):  # interleaved rounds: the machine's speed drifts between rows
            a = _median_time(lambda: philc.simulate(system, grid, u, x0), 5)
            b = _median_time(lambda: nb(u, x0, grid.dt), 5)
            ratios.append(a / b)
        ratio = float(np.median(ratios))
        print(
            f"philc.simulate / numba, one trial, median of 9 interleaved rounds: {ratio:.2f}x "
            f"(range {min(ratios):.2f}-{max(ratios):.2f}; "
            f"{'not slower' if ratio <= 1 else 'SLOWER'} than the compiled reference)"
        )
    x_c = fresh["C (default)"][4]
    on, off = fresh["XLA, small-while-loop option on"], fresh["XLA, small-while-loop option off"]
    fired = off[0] / on[0] >= 1.5
    print(
        f"small-while-loop option fired: {'yes' if fired else 'NO'} (off / on = "
        f"{off[0] / on[0]:.2f}x); trajectories differ by {np.max(np.abs(on[4] - off[4])):.2e} "
        f"(XLA on/off), {np.max(np.abs(x_c - on[4])):.2e} (C/XLA)"
    )
    print(
        "simulate_batch (256) per trial, fresh process: "
        + ", ".join(f"{name} {res[1] * 1e3:.3f} ms" for name, res in fresh.items())
    )
    print(
        "first call in a fresh process: "
        + ", ".join(f"{name} {res[2]:.2f} s" for name, res in fresh.items())
        + " (C: translation and compilation into an empty kernel directory)"
    )
    if numba_x is not None:
        x_philc = philc.simulate(system, grid, u, x0).x
        print(f"numba vs philc trajectory: max difference {np.max(np.abs(numba_x - x_philc)):.2e}")
    print(
        f"{'philc.simulate_batch, 256 trials on all cores':62s} {batch * 1e3:9.1f} ms"
        f" ({batch / 256 * 1e3:.3f} ms per trial, {256 / batch:.0f} trials/s)"
    )
    print(f"{'first call in this process (kernel cached on disk)':62s} {compile_s:9.2f} s")
    print(
        f"{'200-period tracking run, fresh process incl. import':62s} {full_s:9.2f} s"
        f"  (final cost {final_cost:.3g})"
    )


if __name__ == "__main__":
    main()

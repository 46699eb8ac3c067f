"""Batches of trials: trials per second against the batch size (the paper's arm) and against the
number of joints (planar arms, n = 2..7), with ``simulate_batch`` on one thread and split over
the cores, in compiled C (philc's default) and in XLA (``PHILC_C_KERNELS=0``), side by side in
one run; in C, the number W of trials a batch steps together (1, 2, 4, 8); in XLA, philc's
batched loop (the batch as the last axis) against ``jax.vmap`` of one trial; and, for planar
arms of 2, 3, 4 and 7 joints, philc's kinetic energy (the adjugate for n ≤ 2, a written-out
Cholesky factorisation beyond) against a LAPACK solve (one XLA trial, and the first call of a
linearisation: its trace and compilation). Medians of ``--repeats`` calls,
compiled beforehand.

    .venv/bin/python benchmarks/bench_batch.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

import philc
from philc import linearize
from philc.simulation import rollout, rollout_batch
from philc.systems import planar_arm


@contextlib.contextmanager
def _backend(name: str):  # noqa: ANN202
    """Trials in compiled C ("C", the default) or in XLA ("XLA": PHILC_C_KERNELS=0)."""
    before = os.environ.get("PHILC_C_KERNELS")
    if name == "XLA":
        os.environ["PHILC_C_KERNELS"] = "0"
    try:
        yield
    finally:
        os.environ.pop("PHILC_C_KERNELS", None)
        if before is not None:
            os.environ["PHILC_C_KERNELS"] = before


def _rate(system, grid, U, threads: int, repeats: int, backend: str = "C") -> float:  # noqa: ANN001
    x0 = np.zeros(system.n_states)
    with _backend(backend):
        philc.simulate_batch(system, grid, U, x0, threads=threads)  # compile this chunk size
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            philc.simulate_batch(system, grid, U, x0, threads=threads)
            times.append(time.perf_counter() - t)
    return U.shape[0] / float(np.median(times))


def _lanes(grid: philc.TimeGrid, repeats: int) -> None:
    """Trials a C batch steps together (W): per-trial time of 64 trials on one thread, for the
    thresholds of ``philc._ckernel.lanes_for``."""
    from philc import _ckernel
    from philc._jaxpr_c import translate

    chosen = _ckernel.lanes_for
    print("C batches, 64 trials on one thread, ms per trial with W trials stepped together:")
    print(
        f"{'model':>10s} {'statements':>11s} " + " ".join(f"{f'W={w}':>8s}" for w in (1, 2, 4, 8))
    )
    for name, make in (("arm", lambda: philc.TwoLinkArm().closed_loop()),
                       *((f"planar {n}", lambda n=n: _planar(n)) for n in (3, 4, 5, 7))):  # fmt: skip
        system = make()
        zeros = (jnp.zeros(system.n_states), jnp.zeros(system.n_inputs))
        f = translate("f", jax.make_jaxpr(system.dynamics)(*zeros), system.n_states)
        U = _inputs(grid, system.n_inputs, 64)
        row = []
        for w in (1, 2, 4, 8):
            _ckernel.lanes_for = lambda _n, w=w: w
            try:
                row.append(1e3 / _rate(make(), grid, U, 1, repeats))  # a fresh system: W is
            finally:  # chosen when its kernel is built
                _ckernel.lanes_for = chosen
        mark = chosen(len(f.statements))
        cells = " ".join(
            f"{t:7.3f}{'*' if w == mark else ' '}" for w, t in zip((1, 2, 4, 8), row, strict=True)
        )
        print(f"{name:>10s} {len(f.statements):11d} {cells}")
    print("  (* the W philc chooses)")


def _planar(n: int):  # noqa: ANN202
    arm = philc.PlanarArm((0.5,) * n, (1.0,) * n, (0.02,) * n, friction=(0.1,) * n, gravity=9.81)
    return arm.closed_loop([20.0] * n, [5.0] * n)


def _closed_form_against_solve(grid: philc.TimeGrid, repeats: int) -> None:
    closed = planar_arm.half_inverse_quadratic

    def solve(M, p):  # noqa: ANN001, ANN202
        return 0.5 * p @ jnp.linalg.solve(M, p)

    print(
        "planar arms, ½pᵀM⁻¹p as philc computes it (n ≤ 2 the adjugate, else its written-out "
        "Cholesky) against jnp.linalg.solve, trials in XLA:"
    )
    print(f"{'joints':>6s} {'trial':>18s} {'first VJP (compile)':>24s}")
    for n in (2, 3, 4, 7):
        u = _inputs(grid, n, 1)[0]
        x0 = np.zeros(2 * n)
        trial, first = {}, {}
        for name, fn in (("philc", closed), ("solve", solve)):
            planar_arm.half_inverse_quadratic = fn  # read when the system is first traced
            try:
                system = _planar(n)
                t = time.perf_counter()
                linearize.vjp(system, grid, x0, u, u)
                first[name] = time.perf_counter() - t
                philc.simulate(system, grid, u, x0)
                times = []
                for _ in range(repeats):
                    t = time.perf_counter()
                    philc.simulate(system, grid, u, x0)
                    times.append(time.perf_counter() - t)
                trial[name] = float(np.median(times))
            finally:
                planar_arm.half_inverse_quadratic = closed
        print(
            f"{n:6d} {trial['philc'] * 1e3:6.1f} / {trial['solve'] * 1e3:5.1f} ms "
            f"({trial['solve'] / trial['philc']:4.1f}x)   "
            f"{first['philc']:5.1f} / {first['solve']:5.1f} s"
        )


def _layout_against_vmap(arm, grid: philc.TimeGrid, repeats: int) -> None:  # noqa: ANN001
    """philc's batched loop (the batch as the last axis) against ``jax.vmap`` of one trial."""
    U = _inputs(grid, 2, 256)
    X0 = np.zeros((256, 4))
    kernels = {
        "philc (batch last)": jax.jit(lambda x0, u: rollout_batch(arm, grid.dt, x0, u)),
        "jax.vmap(rollout)": jax.jit(jax.vmap(lambda x0, u: rollout(arm, grid.dt, x0, u))),
    }
    times = {k: [] for k in kernels}
    out = {k: jax.block_until_ready(f(X0, U)) for k, f in kernels.items()}
    for _ in range(repeats):  # interleaved
        for k, f in kernels.items():
            t = time.perf_counter()
            jax.block_until_ready(f(X0, U))
            times[k].append(time.perf_counter() - t)
    diff = max(float(np.max(np.abs(a - b))) for a, b in zip(*out.values(), strict=True))
    base = float(np.median(times["philc (batch last)"]))
    print("paper's arm, 256 trials on one thread, the batch's layout inside the loop:")
    for k, ts in times.items():
        med = float(np.median(ts))
        print(f"  {k:20s} {256 / med:8.0f} trials/s  {med / base:5.2f}x the time")
    print(f"  largest difference of x, y: {diff:.1e}")


def _inputs(grid: philc.TimeGrid, n: int, batch: int) -> np.ndarray:
    u = np.stack([np.sin((j + 1) * grid.t) for j in range(n)], -1)
    return u[None] * np.linspace(0.5, 1.5, batch)[:, None, None]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    cores = os.cpu_count() or 1
    grid = philc.TimeGrid(4.0, 1e-3)
    arm = philc.TwoLinkArm().closed_loop()
    single = {b: _rate(arm, grid, _inputs(grid, 2, 1), 1, args.repeats, b) for b in ("C", "XLA")}
    print(
        f"paper's arm, 4 s at 1 ms; {cores} cores; one trial alone: C {single['C']:7.0f} "
        f"trials/s, XLA {single['XLA']:7.0f} trials/s"
    )
    print(
        f"{'batch':>6s} {'C 1 thread':>12s} {f'C {cores} threads':>12s} "
        f"{f'XLA {cores} threads':>14s}   per core vs one trial (C, XLA)"
    )
    for b in (1, 4, 16, 64, 256, 1024):
        U = _inputs(grid, 2, b)
        one = _rate(arm, grid, U, 1, args.repeats)
        split = _rate(arm, grid, U, min(cores, b), args.repeats)
        xla = _rate(arm, grid, U, min(cores, b), args.repeats, "XLA")
        print(
            f"{b:6d} {one:10.0f}/s {split:10.0f}/s {xla:12.0f}/s   "
            f"{split / cores / single['C']:6.2f}x {xla / cores / single['XLA']:6.2f}x"
        )
    _layout_against_vmap(arm, grid, args.repeats)
    print("planar n-link arms (g = 9.81, KP = 20, KD = 5), batch of 256 split over the cores:")
    print(
        f"{'joints':>6s} {'C one trial':>12s} {'C batch 256':>12s} {'XLA one':>10s} "
        f"{'XLA batch':>10s}   per core vs one trial (C, XLA)   C / XLA (one, batch)"
    )
    for n in range(2, 8):
        system = _planar(n)
        rates = {}
        for b in ("C", "XLA"):
            rates[b] = (
                _rate(system, grid, _inputs(grid, n, 1), 1, max(3, args.repeats // 2), b),
                _rate(system, grid, _inputs(grid, n, 256), cores, max(2, args.repeats // 3), b),
            )
        (c1, cb), (x1, xb) = rates["C"], rates["XLA"]
        print(
            f"{n:6d} {c1:10.1f}/s {cb:10.1f}/s {x1:8.1f}/s {xb:8.1f}/s   "
            f"{cb / cores / c1:6.2f}x {xb / cores / x1:6.2f}x"
            f"                  {c1 / x1:5.1f}x {cb / xb:5.1f}x"
        )
    _lanes(grid, max(3, args.repeats // 2))
    with _backend("XLA"):
        _closed_form_against_solve(grid, max(3, args.repeats))


if __name__ == "__main__":
    main()

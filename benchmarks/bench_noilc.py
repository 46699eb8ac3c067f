"""Norm-optimal ILC's inner solve: products with G and Gᵀ from one-shot JVP/VJP (each integrates
the nominal trajectory again) against a linearisation computed once per update, on the paper's
arm (4 s at 1 ms), side by side in one run. Medians of ``--repeats`` calls.

    .venv/bin/python benchmarks/bench_noilc.py [--repeats 20]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import philc
from philc import linearize


def median_ms(fn, repeats: int) -> float:  # noqa: ANN001
    fn()  # compile
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times))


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


if __name__ == "__main__":
    main()

"""What running a sweep's points as lanes of one batched simulation could save, at most.

Lanes would step the trials of several points of one structure together, one kernel call for
all of them (``simulate_batch``), while every lane keeps its own law, cost, noise estimates
and run directory. So they can save only the part of a period spent in the compiled trial
itself, and only the fraction that stepping W trials side by side saves. This measures, in
one process, for the paper's law on the plants of ``examples/robustness_quick.toml`` (10 ms
grid, 60 periods, ``sync = "end"`` as in a sweep):

1. a period's wall time (a whole run divided by its periods; median over the plants);
2. of it, the time inside the trial kernel (``CKernel.rollout``: the period's trial and the
   zero-input wait until the state is back near rest);
3. one trial of the period's length alone and per trial in a batch of 4 and 8 plants' trials
   (``CKernel.rollout`` on B trials; medians);

and prints the ceiling: (2) × (1 − batched / alone), as a share of (1).

Run: ``python benchmarks/bench_lanes.py [--plants 8]`` (about a minute).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from _timing import median_ms

from philc import _ckernel
from philc.compile_cache import enable_compilation_cache
from philc.config import build
from philc.engine.runner import run_spec
from philc.engine.sweep import SweepSpec

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "examples" / "robustness_quick.toml"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plants", type=int, default=8)
    args = parser.parse_args()
    enable_compilation_cache()
    sweep = SweepSpec.from_toml(QUICK)
    specs = [p.spec for p in sweep.points if p.spec.law.kind == "variational-symmetry"]
    specs = specs[: args.plants + 1]  # the first warms the process up

    inside = [0.0]
    real = _ckernel.CKernel.rollout

    def timed(self, x0, u, dt):  # noqa: ANN001, ANN202
        t = time.perf_counter()
        try:
            return real(self, x0, u, dt)
        finally:
            inside[0] += time.perf_counter() - t

    _ckernel.CKernel.rollout = timed  # type: ignore[method-assign]
    period, kernel = [], []
    out = Path(tempfile.mkdtemp(prefix="philc-lanes-"))
    try:
        for i, spec in enumerate(specs):
            inside[0] = 0.0
            t = time.perf_counter()
            history = run_spec(spec, out / str(i), progress=False, sync="end")
            wall = time.perf_counter() - t
            if i:
                period.append(1e3 * wall / len(history))
                kernel.append(1e3 * inside[0] / len(history))
    finally:
        _ckernel.CKernel.rollout = real  # type: ignore[method-assign]
        shutil.rmtree(out, ignore_errors=True)

    setup = build(specs[1])
    trial = _ckernel.kernel_for(setup.system)
    assert trial is not None, "the C kernel is off (PHILC_C_KERNELS=0) or unavailable"
    grid = setup.run_grid
    rng = np.random.default_rng(0)
    n, m = setup.system.n_states, setup.system.n_inputs

    def per_trial(b: int) -> float:
        x0 = np.zeros((b, n))
        u = 0.3 * rng.standard_normal((b, grid.n_nodes, m))
        return median_ms(lambda: trial.rollout(x0, u, grid.dt), 200) / b

    one, four, eight = per_trial(1), per_trial(4), per_trial(8)
    p, k = float(np.median(period)), float(np.median(kernel))
    saved = k * (1 - min(four, eight) / one)
    print(f"paper's law, {len(period)} plants of {QUICK.name}, {grid.n_nodes} nodes a period\n")
    print("| what | ms |")
    print("| --- | --- |")
    print(f"| a period, whole run / periods (median) | {p:.3f} |")
    print(f"| of it, inside the trial kernel (trial + wait to rest) | {k:.3f} |")
    print(f"| one trial alone (B = 1) | {one:.4f} |")
    print(
        f"| per trial in a batch of 4 / 8 ({trial.lanes} stepped together) | {four:.4f} / {eight:.4f} |"
    )
    print(f"\nceiling of lanes: {saved:.3f} ms of {p:.3f} ms a period ({100 * saved / p:.1f} %)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

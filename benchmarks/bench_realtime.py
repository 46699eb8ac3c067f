"""The real-time device loop's timing, and what the safety envelope costs a simulated run.

1. ``philc.RealtimeDevice`` driving the MuJoCo stand-in (the paper's arm in another process,
   0.5 ms physics) at 500 Hz for one 10 s trial: jitter (send time − due time) median, 99th
   percentile and largest, late ticks (> half a step) and missed ticks.
2. The paper's tracking problem with L-BFGS (dt = 10 ms, 40 periods) with and without a
   ``[safety]`` envelope (u_max, u_rate, step, an output envelope): median wall time of 5 runs
   each, interleaved, and their ratio.

    python benchmarks/bench_realtime.py [--seconds 10] [--rate 500]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import philc
from philc.engine.runner import run_spec
from philc.experiments.reproduce import paper_spec
from philc.plants.mjcf import paper_arm_mjcf


def device_timing(seconds: float, rate: float) -> dict:
    arm = philc.TwoLinkArm()
    grid = philc.TimeGrid(L=seconds, dt=1.0 / rate)
    t = grid.t
    u = np.column_stack([2 * np.sin(2 * np.pi * t / 2.0), np.sin(2 * np.pi * t / 3.0)])
    with philc.MujocoStandIn(
        paper_arm_mjcf(), ["tau1", "tau2"], ["theta1", "theta2"], arm.KP, arm.KD
    ) as dev:
        rt = philc.RealtimeDevice(dev, grid, 2, max_late=grid.n_nodes)  # measure, never repeat
        jitter: list[float] = []
        original = rt._tick_loop

        def recording(loop, *args):  # noqa: ANN001, ANN202 - keep every tick's jitter
            original(loop, *args)
            jitter.extend(loop.jitter)

        rt._tick_loop = recording  # type: ignore[method-assign]
        wall = time.perf_counter()
        trial = rt.run(u)
        wall = time.perf_counter() - wall
    j = np.asarray(jitter) * 1e3
    return {
        "ticks": trial.timing["ticks"],
        "wall": wall,
        "median_ms": float(np.median(j)),
        "p99_ms": float(np.percentile(j, 99)),
        "max_ms": float(np.max(j)),
        "late_pct": 100.0 * trial.timing["late"] / grid.n_nodes,
        "missed": trial.timing["missed"],
    }


def safety_overhead(repeats: int = 5) -> tuple[float, float]:
    base = paper_spec("tracking").with_(
        {
            "scheduler.periods": 40,
            "grid.dt": 0.01,
            "law.kind": "lbfgs",
            "law.gain": None,
            "law.eps": None,
        }
    )
    guarded = base.with_(
        safety={
            "u_max": 200.0,
            "u_rate": 1e5,
            "step": 100.0,
            "y_lower": [-3.0, -3.0],
            "y_upper": [3.0, 3.0],
        }
    )
    run_spec(base, progress=False)  # compile once
    plain, safe = [], []
    for _ in range(repeats):
        for spec, out in ((base, plain), (guarded, safe)):
            t = time.perf_counter()
            h = run_spec(spec, progress=False)
            out.append(time.perf_counter() - t)
    assert "unsafe" not in h.kinds  # the envelope is wide: the same run, only checked
    return statistics.median(plain), statistics.median(safe)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=500.0)
    args = ap.parse_args()
    r = device_timing(args.seconds, args.rate)
    print(f"real-time loop, {args.rate:g} Hz, one {args.seconds:g} s trial on the MuJoCo stand-in")
    print("| ticks | wall [s] | median jitter [ms] | p99 [ms] | max [ms] | late [%] | missed |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    print(
        f"| {r['ticks']} | {r['wall']:.3f} | {r['median_ms']:.4f} | {r['p99_ms']:.3f} | "
        f"{r['max_ms']:.3f} | {r['late_pct']:.2f} | {r['missed']} |"
    )
    plain, safe = safety_overhead()
    print()
    print("safety envelope on a simulated run (paper tracking, L-BFGS, 40 periods, median of 5)")
    print("| without [s] | with [safety] [s] | ratio |")
    print("| ---: | ---: | ---: |")
    print(f"| {plain:.3f} | {safe:.3f} | {safe / plain:.3f} |")


if __name__ == "__main__":
    main()

"""Learn on every robot in this folder with one configuration and print the README table.

    python examples/robots/learn_all.py [--periods 150] [NAME ...]

Each TOML differs from the others only in [plant], [feedback] and the reference; the law is
``lbfgs`` without a gain and the observation tail is on.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import philc
from philc.engine.runner import run_spec

HERE = Path(__file__).parent
ROBOTS = ["paper_arm", "reacher", "three_link_compensated", "three_link_uncompensated", "pusher"]


def summarise(name: str, history: philc.History, seconds: float) -> dict:
    nominal = [r for r in history.records if r.kind == "nominal"]
    costs = np.array([r.cost for r in nominal])
    dts = np.array([r.delta_t for r in history.records])
    small = dts <= 0.05
    # first period from which every later wait is <= 0.05 s
    settled = next((k + 1 for k in range(len(dts)) if small[k:].all()), None)
    sat = history.saturated_samples
    first_1000 = next((r.index for r in nominal if r.cost <= costs[0] / 1000), None)
    return {
        "robot": name,
        "joints": history.records[0].u.shape[1],
        "first": costs[0],
        "last": costs[-1],
        "ratio": costs[0] / costs[-1],
        "period_1000x": first_1000,
        "monotone": bool(np.all(np.diff(costs) <= 0)),
        "dt_settled_from": settled,
        "final_dt": dts[-1],
        "saturated": sat,
        "seconds": seconds,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", default=ROBOTS)
    ap.add_argument("--periods", type=int, default=None)
    args = ap.parse_args()
    rows = []
    for name in args.names:
        start = time.perf_counter()
        history = run_spec(HERE / f"{name}.toml", periods=args.periods, progress=False)
        rows.append(summarise(name, history, time.perf_counter() - start))
        r = rows[-1]
        print(
            f"| {r['robot']} | {r['joints']} | {r['first']:.4g} | {r['last']:.3g} | "
            f"{r['ratio']:.3g} | {r['period_1000x']} | {'yes' if r['monotone'] else 'NO'} | "
            f"{r['dt_settled_from']} | {r['final_dt']:.3f} | {r['saturated']} | {r['seconds']:.0f} s |",
            flush=True,
        )


if __name__ == "__main__":
    main()

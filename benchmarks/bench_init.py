"""``philc init`` then ``philc run`` with no edit: how far each robot learns in 150 periods.

For each MJCF given (default: the MJCF robots of ``examples/robots`` and the shipped paper arm)
the configuration ``philc init`` writes is run as written; the table gives the joints, where
the gains came from, the first and the learned cost, their ratio (target ≥ 1000), the
rejected and unsafe trials and the wall time.

    python benchmarks/bench_init.py [MODEL ...] [--periods 150]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from philc.engine.runner import run_spec
from philc.experiments.init_file import init_config
from philc.experiments.init_robot import inspect_model

DEFAULT = [
    "paper-arm",
    "package:gymnasium/envs/mujoco/assets/reacher.xml",
    "package:gymnasium/envs/mujoco/assets/pusher_v5.xml",
]


def one(model: str, periods: int) -> dict:
    init = inspect_model(model)
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "robot.toml"
        cfg.write_text(init_config(init))
        t = time.perf_counter()
        h = run_spec(cfg, periods=periods, progress=False)
        wall = time.perf_counter() - t
    kinds = h.kinds
    servo = sum(g.startswith("position servo") for g in init.gains_from)
    return {
        "model": model.split("/")[-1],
        "joints": len(init.joints),
        "gains": f"{servo} servo / {len(init.joints) - servo} rule",
        "first": float(h.nominal_costs[0]),
        "learned": float(h.learned.cost),
        "ratio": float(h.nominal_costs[0] / h.learned.cost),
        "rejected": kinds.count("rejected"),
        "unsafe": kinds.count("unsafe"),
        "trials": len(kinds),
        "wall": wall,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="*", default=DEFAULT)
    ap.add_argument("--periods", type=int, default=150)
    args = ap.parse_args()
    print(
        "| model | joints | KP/KD from | first cost | learned | ratio | rejected | unsafe | wall [s] |"
    )
    print("| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    ratios = []
    for model in args.models:
        r = one(model, args.periods)
        ratios.append(r["ratio"])
        print(
            f"| {r['model']} | {r['joints']} | {r['gains']} | {r['first']:.3g} | "
            f"{r['learned']:.3g} | {r['ratio']:.3g} | {r['rejected']}/{r['trials']} | "
            f"{r['unsafe']} | {r['wall']:.1f} |",
            flush=True,
        )
    print(f"\nsmallest ratio: {np.min(ratios):.3g} (target ≥ 1000)")


if __name__ == "__main__":
    main()

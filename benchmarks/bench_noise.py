"""Learning under sensor noise: how far below the noise floor each law gets, and what it wastes.

For the paper's tracking problem (200 periods) and every ``examples/robots`` configuration
(100 periods), at σ = 1 mrad and without noise, side by side:

* ``lbfgs``: the recommended law with its defaults (noise-aware acceptance, probes sized for
  a signal-to-noise ratio of 3);
X
  acceptance and probe; its restart after repeated rejections is this version's);
* ``paper K=120`` and ``paper K/(1+i)^0.5``: law (9) with the paper's gain, fixed and decreasing
  (the paper's tracking problem only: the robots have no known gain).

Columns: the noise-free cost of the learned input (the last accepted one, replayed without
noise from its own start state: ``true_cost``) over the estimated floor; the share of trials
that were rejected candidates; the first period whose nominal input's noise-free cost is 1000×
below the first. Run: ``python benchmarks/bench_noise.py`` (about 3 minutes on 2 cores);
``--b-scan`` prints the same for ``paper_arm.toml`` at b = 0.05, 0.01, 0.005, 0.002.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from philc.experiments.runner import paper_config_path, run_spec
from philc.spec import RunSpec

ROOT = Path(__file__).resolve().parents[1]
LAWS = {
    "lbfgs": {"kind": "lbfgs"},
    "lbfgs, no noise handling": {"kind": "lbfgs", "noise_tolerance": 0.0, "probe": "scaled"},
    "paper K=120": {"kind": "variational-symmetry", "gain": 120.0, "eps": 1.0},
    "paper K/(1+i)^0.5": {
        "kind": "variational-symmetry",
        "gain": 120.0,
        "eps": 1.0,
        "gain_decay": 0.5,
    },
}


def _one(path: Path, law: dict, std: float, periods: int, **scheduler: float) -> dict:
    d = RunSpec.from_toml(path).to_dict()
    d["law"] = law
    d["scheduler"].update(scheduler)
    d["scheduler"]["periods"] = periods
    d.pop("noise", None)
    if std > 0:
        d["noise"] = {"std": std, "seed": 0}
    t = time.perf_counter()
    h = run_spec(RunSpec.from_dict(d), progress=False)
    wall = time.perf_counter() - t
    nominal = h.nominal
    true = [r.cost if r.true_cost is None else r.true_cost for r in nominal]
    p1000 = next(
        (r.index for r, c in zip(nominal, true, strict=False) if c <= true[0] / 1000), None
    )
    est = h.noise
    ratio = true[-1] / est.floor if std > 0 and est is not None else float("nan")
    return {
        "ratio": ratio,
        "true": true[-1],
        "rejected": float(np.mean([k == "rejected" for k in h.kinds])),
        "p1000": p1000,
        "sigma": None if est is None else float(np.mean(est.std)),
        "wall": wall,
    }


def b_scan() -> int:
    """The ball b of the repetitive scheme against rejections and the floor (paper_arm.toml)."""
    path = ROOT / "examples" / "robots" / "paper_arm.toml"
    print("| b | noise-free cost / floor | rejected | period to 1000× |")
    print("| --- | --- | --- | --- |")
    for b in (0.05, 0.01, 0.005, 0.002):
        r = _one(path, LAWS["lbfgs"], 1e-3, 100, b=b)
        print(
            f"| {b:g} | {r['ratio']:.3g} | {r['rejected']:.1%} | {r['p1000'] or '-'} |", flush=True
        )
    return 0


def main() -> int:
    if "--b-scan" in sys.argv[1:]:
        return b_scan()
    cases = [("paper tracking", paper_config_path("tracking"), 200, list(LAWS))]
    for f in sorted((ROOT / "examples" / "robots").glob("*.toml")):
        cases.append((f.stem, f, 100, ["lbfgs", "lbfgs, no noise handling"]))
    print(
        "| problem | law | σ | noise-free cost / floor | rejected | period to 1000× | σ̂ | wall [s] |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, path, periods, laws in cases:
        for law in laws:
            for std in (1e-3, 0.0):
                r = _one(path, LAWS[law], std, periods)
                ratio = "-" if std == 0 else f"{r['ratio']:.3g}"
                cost = f"{r['true']:.3g}" if std == 0 else ratio
                sig = "-" if std == 0 or r["sigma"] is None else f"{r['sigma']:.3g}"
                print(
                    f"| {name} | {law} | {std:g} | {cost}{' (cost)' if std == 0 else ''} | "
                    f"{r['rejected']:.1%} | {r['p1000'] or '-'} | {sig} | {r['wall']:.1f} |",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())

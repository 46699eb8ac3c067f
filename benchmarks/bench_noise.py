"""Learning under sensor noise: how far below the noise floor each law gets, and what it wastes.

For the paper's tracking problem (200 periods) and every ``examples/robots`` configuration
(100 periods), at σ = 1 mrad and without noise, side by side:

* ``lbfgs``: the recommended law with its defaults (noise-aware acceptance, probes sized for
  a signal-to-noise ratio of 3);
* ``lbfgs, no noise handling``: the same law with ``noise_tolerance = 0, probe = "scaled"``
  (v0.2's acceptance and probe; its restart after repeated rejections is this version's);
* ``paper K=120``, ``paper K/(1+i)^0.5`` and ``paper K=120, anneal``: law (9) with the paper's
  gain, fixed, decreasing from the start, and annealed once the cost stalls near the noise
  floor (the paper's tracking problem only: the robots have no known gain).

Columns: the noise-free cost of the learned input (the last accepted one, replayed without
noise from its own start state: ``true_cost``) over the estimated floor; the share of trials
that were rejected candidates; the first period whose nominal input's noise-free cost is 1000×
below the first. The paper's law, fixed and annealed, also runs at σ = 10 mrad, where its
fixed gain is noise-limited (at 1 mrad it is still converging after 200 periods and the gain
never anneals). Run: ``python benchmarks/bench_noise.py`` (about 3 minutes on 2 cores);
``--b-scan`` prints the same for ``paper_arm.toml`` at b = 0.05, 0.01, 0.005, 0.002;
``--unseen`` for planar 4-6-link arms under gravity drawn from a seed (JAX, and MuJoCo with dry
friction) at σ = 1 and 1.5 mrad.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from philc.config import RunSpec
from philc.engine.runner import run_spec
from philc.experiments.reproduce import paper_config_path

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
    "paper K=120, anneal": {"kind": "variational-symmetry", "gain": 120.0, "anneal": True},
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


def _unseen_arms(tmp: Path) -> list[tuple[str, dict]]:
    """Arms no configuration of philc was tuned on: planar 4-6-link arms under gravity with
    link parameters drawn from a seed, as JAX models (viscous friction) and as MuJoCo models
    with dry friction (``frictionloss``) added to every joint."""
    from philc.plants import planar_arm_mjcf
    from philc.systems import PlanarArm

    rng = np.random.default_rng(2026)
    out = []
    for n in (4, 5, 6):
        lengths = rng.uniform(0.2, 0.5, n).round(3).tolist()
        masses = sorted(rng.uniform(0.5, 2.5, n).round(3).tolist(), reverse=True)
        inertias = [round(m * ln**2 / 12, 5) for m, ln in zip(masses, lengths, strict=True)]
        friction = rng.uniform(0.05, 0.3, n).round(3).tolist()
        kp = [round(80.0 * 0.7**i, 2) for i in range(n)]
        kd = [round(20.0 * 0.7**i, 2) for i in range(n)]
        setpoint = rng.uniform(-0.5, 0.5, n).round(2).tolist()
        setpoint[0] = -1.2
        mid = rng.uniform(-0.4, 0.4, n).round(2).tolist()
        common = {
            "feedback": {"KP": kp, "KD": kd, "setpoint": setpoint, "gravity_compensation": True},
            "cost": {
                "tracking": {
                    "waypoints": {
                        "times": [0.0, 1.5, 3.0],
                        "values": [[0.0] * n, mid, [0.0] * n],
                        "relative": True,
                    }
                }
            },
            "grid": {"L": 3.0, "dt": 1e-3},
            "tail": {"T": 2.0, "w": 1.0},
            "law": {"kind": "lbfgs"},
            "scheduler": {"kind": "repetitive", "b": 0.002, "periods": 100},
        }
        jax_plant = {
            "model": "planar-arm",
            "lengths": lengths,
            "masses": masses,
            "inertias": inertias,
            "friction": friction,
            "gravity": 9.81,
        }
        out.append(
            (f"planar {n}-link, gravity (JAX)", {"name": f"p{n}", "plant": jax_plant, **common})
        )
        arm = PlanarArm(
            tuple(lengths), tuple(masses), tuple(inertias), friction=tuple(friction), gravity=9.81
        )
        xml = planar_arm_mjcf(arm, timestep=1e-3).replace(
            'damping="', 'frictionloss="0.02" damping="'
        )
        f = tmp / f"arm{n}.xml"
        f.write_text(xml)
        mj = {
            "model": "mujoco",
            "file": str(f),
            "actuators": [f"tau{i + 1}" for i in range(n)],
            "joints": [f"q{i + 1}" for i in range(n)],
        }
        out.append(
            (
                f"planar {n}-link, gravity, dry friction (MuJoCo)",
                {"name": f"m{n}", "plant": mj, **common},
            )
        )
    return out


def unseen() -> int:
    """The recommended law on arms it was never tuned on, at σ = 1 and 1.5 mrad, 100 periods."""
    import tempfile

    print("| arm | σ | noise-free cost / floor | rejected | period to 1000× | wall [s] |")
    print("| --- | --- | --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory() as tmp:
        for name, cfg in _unseen_arms(Path(tmp)):
            path = Path(tmp) / f"{cfg['name']}.toml"
            path.write_text(RunSpec.from_dict(cfg).to_toml())
            for std in (1e-3, 1.5e-3):
                try:
                    r = _one(path, {"kind": "lbfgs"}, std, 100)
                except Exception as exc:  # noqa: BLE001 - a row says what went wrong
                    print(f"| {name} | {std:g} | failed: {type(exc).__name__}: {exc} | | | |")
                    continue
                print(
                    f"| {name} | {std:g} | {r['ratio']:.3g} | {r['rejected']:.1%} | "
                    f"{r['p1000'] or '-'} | {r['wall']:.1f} |",
                    flush=True,
                )
    return 0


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
    if "--unseen" in sys.argv[1:]:
        return unseen()
    cases = [("paper tracking", paper_config_path("tracking"), 200, list(LAWS))]
    for f in sorted((ROOT / "examples" / "robots").glob("*.toml")):
        cases.append((f.stem, f, 100, ["lbfgs", "lbfgs, no noise handling"]))
    print(
        "| problem | law | σ | noise-free cost / floor | rejected | period to 1000× | σ̂ | wall [s] |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, path, periods, laws in cases:
        for law in laws:
            stds = (1e-3, 0.0)
            if law.startswith("paper K=120"):  # where the noise, not convergence, is the limit
                stds = (1e-2, 1e-3, 0.0)
            for std in stds:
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

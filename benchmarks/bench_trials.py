"""Experiments to learn: trials to 1e3x and 1e6x for each law, the model exact and wrong.

For each arm, ``philc init ARM --model`` writes the file (the MJCF is the plant and the law's
model); the plant is then made different from the model, on a copy of the MJCF edited through
``mujoco.MjSpec`` (the model stays the original):

* ``exact``: the plant is the model;
* ``heavier``: every body's mass and inertia 20 % larger;
* ``damping``: every joint's damping doubled (0.05 N m s added where the model has none);
* ``friction``: dry friction (``frictionloss``) on every driven joint, 2 % of the PD's force at
  the waypoint;
* ``wrong``: masses and inertias x2 and the first joint's damping x10 (a model badly wrong).

Laws, each on the same plant and file: ``lbfgs`` (experiments only, as plain ``philc init``
writes it: ``scaling = "channels"``, init's ``probe_min``), ``model-curvature`` (the
measured gradient, the model's curvature), ``norm-optimal`` (the model alone), and the lower
bound ``noilc-exact``: norm-optimal ILC with the plant's own model. Norm-optimal's input weight r
is τκ, with κ the curvature model-curvature's first probe measured on the same plant (the rule
of its own first λ, without the model's correction), so neither law has a gain tuned by hand.

Counted: every experiment (nominal, probe, rejected), up to the first nominal trial whose
noise-free cost is 1e3x (1e6x) below the first; with ``--sigma`` the noise-free cost of the
trial's input (``true_cost``) and the learned cost over the noise floor. ``disagree`` is
model-curvature's measured-vs-model gradient distance at its last probe.

Run: ``python benchmarks/bench_trials.py [--periods P] [--sigma 1e-3] [--arms a,b] [--cases c,d]
[--laws l,m]`` (defaults: every arm, case and law, the file's 150 periods).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from philc.config import RunSpec
from philc.config.plant_kinds import mjcf_path
from philc.engine.runner import run_spec
from philc.errors import PhilcError
from philc.experiments.init_file import write_init
from philc.experiments.init_robot import inspect_model
from philc.experiments.zoo import zoo_arm
from philc.laws.model_curvature import TAU
from philc.plants.mjcf import planar_arm_mjcf

CASES = ("exact", "heavier", "damping", "friction", "wrong")
LAWS = ("lbfgs", "model-curvature", "norm-optimal", "noilc-exact")
ZOO_SEEDS = (0, 1, 2)


def arms(folder: Path) -> dict[str, str]:
    """The arms: the paper's, two of gymnasium's (if installed), a planar 3-link arm with
    gravity, and zoo arms."""
    import philc

    out = {"paper-arm": "paper-arm"}
    try:
        import gymnasium  # noqa: F401

        out["reacher"] = "package:gymnasium/envs/mujoco/assets/reacher.xml"
        out["pusher"] = "package:gymnasium/envs/mujoco/assets/pusher.xml"
    except ImportError:
        pass
    planar = philc.PlanarArm((0.5, 0.4, 0.3), (2.0, 1.2, 0.6), (0.2, 0.1, 0.05), gravity=9.81)
    path = folder / "planar3.xml"
    path.write_text(planar_arm_mjcf(planar, timestep=0.0005, ctrlrange=200.0))
    out["planar-3"] = str(path)
    for s in ZOO_SEEDS:
        path = folder / f"zoo{s}.xml"
        path.write_text(zoo_arm(s).xml)
        out[f"zoo-{s}"] = str(path)
    return out


def perturbed(source: str, case: str, joints: list[str], friction: np.ndarray, folder: Path) -> str:
    """A copy of the MJCF ``source`` with the plant's difference from the model (``case``)."""
    import mujoco

    if case == "exact":
        return source
    path = mjcf_path(source)
    spec = mujoco.MjSpec.from_file(str(path))
    compiled = spec.compile()  # the inertias as MuJoCo computed them (from geoms, if so)
    mass = {"heavier": 1.2, "wrong": 2.0}.get(case, 1.0)
    for i, body in enumerate(spec.bodies[1:], start=1):
        body.explicitinertial = True
        body.mass = float(compiled.body_mass[i]) * mass
        body.inertia = compiled.body_inertia[i] * mass
        body.fullinertia = np.full(6, np.nan)
        body.ipos = compiled.body_ipos[i]
        body.iquat = compiled.body_iquat[i]
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    for i, name in enumerate(joints):
        j = spec.joint(name)
        damping = np.atleast_1d(np.asarray(j.damping, dtype=float)).copy()
        if case == "damping":
            damping[0] = 2.0 * damping[0] if damping[0] > 0 else 0.05
        if case == "wrong" and i == 0:
            damping[0] = 10.0 * damping[0] if damping[0] > 0 else 0.5
        j.damping = damping if damping.size > 1 else float(damping[0])
        if case == "friction":
            j.frictionloss = float(j.frictionloss) + float(friction[i])
    out = folder / f"{path.stem}-{case}.xml"
    # the copy sits beside the original so that its relative asset paths still resolve
    spec.meshdir = str(path.parent / spec.meshdir) if spec.meshdir else str(path.parent)
    out.write_text(spec.to_xml())
    return str(out)


def _trials_to(history, factor: float, noisy: bool) -> int | None:  # noqa: ANN001
    costs = [(r.index, r.true_cost if noisy else r.cost) for r in history.nominal]
    c0 = costs[0][1]
    return next((i for i, c in costs if c <= c0 / factor), None)


def run_one(
    spec: RunSpec,
    law: str,
    model_file: str,
    sigma: float | None,
    periods: int | None,
    weight: float | None = None,
) -> dict:
    d = spec.to_dict()
    written = d.get("law", {})
    d["law"] = {"kind": "norm-optimal" if law == "noilc-exact" else law}
    if law in ("lbfgs", "model-curvature") and written.get("probe_min"):
        d["law"]["probe_min"] = written["probe_min"]  # as philc init writes it
    if law == "lbfgs":
        d["law"]["scaling"] = "channels"  # as plain philc init writes it
    if weight is not None and law in ("norm-optimal", "noilc-exact"):
        d["law"]["input_weight"] = weight
    if law != "lbfgs":
        d["law"]["model"] = {"model": "mujoco", "file": model_file}
    if sigma:
        d["noise"] = {"std": sigma, "seed": 1}
    s = RunSpec.from_dict(d, spec.name, None, spec.base_dir)
    t = time.perf_counter()
    try:
        h = run_spec(s, periods=periods, progress=False)
    except PhilcError as exc:
        return {"error": str(exc).splitlines()[0][:60]}
    noisy = bool(sigma)
    learned = h.learned.true_cost if noisy else h.learned.cost
    first = h.nominal[0].true_cost if noisy else h.nominal[0].cost
    probes = [r for r in h.records if r.kind == "probe"]
    dis = probes[-1].info.get("disagreement") if probes else None
    kappa = probes[0].info.get("curvature") if probes else None
    lam0 = None if kappa is None else TAU * kappa
    return {
        "t3": _trials_to(h, 1e3, noisy),
        "t6": _trials_to(h, 1e6, noisy),
        "ratio": first / learned if learned > 0 else np.inf,
        "floor": learned / h.noise.floor if noisy and h.noise.floor > 0 else None,
        "rejected": np.mean([k == "rejected" for k in h.kinds]),
        "disagree": dis,
        "lam0": lam0,
        "seconds": time.perf_counter() - t,
    }


def _cell(r: dict) -> str:
    if "error" in r:
        return f"error: {r['error']}"
    t3 = "–" if r["t3"] is None else str(r["t3"])
    t6 = "–" if r["t6"] is None else str(r["t6"])
    extra = f" {r['floor']:.2g}×floor" if r["floor"] is not None else f" {r['ratio']:.2g}×"
    return f"{t3} / {t6}{extra} {r['rejected']:.0%}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=None)
    ap.add_argument("--sigma", type=float, default=None)
    ap.add_argument("--arms", default=None)
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--laws", default=",".join(LAWS))
    args = ap.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="philc-trials-"))
    available = arms(folder)
    chosen = available if args.arms is None else {a: available[a] for a in args.arms.split(",")}
    cases, laws = args.cases.split(","), args.laws.split(",")
    noise = f"σ = {args.sigma:g} rad" if args.sigma else "noise-free"
    print(f"trials to 1e3x / 1e6x, then the learned cost ({noise}), rejected share")
    print("| arm | case | " + " | ".join(laws) + " | disagree |")
    print("| --- | --- | " + " | ".join("---" for _ in laws) + " | ---: |")
    rows = []
    for name, source in chosen.items():
        try:
            path, _ = write_init(source, folder / f"{name}.toml", force=True, model_law=True)
        except PhilcError as exc:
            print(f"| {name} | refused by init: {exc} |")
            continue
        spec = RunSpec.from_toml(path)
        init = inspect_model(source)
        kp = np.asarray(spec.feedback.values()["KP"], dtype=float)
        kp = np.diag(kp) if kp.ndim == 2 else kp
        friction = 0.02 * np.abs(kp * init.amplitude)
        for case in cases:
            plant_file = perturbed(source, case, [str(j) for j in init.joints], friction, folder)
            base = spec.with_({"plant.file": plant_file})
            res: dict = {}
            weight = None  # norm-optimal's r: the λ0 model-curvature measured (scale-free)
            for law in sorted(laws, key=lambda name: name != "model-curvature"):
                model = plant_file if law == "noilc-exact" else source
                res[law] = run_one(base, law, model, args.sigma, args.periods, weight)
                if law == "model-curvature":
                    weight = res[law].get("lam0")
            dis = res.get("model-curvature", {}).get("disagree")
            cells = " | ".join(_cell(res[law]) for law in laws)
            print(
                f"| {name} | {case} | {cells} | {'' if dis is None else f'{dis:.2f}'} |", flush=True
            )
            rows.append((name, case, res))
    print()
    for case in cases:
        for law in laws:
            t3 = [r[law].get("t3") for _, c, r in rows if c == case and law in r]
            got = [t for t in t3 if t is not None]
            # an arm that never reached 1e3x counts as infinitely many trials
            med = float(np.median([np.inf if t is None else t for t in t3])) if t3 else np.inf
            text = "never" if not np.isfinite(med) else f"{med:.0f}"
            print(
                f"{case:9s} {law:16s} median trials to 1e3x: {text} "
                f"({len(got)} of {len(t3)} arms reached it)"
            )


if __name__ == "__main__":
    main()

"""`philc init` + `philc run` with no edit on arms nobody tuned for (``philc.experiments.zoo``),
and on any MJCF given: does the file run, what does it learn, at what cost in experiments.

Per arm: ``ran`` (or ``refused`` and init's one line), the first and the learned noise-free
cost, their ratio, the first trial (every experiment counted: nominal, probe, rejected) whose
nominal input is 1e3x below the first, the share of rejected trials, unsafe trials, saturated
input samples, and the waits that did not reach the ball; at ``--sigma``, the noise-free
learned cost over the noise floor the run estimated. With ``--sigma`` the same again
with that encoder noise on every joint (the learned cost then is the noise-free cost of the
learned input, ``true_cost``). Ends with the summary the targets are stated in: the share of
arms that ran, of those the share that reached 1e3x, the median rejected share.

Run: ``python benchmarks/bench_zoo.py --n 50 --seed S [--sigma 1e-3] [--periods P] [MJCF ...]``
(about 10 s an arm on 2 cores at the file's 150 periods).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from philc.config import RunSpec
from philc.engine.runner import run_spec
from philc.errors import PhilcError
from philc.experiments.init_file import write_init
from philc.experiments.zoo import zoo


def _trials_to(history, factor: float) -> int | None:  # noqa: ANN001
    c0 = history.nominal_costs[0]
    return next((r.index for r in history.nominal if r.cost <= c0 / factor), None)


def run_one(name: str, model: str, folder: Path, periods: int | None, sigma: float | None) -> dict:
    t = time.perf_counter()
    try:
        path, _ = write_init(model, folder / f"{name}.toml", force=True)
    except PhilcError as exc:
        return {"name": name, "ran": False, "why": str(exc).removeprefix("philc init: ")}
    spec = RunSpec.from_toml(path)
    if sigma:
        spec = spec.with_({"noise.std": sigma, "noise.seed": 1})
    try:
        h = run_spec(spec, periods=periods, progress=False)
    except PhilcError as exc:
        return {"name": name, "ran": False, "why": f"the run stopped: {exc}"}
    learned = h.learned
    cost = learned.true_cost if (sigma and learned.true_cost is not None) else learned.cost
    first = h.records[0].true_cost if sigma and h.records[0].true_cost else h.nominal_costs[0]
    return {
        "name": name,
        "ran": True,
        "first": first,
        "learned": cost,
        "ratio": first / cost if cost > 0 else np.inf,
        "to_1e3": _trials_to(h, 1e3),
        "rejected": float(np.mean([k == "rejected" for k in h.kinds])),
        "unsafe": sum(k == "unsafe" for k in h.kinds),
        "saturated": h.saturated_samples,
        "not_reached": sum(not r.reached for r in h.records),
        "periods": len(h),
        # the noise-free learned cost against the noise floor the run estimated
        "over_floor": cost / h.noise.floor
        if sigma and h.noise is not None and h.noise.floor > 0
        else None,
        "seconds": time.perf_counter() - t,
    }


def table(rows: list[dict], title: str) -> str:
    out = [f"## {title}", ""]
    out.append(
        "| arm | ran | first -> learned | ratio | learned / floor | trials to 1e3x | rejected "
        "| unsafe | saturated | waits not reached | s |"
    )
    out.append("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for r in rows:
        if not r["ran"]:
            out.append(f"| {r['name']} | refused: {r['why']} | | | | | | | | | |")
            continue
        out.append(
            f"| {r['name']} | yes | {r['first']:.3g} -> {r['learned']:.3g} | {r['ratio']:.2g} | "
            f"{'—' if r['over_floor'] is None else format(r['over_floor'], '.2g')} | "
            f"{r['to_1e3'] if r['to_1e3'] else 'never'} | {100 * r['rejected']:.0f} % | "
            f"{r['unsafe']} | {r['saturated']} | {r['not_reached']} | {r['seconds']:.0f} |"
        )
    ran = [r for r in rows if r["ran"]]
    reached = [r for r in ran if r["ratio"] >= 1e3]
    out += [
        "",
        f"ran {len(ran)} of {len(rows)} ({100 * len(ran) / max(len(rows), 1):.0f} %); of those "
        f"{len(reached)} reached 1e3x ({100 * len(reached) / max(len(ran), 1):.0f} %); median "
        f"rejected {100 * float(np.median([r['rejected'] for r in ran])) if ran else 0:.0f} %",
    ]
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("models", nargs="*", help="MJCF files to add (vendor arms you have)")
    ap.add_argument("--n", type=int, default=10, help="zoo arms (default 10)")
    ap.add_argument("--seed", type=int, default=0, help="the zoo's seed")
    ap.add_argument("--periods", type=int, default=None, help="periods (default: the file's)")
    ap.add_argument("--sigma", type=float, default=None, help="also at this encoder noise [rad]")
    args = ap.parse_args()
    arms = [(a.name, None, a) for a in zoo(args.n, args.seed)]
    arms += [(Path(m).stem, m, None) for m in args.models]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for sigma in [None] + ([args.sigma] if args.sigma else []):
            rows = []
            for name, model, arm in arms:
                if arm is not None:
                    model = str(folder / f"{name}.xml")
                    Path(model).write_text(arm.xml)
                rows.append(run_one(name, model, folder, args.periods, sigma))
                print(f"  {name}: {'ran' if rows[-1]['ran'] else 'refused'}", flush=True)
            title = "noise-free" if sigma is None else f"encoder noise σ = {sigma:g} rad"
            print(table(rows, f"{title}, zoo seed {args.seed}"), flush=True)
    for _, _, arm in arms:
        if arm is not None:
            print(f"{arm.name}: {arm.description}")


if __name__ == "__main__":
    main()

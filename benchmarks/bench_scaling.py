"""L-BFGS with one K0 against one step size per channel (``[law] scaling``), on the paper's
tracking problem (b = 0.05, no tail: the start-state spread enters each channel's estimate)
and on ``philc init``'s files (the tail, b = 0.002), 200 and 150 periods.

Per row: trials to 1e3x below the first cost, the learned cost, the rejected share.

Run: ``python benchmarks/bench_scaling.py``  (about a minute on 2 cores)
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from philc.config import RunSpec
from philc.engine.runner import run_spec
from philc.experiments.init_file import write_init
from philc.experiments.reproduce import paper_config_path

INIT_ARMS = ["paper-arm", "package:gymnasium/envs/mujoco/assets/pusher_v5.xml"]


def _row(name: str, scaling: str, spec: RunSpec) -> str:
    h = run_spec(spec.with_({"law.scaling": scaling}), progress=False)
    c0 = h.nominal_costs[0]
    to = next((r.index for r in h.nominal if r.cost <= c0 / 1e3), None)
    rejected = np.mean([k == "rejected" for k in h.kinds])
    return f"| {name} | {scaling} | {to or 'never'} | {h.learned.cost:.3g} | {rejected:.1%} |"


def main() -> None:
    d = RunSpec.from_toml(paper_config_path("tracking")).to_dict()
    d["law"] = {"kind": "lbfgs"}
    d["scheduler"]["periods"] = 200
    specs = {"paper tracking (b = 0.05, no tail)": RunSpec.from_dict(d)}
    folder = Path(tempfile.mkdtemp())
    for arm in INIT_ARMS:
        path, _ = write_init(arm, folder / f"{Path(arm).stem}.toml", force=True)
        specs[f"philc init {Path(arm).stem}"] = RunSpec.from_toml(path)
    print("| problem | scaling | trials to 1e3x | learned | rejected |")
    print("| --- | --- | ---: | ---: | ---: |")
    for name, spec in specs.items():
        for scaling in ("scalar", "channels"):
            print(_row(name, scaling, spec), flush=True)


if __name__ == "__main__":
    main()

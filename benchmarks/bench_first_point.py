"""A sweep worker's first point of each law: a fresh process, warm caches, from the spec to the
end of its first two periods, with the traced programs read from the cache's
``philc-programs/`` folder and with that folder emptied before each process (so the programs
are traced again; their compilations stay cached), side by side. Medians of ``--repeats``
fresh processes per law; the plant is the first of ``examples/robustness_quick.toml`` for each
law (a perturbed paper arm, the model-based laws with the nominal model).

    .venv/bin/python benchmarks/bench_first_point.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
LAWS = ("variational-symmetry", "lbfgs", "model-gradient", "norm-optimal")

POINT = r"""
import sys, time
from pathlib import Path
from philc.compile_cache import enable_compilation_cache
enable_compilation_cache()
from philc.engine.sweep import SweepSpec
from philc.engine.sweep_run import _distinct
from philc.engine.runner import run_spec
sweep = SweepSpec.from_toml(sys.argv[1])
runs, _ = _distinct(sweep, Path(sys.argv[2]))
spec = next(p.spec for p in runs if p.spec.law.kind == sys.argv[3])
t = time.perf_counter()
run_spec(spec.with_({"scheduler.periods": 2}), progress=False)
print(time.perf_counter() - t)
"""


def _first_point(kind: str, cache: Path, fresh_programs: bool) -> float:
    if fresh_programs:
        shutil.rmtree(cache / "jax" / "philc-programs", ignore_errors=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_COMPILATION", "PHILC_"))}
    env.update(PHILC_COMPILATION_CACHE=str(cache / "jax"), PHILC_C_KERNELS=str(cache / "c"))
    with tempfile.TemporaryDirectory() as tmp:
        res = subprocess.run(
            [sys.executable, "-c", POINT, str(ROOT / "examples/robustness_quick.toml"), tmp, kind],
            env=env,
            capture_output=True,
            text=True,
        )
    if res.returncode != 0:
        raise RuntimeError(res.stderr[-3000:])
    return float(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    print("| law | programs read from the cache | programs traced again | ratio |")
    print("| --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp)
        for kind in LAWS:
            _first_point(kind, cache, False)  # warm both caches
            read, traced = [], []
            for _ in range(args.repeats):  # alternated, so that load drifts hit both
                traced.append(_first_point(kind, cache, True))
                read.append(_first_point(kind, cache, False))
            a, b = float(np.median(read)), float(np.median(traced))
            print(f"| {kind} | {a:.2f} s | {b:.2f} s | {a / b:.2f} |", flush=True)


if __name__ == "__main__":
    main()

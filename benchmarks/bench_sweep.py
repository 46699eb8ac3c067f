"""Sweeps: what a point spends before its first trial, and the wall time of a sweep, with one
compiled program per model structure (this version) and with one per plant (``PHILC_STRUCTURAL=0``,
v0.2's behaviour), side by side.

1. *Set-up per run*, in one process as a Dask worker runs its points: for each distinct run of
   ``examples/robustness_quick.toml`` (random plants × laws, in the sweep's order) the time from
   the spec to the first trial (build, the law's checks, the rest point, preflight, the trial
   kernel), then its periods. Fresh kernel and compilation cache directories, so the first
   point of each structure pays its compilation.
2. *Wall time* of ``philc sweep examples/robustness_quick.toml --workers 2`` (figures included)
   from a cold start (fresh cache directories) and warm (the same caches, a new output
   directory; the median of three), the trials per second it ran and the largest resident
   memory of a worker.
3. With ``--random``, the same for a 200-point random-plant sweep (the paper's tracking problem,
   b1, b2, b3, friction and KD drawn within ±50 %, the paper's law, 60 periods on a 10 ms grid).

Run: ``python benchmarks/bench_sweep.py [--random | --random-only]`` (about 7 minutes; 12 with ``--random``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "examples" / "robustness_quick.toml"
WARM = 3  # warm sweeps per configuration (a shared machine: the median is reported)

RANDOM = """
[sweep]
base = "{base}"
batch = 1

[sweep.set]
"grid.dt" = 0.01
"scheduler.periods" = 60

[sweep.axes]
method = [{{ name = "paper law (9)", law = {{ kind = "variational-symmetry", gain = 120.0 }} }}]
mismatch = [0.5]

[sweep.random]
n = 200
seed = 7

[sweep.random.factors]
"plant.b1" = 1.0
"plant.b2" = 1.0
"plant.b3" = 1.0
"plant.friction" = 1.0
"feedback.KD" = 1.0
"""

SETUP = r"""
import json, sys, time
import numpy as np
from pathlib import Path
from philc.engine.sweep import SweepSpec
from philc.engine.sweep_run import _distinct
from philc.config.preflight import preflight
from philc.engine.execute import execute
from philc.schedulers.history import History
from philc.errors import PhilcError
from philc.config import build
sweep = SweepSpec.from_toml(sys.argv[1])
runs, _ = _distinct(sweep, Path(sys.argv[2]))
out = []
for p in runs:
    t0 = time.perf_counter()
    try:
        setup = build(p.spec)
        setup.law()
        preflight(setup)
        setup.trials
    except PhilcError:  # refused before any trial (a random plant too stiff for dt): as in a sweep
        out.append((p.spec.law["kind"], None, None, 0))
        continue
    t1 = time.perf_counter()
    history = History(setup.run_grid, channels=tuple(p.spec.channel_names), cost=setup.run_cost)
    try:
        execute(None, setup, history, None, p.spec.periods, False, None, False)
    except PhilcError:  # diverged, rising cost: a result of the sweep, not a failure
        pass
    out.append((p.spec.law["kind"], t1 - t0, time.perf_counter() - t1, len(history)))
print(json.dumps(out))
"""


def _env(tmp: Path, structural: bool) -> dict[str, str]:
    env = dict(os.environ)
    env["PHILC_C_KERNELS"] = str(tmp / "c")
    env["PHILC_COMPILATION_CACHE"] = str(tmp / "jax")
    env["PHILC_STRUCTURAL"] = "1" if structural else "0"
    return env


def _setup_per_run(sweep: Path, structural: bool) -> list:
    with tempfile.TemporaryDirectory() as tmp:
        res = subprocess.run(
            [sys.executable, "-c", SETUP, str(sweep), str(Path(tmp) / "points")],
            env=_env(Path(tmp), structural),
            capture_output=True,
            text=True,
        )
    if res.returncode != 0:
        raise RuntimeError(res.stderr[-3000:])
    return json.loads(res.stdout.strip().splitlines()[-1])


def _rss_of_workers(pid: int, stop: threading.Event, peak: list) -> None:
    import psutil

    parent = psutil.Process(pid)
    while not stop.is_set():
        try:
            for child in parent.children(recursive=True):
                try:
                    peak[0] = max(peak[0], child.memory_info().rss)
                except psutil.Error:
                    pass
        except psutil.Error:
            return
        time.sleep(0.2)


def _sweep_wall(sweep: Path, cache: Path, out: Path, structural: bool) -> tuple[float, int, float]:
    t = time.perf_counter()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "philc.cli",
            "sweep",
            str(sweep),
            "--workers",
            "2",
            "--out",
            str(out),
        ],
        env=_env(cache, structural),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    stop, peak = threading.Event(), [0]
    watcher = threading.Thread(target=_rss_of_workers, args=(proc.pid, stop, peak), daemon=True)
    watcher.start()
    _, err = proc.communicate()
    wall = time.perf_counter() - t
    stop.set()
    if proc.returncode != 0:
        raise RuntimeError(err)
    trials = sum(
        len(list((d / "trials").glob("*.nc")))
        for d in (out / "points").iterdir()
        if not d.is_symlink() and (d / "trials").is_dir()
    )
    return wall, trials, peak[0] / 2**20


def _report(name: str, sweep: Path) -> None:
    print(f"\n## {name}\n")
    print("| | set-up per run, median (max) | law kinds: median set-up | periods per run, median |")
    print("| --- | --- | --- | --- |")
    for structural in (False, True):
        every = _setup_per_run(sweep, structural)
        rows = [r for r in every if r[1] is not None]
        refused = len(every) - len(rows)
        setup = np.array([r[1] for r in rows])
        by_kind = {}
        for kind, s, _, _ in rows:
            by_kind.setdefault(kind, []).append(s)
        kinds = ", ".join(f"{k} {np.median(v):.3f} s" for k, v in sorted(by_kind.items()))
        label = "one program per structure" if structural else "one per plant (PHILC_STRUCTURAL=0)"
        if refused:
            label += f" ({refused} of {len(every)} refused by preflight, not timed)"
        periods = np.median([r[2] for r in rows])
        print(
            f"| {label} | {np.median(setup):.3f} s ({setup.max():.2f} s) | {kinds} | "
            f"{periods:.3f} s |",
            flush=True,
        )
    print(
        f"\n| `philc sweep --workers 2` (with its figures) | cold: wall | warm: wall, median of "
        f"{WARM} (range) | trials/s (warm) | worker RSS, max |"
    )
    print("| --- | --- | --- | --- | --- |")
    for structural in (False, True):
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            cold, _, rss = _sweep_wall(sweep, tmp, tmp / "out0", structural)
            warm = [_sweep_wall(sweep, tmp, tmp / f"out{i + 1}", structural) for i in range(WARM)]
        walls = np.array([w for w, _, _ in warm])
        trials = warm[0][1]
        label = "one program per structure" if structural else "one per plant (PHILC_STRUCTURAL=0)"
        print(
            f"| {label} | {cold:.1f} s | {np.median(walls):.1f} s ({walls.min():.1f}-"
            f"{walls.max():.1f}) | {trials / np.median(walls):.0f} | "
            f"{max([rss] + [r for _, _, r in warm]):.0f} MiB |",
            flush=True,
        )


def main() -> int:
    if "--random-only" not in sys.argv[1:]:
        _report("examples/robustness_quick.toml (72 points, 52 distinct runs)", QUICK)
    if {"--random", "--random-only"} & set(sys.argv[1:]):
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "random.toml"
            base = ROOT / "src" / "philc" / "experiments" / "tracking.toml"
            path.write_text(RANDOM.format(base=base.as_posix()))
            _report("200 random plants, the paper's law", path)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The run store's cost per period, side by side: one trial file written by
``scipy.io.netcdf_file`` and by philc's own encoder (the same bytes), and a period's commit
(``RunStore.append``, sync "end") with the law state stored every period
(``STATE_INTERVAL = 0``) and at most once a second (the default). The paper's tracking problem
on a 10 ms grid, L-BFGS (whose state holds its curvature pairs). Medians.

    .venv/bin/python benchmarks/bench_store.py [--repeats 400]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from _timing import median_ms  # benchmarks/_timing.py (the script's folder)
from scipy.io import netcdf_file

import philc.store as store_mod
from philc._netcdf import _attribute, write_netcdf
from philc.engine.runner import run_spec
from philc.experiments.reproduce import paper_spec
from philc.store import RunStore
from philc.store.records import _record_file

PERIODS = 60


def _scipy_write(path: Path, variables: dict, attrs: dict) -> None:
    """What philc wrote with before 0.3 (the same file)."""
    with netcdf_file(path, "w", version=2) as f:
        for dims, value in variables.values():
            for dim, n in zip(dims, np.shape(value), strict=True):
                if dim not in f.dimensions:
                    f.createDimension(dim, n)
        for key, value in attrs.items():
            setattr(f, key, _attribute(key, value))
        for name, (dims, value) in variables.items():
            arr = np.asarray(value)
            arr = arr.astype(np.int32) if arr.dtype.kind in "iub" else arr.astype(np.float64)
            f.createVariable(name, arr.dtype.char, dims)[...] = arr


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=400)
    args = ap.parse_args()
    spec = paper_spec("tracking").with_(
        {"grid.dt": 0.01, "scheduler.periods": PERIODS, "law": {"kind": "lbfgs"}}
    )
    history = run_spec(spec, progress=False)
    variables, attrs = _record_file(history.records[-1], history.grid)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        a = median_ms(lambda: _scipy_write(tmp / "a.nc", variables, attrs), args.repeats)
        b = median_ms(lambda: write_netcdf(tmp / "b.nc", variables, attrs), args.repeats)
        same = (tmp / "a.nc").read_bytes() == (tmp / "b.nc").read_bytes()
        print("| one trial file | scipy.io.netcdf_file | philc._netcdf | ratio | same bytes |")
        print("| --- | --- | --- | --- | --- |")
        print(
            f"| {len(history.grid.t)} nodes, 2 channels | {a:.3f} ms | {b:.3f} ms | {b / a:.2f} | {same} |"
        )
        rows = []
        for label, interval in (("every period", 0.0), ("at most once a second", 1.0)):
            store_mod.STATE_INTERVAL = interval
            per = []
            for k in range(5):
                store = RunStore(tmp / f"run-{interval}-{k}", sync="end")
                store.acquire()
                store.create(spec, PERIODS, "bench")
                t = time.perf_counter()
                for rec in history.records:
                    store.append(rec, history.grid)
                store.save_state()
                per.append((time.perf_counter() - t) / PERIODS)
                store.release()
            rows.append((label, 1e3 * float(np.median(per))))
        print("\n| law state stored | commit per period (60 periods, median of 5 runs) |")
        print("| --- | --- |")
        for label, ms in rows:
            print(f"| {label} | {ms:.2f} ms |")


if __name__ == "__main__":
    main()

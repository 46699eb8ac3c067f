"""`philc run --force` replaces only a finished, failed or dead run, never one a live process
writes: two processes race for one directory at hundreds of random instants.

Two worker processes are started once (the JAX import and the first build are paid once);
each runs ``philc.cli.main`` in-process when told, at an instant of the system-wide monotonic
clock, so the two writers meet with sub-millisecond control over when. A runs `philc run` into a
fresh directory; B runs `philc run --force` into the same directory at an instant drawn
uniformly from a tenth of A's duration before it starts to three tenths after it ends. Each time:

- exactly one of them is refused with a line naming the lock and its holder; or B started
  after A had finished and replaced A's finished run (both succeed, B's run is the one there);
  or B ran whole before A took the lock, and A, without ``--force``, is refused because a run
  is there;
- the directory holds exactly one run, complete, every trial file's checksum verified, its
  summary and report those of that run (A and B plan different numbers of periods, so the
  survivor is known by its trials);
- `philc resume` on it succeeds (nothing to do).
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from philc.store import RunStore

A_PERIODS, B_PERIODS = 60, 40  # ~4 ms a period: A holds the lock ~0.25 s
CONFIG = """
name = "race"
[grid]
L = 1.0
dt = 0.01
[cost.tracking]
reference = "rest-to-rest"
[law]
kind = "variational-symmetry"
gain = 120.0
[scheduler]
periods = 12
"""
WORKER = textwrap.dedent(
    """
    import contextlib, io, json, os, sys, time
    from philc import cli
    print(json.dumps({"pid": os.getpid()}), flush=True)
    for line in sys.stdin:
        cmd = json.loads(line)
        while time.monotonic() < cmd["at"]:
            pass
        err, out = io.StringIO(), io.StringIO()
        start = time.monotonic()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            rc = cli.main(cmd["argv"])
        end = time.monotonic()
        print(json.dumps({"rc": rc, "err": err.getvalue(), "start": start, "end": end}),
              flush=True)
    """
)


class _Worker:
    def __init__(self) -> None:
        env = {**os.environ, "PHILC_PROGRESS": "0"}
        self.proc = subprocess.Popen(
            [sys.executable, "-c", WORKER],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        self.pid = json.loads(self._line())["pid"]

    def _line(self) -> str:
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        assert line, "a worker ended"
        return line

    def send(self, argv: list[str], at: float) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(json.dumps({"argv": argv, "at": at}) + "\n")
        self.proc.stdin.flush()

    def result(self) -> dict:
        return json.loads(self._line())

    def close(self) -> None:
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        self.proc.wait(timeout=30)


def _check_one_run(out: Path, periods: int) -> None:
    store = RunStore(out)
    meta = store.read_meta()
    assert meta["status"] == "complete" and meta["planned_periods"] == periods, meta
    assert len(store.trial_files()) == periods
    loaded = store.load_history(store.setup().run_grid)  # verifies every checksum
    assert [r.index for r in loaded.history.records] == list(range(1, periods + 1))
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["periods"]) == periods
    assert (out / "report.md").exists() and not (out / "run.lock").exists()


@pytest.mark.slow
def test_force_never_replaces_a_run_a_live_process_writes(tmp_path):
    cfg = tmp_path / "race.toml"
    cfg.write_text(CONFIG)
    a, b = _Worker(), _Worker()
    rng = random.Random(20261221)
    try:
        for w in (a, b):  # warm: compile once in each
            w.send(["run", str(cfg), "--out", str(tmp_path / f"warm{w.pid}"), "--no-figures"], 0)
            assert w.result()["rc"] == 0
        durations = []  # A's whole call as in the loop below: its periods, report, lock
        for _ in range(3):
            d = tmp_path / f"time{len(durations)}"
            a.send(
                ["run", str(cfg), "--out", str(d), "--no-figures", "--periods", str(A_PERIODS)], 0
            )
            r = a.result()
            durations.append(r["end"] - r["start"])
        span = sorted(durations)[1]
        counts = {
            "A refused by the lock": 0,
            "B refused by the lock": 0,
            "A refused: B's finished run there": 0,
            "B replaced A's finished run": 0,
        }
        for k in range(200):
            out = tmp_path / f"dir{k}"
            base = time.monotonic() + 0.05
            at_b = base + rng.uniform(-0.1 * span, 1.3 * span)  # before, during, after A
            run = ["run", str(cfg), "--out", str(out), "--no-figures", "--periods"]
            a.send([*run, str(A_PERIODS)], base)
            b.send([*run, str(B_PERIODS), "--force"], at_b)
            ra, rb = a.result(), b.result()
            refused = [(name, r) for name, r in (("A", ra), ("B", rb)) if r["rc"] != 0]
            if refused:
                assert len(refused) == 1, (ra, rb)
                name, r = refused[0]
                other = b if name == "A" else a
                assert r["rc"] == 2, r
                line = r["err"].strip()
                assert "\n" not in line, line  # one line
                if name == "A" and "already holds a run; pass --force" in line:
                    # B ran whole before A took the lock: A, without --force, keeps B's run
                    counts["A refused: B's finished run there"] += 1
                else:
                    assert f"{out}/run.lock is held" in line, line
                    assert f"process {other.pid} " in line or "not recorded itself" in line, line
                    counts[f"{name} refused by the lock"] += 1
                survivor = B_PERIODS if name == "A" else A_PERIODS
            else:  # B came after A's end: it replaced a finished run
                assert ra["end"] <= rb["end"], (ra, rb)
                counts["B replaced A's finished run"] += 1
                survivor = B_PERIODS
            _check_one_run(out, survivor)
            a.send(["resume", str(out), "--no-figures"], 0)
            resumed = a.result()
            assert resumed["rc"] == 0 and "nothing to do" in resumed["err"], resumed
        # the instants covered B first, B during A's run and B after it (one run of 200:
        # 5 / 127 / 14 / 54)
        assert counts["A refused by the lock"] > 0, counts
        assert counts["B refused by the lock"] > 0, counts
        assert counts["B replaced A's finished run"] > 0, counts
    finally:
        a.close()
        b.close()

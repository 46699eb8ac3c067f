"""What philc refuses and what it survives: damaged files, user errors, a full disk, kills."""

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from philc.cli import main
from philc.config import RunSpec
from philc.engine.runner import resume_run, run_spec
from philc.store import CorruptRunError, RunStore, open_run

PLUGIN = Path(__file__).resolve().parent / "plugins" / "slow_plant.py"
CONFIG = f"""
name = "durable"
plugins = ["{PLUGIN}"]
[grid]
dt = 0.01
[cost.tracking]
reference = "rest-to-rest"
[law]
kind = "lbfgs"
gain = 1000.0
[tail]
T = 1.0
[scheduler]
periods = {{periods}}
"""


def _toml(tmp_path: Path, periods: int = 6) -> Path:
    path = tmp_path / "durable.toml"
    path.write_text(CONFIG.format(periods=periods))
    return path


# A file-size limit stands in for a full disk (writes fail with EFBIG instead of ENOSPC); the
# child sets it itself, so no code runs between fork and exec of this (threaded) process. It
# stores the law's state every period (RunStore.state_interval 0), so that the growing state of L-BFGS
# is the file that meets the limit, in the middle of the run.
SMALL_DISK = (
    "import resource, runpy, signal, sys; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); "
    "import philc.store; philc.store.RunStore.state_interval = 0.0; "
    "n = int(sys.argv.pop(1)); resource.setrlimit(resource.RLIMIT_FSIZE, (n, n)); "
    "sys.argv[0] = 'philc'; runpy.run_module('philc.cli', run_name='__main__')"
)


def _cli(*args, delay=0.0, wait=True, limit=None):
    env = {**os.environ, "PHILC_TEST_DELAY": str(delay)}
    cmd = [sys.executable, "-m", "philc.cli", *args]
    if limit:
        cmd = [sys.executable, "-c", SMALL_DISK, str(limit), *args]
    if wait:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)


def _same(a_dir: Path, ref) -> None:
    got = open_run(a_dir)
    assert got.sizes["trial"] == len(ref)
    for var in ("u", "y", "x_after"):
        np.testing.assert_array_equal(
            got[var].values, np.stack([getattr(r, var) for r in ref.records]), var
        )
    np.testing.assert_array_equal(got["cost"].values, ref.costs)
    assert got["kind"].values.tolist() == ref.kinds


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    cfg = _toml(tmp_path_factory.mktemp("ref"))
    return run_spec(RunSpec.from_toml(cfg), progress=False)


def _done_run(tmp_path: Path) -> Path:
    out = tmp_path / "run"
    run_spec(_toml(tmp_path), out, progress=False)
    return out


def test_truncated_last_trial_is_moved_aside_and_run_again(tmp_path, reference):
    out = _done_run(tmp_path)
    last = out / "trials" / "00006.nc"
    last.write_bytes(last.read_bytes()[: last.stat().st_size // 2])
    h = resume_run(out, progress=False)
    assert any("moved to" in n and "period 6 runs again" in n for n in h.notes), h.notes
    assert len(list((out / "trials" / "corrupt").iterdir())) == 1
    _same(out, reference)


def test_a_damaged_trial_before_the_last_is_refused_naming_it(tmp_path):
    out = _done_run(tmp_path)
    mid = out / "trials" / "00003.nc"
    data = bytearray(mid.read_bytes())
    data[-40] ^= 0xFF  # one flipped byte in the signals
    mid.write_bytes(bytes(data))
    with pytest.raises(CorruptRunError, match=r"00003.nc: checksum mismatch.*period 3 of 6"):
        resume_run(out, periods=8, progress=False)
    res = _cli("resume", str(out), "--periods", "8")
    assert res.returncode == 2 and "00003.nc" in res.stderr and "Traceback" not in res.stderr


def test_derived_files_are_rebuilt(tmp_path):
    out = _done_run(tmp_path)
    summary = json.loads((out / "summary.json").read_text())
    (out / "summary.json").write_text("{garbage")
    (out / "run.json").write_text("not json")
    (out / "config.toml").unlink()
    res = _cli("resume", str(out), "--no-figures")
    assert res.returncode == 2 and "run.json" in res.stderr  # config.toml's copy lived in run.json
    run_spec(_toml(tmp_path), out, force=True, progress=False)
    (out / "config.toml").unlink()
    (out / "summary.json").unlink()
    h = resume_run(out, progress=False)
    assert any("config.toml was missing" in n for n in h.notes)
    assert any("summary.json was missing" in n for n in h.notes)
    assert json.loads((out / "summary.json").read_text())["periods"] == summary["periods"]
    (out / "run.json").write_text("{}")
    h = resume_run(out, progress=False)
    assert any(
        "run.json was not a philc run.json; rebuilt it from config.toml" in n for n in h.notes
    )
    assert json.loads((out / "run.json").read_text())["planned_periods"] == 6


@pytest.mark.parametrize(
    "case",
    [
        "binary config",
        "out is a file",
        "plot missing dir",
        "resume not a run",
        "ragged reference",
        "bad u0 channels",
    ],
)
def test_user_errors_are_one_paragraph_and_no_traceback(tmp_path, case, capsys):
    cfg = _toml(tmp_path)
    if case == "binary config":
        cfg.write_bytes(b"\x00\xff\xfegarbage")
        args, want = ("run", str(cfg)), "not a text file"
    elif case == "out is a file":
        target = tmp_path / "file"
        target.write_text("x")
        args, want = ("run", str(cfg), "--out", str(target)), "is a file, not a directory"
    elif case == "plot missing dir":
        args, want = ("plot", str(tmp_path / "nowhere")), "no such run directory"
    elif case == "resume not a run":
        (tmp_path / "empty").mkdir()
        args, want = ("resume", str(tmp_path / "empty")), "not a philc run directory"
    elif case == "ragged reference":
        cfg.write_text(
            cfg.read_text().replace(
                'reference = "rest-to-rest"',
                "reference = { t = [0.0, 4.0], values = [[0.0, 0.0], [1.0]] }",
            )
        )
        args, want = ("run", str(cfg)), "values` row 1"
    else:
        cfg.write_text(cfg.read_text().replace("[grid]", "[plant]\nx0 = [0.0, 0.0, 0.0]\n[grid]"))
        args, want = ("run", str(cfg)), "[plant] x0"
    if case == "binary config":  # the console script itself, with and without --debug
        res = _cli(*args)
        returncode, stderr = res.returncode, res.stderr
        assert "Traceback" in _cli(*args, "--debug").stderr
    else:  # the same main() in this process (a CLI process costs seconds of imports)
        returncode = main(list(args))
        stderr = capsys.readouterr().err
    assert returncode != 0 and want in stderr, stderr
    assert "Traceback" not in stderr and stderr.count("\n") <= 2, stderr


def test_plot_of_a_run_with_no_finished_period(tmp_path, capsys):
    out = tmp_path / "empty-run"
    proc = _cli(
        "run", str(_toml(tmp_path)), "--out", str(out), "--no-figures", delay=5.0, wait=False
    )
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not (out / "run.json").exists():
            time.sleep(0.05)
    finally:
        proc.kill()
        proc.wait()
    assert not RunStore(out).trial_files()
    assert main(["plot", str(out)]) == 0, capsys.readouterr().err
    assert "no period has finished yet" in (out / "report.md").read_text()
    capsys.readouterr()
    assert main(["status", str(out)]) == 0
    status = capsys.readouterr().out
    assert "0 of 6 periods" in status and "stale" in status


@pytest.mark.slow
def test_a_full_disk_fails_clearly_and_the_run_resumes(tmp_path, reference):
    out = tmp_path / "small-disk"
    res = _cli("run", str(_toml(tmp_path)), "--out", str(out), "--no-figures", limit=50_000)
    assert res.returncode == 2, res.stderr
    assert (
        "File too large" in res.stderr and str(out) in res.stderr and "Traceback" not in res.stderr
    )
    kept = len(RunStore(out).trial_files())
    assert 1 <= kept < 6
    assert not list(out.rglob("*.tmp")), "temporary files are removed"
    res = _cli("resume", str(out), "--no-figures")
    assert res.returncode == 0, res.stderr
    _same(out, reference)


def _holder(out: Path) -> int | None:
    holder = RunStore(out).lock_holder()
    return None if holder is None else holder.get("pid")


KILLS = 8  # each a fresh CLI process (~2.5 s): 8 keep both phases (4 each) in the suite's budget


@pytest.mark.slow
def test_random_kills_lose_nothing(tmp_path):
    """A run SIGKILLed 8 times at random instants, resumed after each: every period committed
    before a kill survives, and the result equals an uninterrupted run. Half the kills land
    0-1 s after the process took the lock (building, compiling), half 0-0.25 s after its 1st-3rd
    new period was committed (inside a trial or a write); events, not wall time, pick the phase,
    so the test means the same on a loaded machine."""
    cfg = _toml(tmp_path, periods=60)
    out = tmp_path / "killed"
    rng = random.Random(20261214)
    kills, committed, phases = 0, 0, []
    env = {**os.environ, "PHILC_TEST_DELAY": "0.1"}
    while kills < KILLS:
        started = (out / "run.json").exists()
        args = ("resume", str(out)) if started else ("run", str(cfg), "--out", str(out), "--force")
        phase = ("start", "trial")[kills % 2]  # half and half; the instants are random
        log = tmp_path / f"log{kills}.txt"
        with open(log, "w") as fh:
            proc = subprocess.Popen(
                [sys.executable, "-m", "philc.cli", *args, "--no-figures"],
                stdout=fh,
                stderr=fh,
                env=env,
            )
            deadline = time.time() + 120
            while proc.poll() is None and _holder(out) != proc.pid and time.time() < deadline:
                time.sleep(0.005)
            before = len(RunStore(out).trial_files())
            if phase == "start":
                time.sleep(rng.uniform(0.0, 1.0))
            else:
                target = before + rng.randint(1, 3)
                while proc.poll() is None and len(RunStore(out).trial_files()) < target:
                    time.sleep(0.005)
                time.sleep(rng.uniform(0.0, 0.25))
            finished = proc.poll() is not None
            if finished:
                assert proc.returncode == 0, log.read_text()
            else:
                proc.send_signal(signal.SIGKILL)
            proc.wait()
        now = len(RunStore(out).trial_files())
        assert now >= committed, "a committed period was lost"
        phases.append((phase, now - before))
        committed = now
        if finished:
            break
        kills += 1
    res = _cli("resume", str(out), "--no-figures")
    assert res.returncode == 0, res.stderr
    ref = run_spec(RunSpec.from_toml(cfg), progress=False)
    _same(out, ref)
    assert kills == KILLS and committed < 60, (kills, committed)
    assert {p for p, _ in phases} == {"start", "trial"}


@pytest.mark.parametrize("stage", ["before final_input", "before summary", "before status"])
def test_a_kill_during_finalization_is_finished_by_resume(tmp_path, reference, stage):
    """Each write of the finalization is atomic, so a kill between the last trial and the end
    leaves one of three states; resume finishes each (final_input.nc, status complete)."""
    out = _done_run(tmp_path)
    store = RunStore(out)
    final = np.asarray(read_final(out))
    meta = store.read_meta()
    meta["status"] = "running"
    if stage == "before final_input":
        (out / "final_input.nc").unlink()
        (out / "summary.json").unlink()
    elif stage == "before summary":
        (out / "summary.json").unlink()
    store.write_meta(meta)
    got = resume_run(out, progress=False)
    assert any("not finalized" in n for n in got.notes), got.notes
    meta = RunStore(out).read_meta()
    assert meta["status"] == "complete" and meta["completed_periods"] == 6
    np.testing.assert_array_equal(read_final(out), final)
    assert len(json.loads((out / "summary.json").read_text())["periods"]) == 6
    _same(out, reference)
    again = resume_run(out, progress=False)
    assert any("nothing to do" in n for n in again.notes), again.notes


def read_final(out: Path) -> np.ndarray:
    import xarray as xr

    with xr.open_dataset(out / "final_input.nc", engine="scipy") as ds:
        return ds["u"].values.copy()


def test_a_failed_write_of_period_k_leaves_the_store_consistent(tmp_path, reference, monkeypatch):
    """The trial file of period 3 cannot be written (disk full): summary.json lists periods 1-2
    only, states/ holds nothing for period 3, and resume gives the uninterrupted run."""
    import philc.store.rundir as store_mod
    from philc.store import StoreWriteError

    real = store_mod._atomic_write_file

    def failing(path, *args, **kwargs):
        if path.parent.name == "trials" and path.name == "00003.nc":
            raise StoreWriteError(f"cannot write `{path}`: No space left on device")
        return real(path, *args, **kwargs)

    monkeypatch.setattr(store_mod, "_atomic_write_file", failing)
    out = tmp_path / "run"
    with pytest.raises(StoreWriteError) as info:
        run_spec(_toml(tmp_path), out, progress=False)
    assert len(info.value.history) == 2
    summary = json.loads((out / "summary.json").read_text())
    assert [p["index"] for p in summary["periods"]] == [1, 2]
    assert [p.name for p in RunStore(out).trial_files()] == ["00001.nc", "00002.nc"]
    assert "00003.nc" not in [p.name for p in RunStore(out).state_files()]
    assert RunStore(out).read_meta()["status"] == "failed"
    monkeypatch.setattr(store_mod, "_atomic_write_file", real)
    resume_run(out, progress=False)
    _same(out, reference)


@pytest.mark.parametrize("sync", ["period", "end"])
def test_sync_modes_write_the_same_run_and_differ_in_when_it_reaches_the_disk(
    tmp_path, reference, monkeypatch, sync
):
    """``sync = "period"`` syncs each period's trial file (and folder) before it counts;
    ``"end"`` (sweeps) syncs none of them and flushes the file system once, before the status
    "complete" is written. The run is the same either way, and resume keeps the mode."""
    import philc.store.rundir as store_mod

    fsyncs, flushes = [], []
    real_fsync, real_flush = os.fsync, store_mod.sync_filesystem
    monkeypatch.setattr(os, "fsync", lambda fd: (fsyncs.append(fd), real_fsync(fd))[1])

    def flush(path):
        flushes.append(RunStore(path).read_meta()["status"])
        real_flush(path)

    monkeypatch.setattr(store_mod, "sync_filesystem", flush)
    counts = {}
    for periods in (3, 6):
        fsyncs.clear()
        out = tmp_path / f"run{periods}"
        run_spec(_toml(tmp_path, periods=periods), out, progress=False, sync=sync)
        counts[periods] = len(fsyncs)
    _same(tmp_path / "run6", reference)
    more = counts[6] - counts[3]
    if sync == "period":
        assert more >= 2 * 3 and flushes == []  # the trial file and its folder, each period
    else:  # the same fixed writes (run.json, summary, final input) whatever the periods
        assert more == 0 and flushes == ["running", "running"]  # once per run, before "complete"
    out = tmp_path / "run3"
    assert RunStore(out).read_meta()["sync"] == sync
    resume_run(out, periods=6, progress=False)
    _same(out, reference)
    assert RunStore(out).read_meta()["sync"] == sync

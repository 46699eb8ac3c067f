"""Every law kind runs from TOML with `philc run`, survives SIGKILL and resumes bit for bit."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from philc import __version__
from philc.config import ConfigError, RunSpec
from philc.engine.runner import resume_run, run_spec
from philc.store import RunStore, open_run

PLUGIN = Path(__file__).resolve().parent / "plugins" / "slow_plant.py"
PERIODS = 6
BASE = f"""
name = "{{name}}"
plugins = ["{PLUGIN}"]
[grid]
dt = 0.01
[cost.tracking]
reference = "rest-to-rest"
[scheduler]
periods = {PERIODS}
"""
LAWS = {
    "variational-symmetry": '[law]\nkind = "variational-symmetry"\ngain = 120.0\nrepeats = 2\n[noise]\nstd = 1e-3\nseed = 7\n',
    "lbfgs": '[law]\nkind = "lbfgs"\ngain = 1000.0\n[tail]\nT = 1.0\nw = 1.0\n',
    "bb": '[law]\nkind = "bb"\ngain = 120.0\n[tail]\nT = 1.0\n',
    "ptype": '[law]\nkind = "ptype"\ngain = 2.0\ncutoff = 2.0\n',
    "model-gradient": '[law]\nkind = "model-gradient"\ngain = 120.0\n[law.model]\nb1 = 2.5\nKD = [10.0, 3.0]\n',
    "norm-optimal": '[law]\nkind = "norm-optimal"\nmaxiter = 5\nrtol = 1e-6\n',
    "huo": '[law]\nkind = "huo"\ngain = 120.0\n',
    "model-curvature": '[law]\nkind = "model-curvature"\n[law.model]\nb1 = 2.5\n[tail]\nT = 1.0\n',
}


def _toml(tmp_path: Path, kind: str) -> Path:
    path = tmp_path / f"{kind}.toml"
    path.write_text(BASE.format(name=kind) + LAWS[kind])
    return path


def _cli(*args: str, delay: float = 0.0, wait: bool = True):
    env = {**os.environ, "PHILC_TEST_DELAY": str(delay)}
    cmd = [sys.executable, "-m", "philc.cli", *args]
    if wait:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)


def _kill_after(out: Path, proc: subprocess.Popen, files: int) -> int:
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "trials").glob("[0-9]*.nc"))) < files:
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    return len(RunStore(out).trial_files())


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(LAWS))
def test_every_law_resumes_after_sigkill_bit_for_bit(tmp_path, kind):
    cfg = _toml(tmp_path, kind)
    out = tmp_path / "killed"
    proc = _cli("run", str(cfg), "--out", str(out), "--no-figures", delay=0.3, wait=False)
    kept = _kill_after(out, proc, 3)
    assert 3 <= kept < PERIODS, "the kill must land mid-run"
    assert json.loads((out / "run.json").read_text())["status"] == "running"
    assert RunStore(out).lock_holder() is not None  # the dead writer's lock is left behind

    # resumed in this process (the CLI's resume after SIGKILL: test_durability, test_cli)
    resumed = resume_run(out, progress=False)
    assert any("stale lock" in n for n in resumed.notes)  # ... and taken over, saying so
    ref = run_spec(RunSpec.from_toml(cfg), progress=False)
    got = open_run(out)
    assert got.sizes["trial"] == len(ref) == PERIODS
    for var in ("u", "y", "x_start", "x_after"):
        want = np.stack([getattr(r, var) for r in ref.records])
        np.testing.assert_array_equal(got[var].values, want, err_msg=var)
    for var in ("cost", "delta_t", "t0"):
        np.testing.assert_array_equal(got[var].values, [getattr(r, var) for r in ref.records], var)
    assert got["kind"].values.tolist() == ref.kinds
    if kind == "lbfgs":
        assert "rejected" in ref.kinds  # rejected candidates are part of the resumed history
    stored = RunStore(out).load_history(ref.grid).history
    assert stored.final_state.same_as(ref.final_state)
    assert json.loads((out / "run.json").read_text())["status"] == "complete"
    assert RunStore(out).lock_holder() is None


def test_resume_refuses_an_edited_configuration(tmp_path):
    cfg = _toml(tmp_path, "variational-symmetry")
    out = tmp_path / "run"
    run_spec(cfg, out, periods=2, progress=False)
    text = (out / "config.toml").read_text()
    edited = text.replace("b1 = 2.292", "b1 = 2.5").replace("b = 0.05", "b = 0.02")
    edited = edited.replace("gain = 120.0", "gain = 60.0")
    assert edited != text
    (out / "config.toml").write_text(edited)
    with pytest.raises(ConfigError) as info:
        resume_run(out, periods=4, progress=False)
    msg = str(info.value)
    for key in ("plant.b1", "scheduler.b", "law.gain"):
        assert key in msg, msg
    assert len(RunStore(out).trial_files()) == 2  # nothing was run or mixed in
    res = _cli("resume", str(out))
    assert res.returncode == 2 and "plant.b1: 2.292 -> 2.5" in res.stderr
    assert "Traceback" not in res.stderr


def test_resume_of_a_finished_run_changes_nothing(tmp_path):
    out = tmp_path / "done"
    run_spec(_toml(tmp_path, "ptype"), out, periods=2, progress=False)
    before = {p.name: p.stat().st_mtime_ns for p in (out / "trials").iterdir()}
    summary = (out / "summary.json").read_bytes()
    res = _cli("resume", str(out), "--no-figures")
    assert res.returncode == 0 and "nothing to do" in res.stderr
    assert {p.name: p.stat().st_mtime_ns for p in (out / "trials").iterdir()} == before
    assert (out / "summary.json").read_bytes() == summary


def test_resume_can_extend_a_run(tmp_path):
    cfg = _toml(tmp_path, "bb")
    out = tmp_path / "ext"
    run_spec(cfg, out, periods=3, progress=False)
    h = resume_run(out, periods=6, progress=False)
    ref = run_spec(RunSpec.from_toml(cfg).with_({"scheduler.periods": 6}), progress=False)
    names = [f.name for f in RunStore(out).state_files()]
    assert names[-1] == "00006.nc" and len(names) <= 2  # the last period's, and at most two
    np.testing.assert_array_equal(
        np.stack([r.u for r in h.records]), np.stack([r.u for r in ref.records])
    )


@pytest.mark.slow
def test_a_second_writer_is_refused_while_the_first_runs(tmp_path):
    cfg = _toml(tmp_path, "ptype")
    out = tmp_path / "busy"
    proc = _cli(
        "run", str(cfg), "--out", str(out), "--no-figures", "--periods", "60", delay=0.5, wait=False
    )
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not (out / "run.lock").exists():
            time.sleep(0.01)
        for args in (("run", str(cfg), "--out", str(out), "--force"), ("resume", str(out))):
            res = _cli(*args, "--no-figures")
            assert res.returncode == 2, res.stderr
            assert f"process {proc.pid}" in res.stderr and "being written" in res.stderr
    finally:
        proc.kill()
        proc.wait()


@pytest.mark.parametrize("damage", ["missing", "torn"])
def test_missing_law_state_is_recomputed_from_the_trials(tmp_path, damage):
    """States are renamed into place without fsync (a cache of the trials): after a power cut
    one may be gone, empty or cut short; resume recomputes it."""
    cfg = _toml(tmp_path, "huo")
    out = tmp_path / "nostate"
    run_spec(cfg, out, periods=4, progress=False)
    files = sorted((out / "states").iterdir())
    for f in files:
        if damage == "missing":
            f.unlink()
    if damage == "torn":
        last = files[-1].read_bytes()
        files[-1].write_bytes(last[: len(last) // 2])
        files[-2].write_bytes(b"")
    h = resume_run(out, periods=6, progress=False)
    assert any("recomputed" in n for n in h.notes)
    ref = run_spec(RunSpec.from_toml(cfg).with_({"scheduler.periods": 6}), progress=False)
    assert h.final_state.same_as(ref.final_state)


def test_a_run_killed_while_it_was_created_resumes(tmp_path):
    """Killed in ``RunStore.create`` after run.json, before trials/ and states/ exist (found
    by a killed sweep in CI): resume runs every period and gives the uninterrupted run."""
    import shutil

    cfg = _toml(tmp_path, "variational-symmetry")
    out = tmp_path / "early"
    spec = RunSpec.from_toml(cfg).with_({"scheduler.periods": 3})
    store = RunStore(out)
    store.create(spec, 3, __version__)
    shutil.rmtree(out / "trials")
    shutil.rmtree(out / "states")
    h = resume_run(out, progress=False)
    ref = run_spec(spec, progress=False)
    assert len(h) == 3 and h.final_state.same_as(ref.final_state)
    assert [p.name for p in RunStore(out).trial_files()] == ["00001.nc", "00002.nc", "00003.nc"]


@pytest.mark.parametrize("interval", [0.0, float("inf")])
def test_law_states_are_stored_at_most_once_an_interval_and_with_the_last_period(
    tmp_path, monkeypatch, interval
):
    """With ``RunStore.state_interval`` 0 every period stores its state (the newest two kept); with an
    interval no run reaches, the first period's and the last's only."""
    import philc.store.rundir as store_mod

    monkeypatch.setattr(store_mod.RunStore, "state_interval", interval)
    out = tmp_path / "states"
    run_spec(_toml(tmp_path, "lbfgs"), out, periods=5, progress=False)
    names = [f.name for f in RunStore(out).state_files()]
    assert names == (["00004.nc", "00005.nc"] if interval == 0 else ["00001.nc", "00005.nc"])


def test_an_interrupted_run_stores_the_state_of_its_last_period(tmp_path, monkeypatch):
    """Ctrl-C after period 3 (between two stored states): the state after period 3 is written
    on the way out, so resume need not replay."""
    import philc.store.rundir as store_mod

    monkeypatch.setattr(store_mod.RunStore, "state_interval", float("inf"))
    out = tmp_path / "ctrl-c"

    def stop(rec):
        if rec.index == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_spec(_toml(tmp_path, "huo"), out, periods=6, progress=False, on_record=stop)
    assert [f.name for f in RunStore(out).state_files()] == ["00001.nc", "00003.nc"]
    h = resume_run(out, progress=False)
    assert not any("recomputed" in n for n in h.notes), h.notes


def test_a_stop_whose_exception_was_dropped_ends_the_run_after_its_period(tmp_path):
    """SIGTERM's KeyboardInterrupt can land in a finalizer, where Python prints it and goes
    on; the handler also records the stop (philc._interrupt), and the run ends after the
    period with the status a Ctrl-C gives."""
    import json

    from philc import _interrupt

    out = tmp_path / "dropped"

    def dropped(rec):
        if rec.index == 3:
            _interrupt.request("SIGTERM")  # what the handler records; its raise was "ignored"

    try:
        with pytest.raises(KeyboardInterrupt, match="SIGTERM"):
            run_spec(_toml(tmp_path, "huo"), out, periods=6, progress=False, on_record=dropped)
    finally:
        _interrupt.clear()
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "interrupted" and meta["completed_periods"] == 3
    assert len(resume_run(out, progress=False)) == 6  # and it resumes


@pytest.mark.parametrize(
    "kind", ["huo", "lbfgs", "bb", "variational-symmetry", "lbfgs-step", "model-curvature"]
)
def test_resume_replays_the_updates_after_the_newest_stored_state(tmp_path, monkeypatch, kind):
    """A run killed after period 4 whose newest stored state is period 1's (what a SIGKILL
    between two stored states leaves): resume replays periods 2-4 from it, each update checked
    against the digests, and finishes as the uninterrupted run, bit for bit. The replay shows
    each update what the run showed it: the noise estimated from the periods before (L-BFGS
    judges costs against it: without it the replay is refused at period 2; sensor noise and
    repeats with the paper's law), under the safety envelope's trust region (``lbfgs-step``)."""
    import philc.store.rundir as store_mod

    monkeypatch.setattr(store_mod.RunStore, "state_interval", float("inf"))
    if kind == "lbfgs-step":
        cfg = tmp_path / "step.toml"
        cfg.write_text(BASE.format(name=kind) + LAWS["lbfgs"] + "[safety]\nstep = 0.0002\n")
    else:
        cfg = _toml(tmp_path, kind)
    out = tmp_path / "killed"
    run_spec(cfg, out, periods=6, progress=False)
    for name in ("00005.nc", "00006.nc"):  # as if killed after period 4 was committed
        (out / "trials" / name).unlink()
    (out / "states" / "00006.nc").unlink()
    h = resume_run(out, progress=False)
    assert any("from the state after period 1 (3 updates replayed)" in n for n in h.notes), h.notes
    ref = run_spec(RunSpec.from_toml(cfg).with_({"scheduler.periods": 6}), progress=False)
    assert h.final_state.same_as(ref.final_state)
    np.testing.assert_array_equal(
        np.stack([r.u for r in h.records]), np.stack([r.u for r in ref.records])
    )

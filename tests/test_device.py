"""The real-time device loop, the stand-in device, and what a device fault does."""

import asyncio
import json
import re
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import philc
from philc.plants.realtime import DeviceError, RealtimeDevice

pytest.importorskip("mujoco")

sys.path.insert(0, str(Path(__file__).resolve().parent / "plugins"))
from faulty_device import KD, KP, FaultyDevice, paper_standin  # noqa: E402

GRID = philc.TimeGrid(L=0.4, dt=2e-3)
#: Tests of anything but lateness take every trial as it comes: the suite shares 2 cores, and a
#: trial repeated for late ticks (the machine's load) is not what they check.
LOOSE = GRID.n_nodes
PLUGIN = Path(__file__).resolve().parent / "plugins" / "faulty_device.py"


@pytest.fixture(scope="module")
def standin():
    with paper_standin() as dev:
        yield dev


def _u(grid=GRID):
    t = grid.t
    return np.column_stack(
        [20 * np.sin(2 * np.pi * t / grid.L), 8 * np.sin(4 * np.pi * t / grid.L)]
    )


def _settle(rt):
    rt.rest(1e-3, 10.0)


def test_resampled_output_equals_the_simulated_trial(standin):
    """The stand-in runs the paper's arm against the wall clock (0.5 ms physics, input held
    over each physics step as the device receives it); philc's 500 Hz loop resampled onto the
    grid agrees with MujocoPlant's offline trial (input interpolated between nodes) to the
    output's largest motion in 1.5 grid steps + 1 ms (measured: 2e-4 rad of 0.05, idle)."""
    from philc.plants.mjcf import paper_arm_mjcf
    from philc.plants.mujoco_plant import MujocoPlant

    rt = RealtimeDevice(standin, GRID, 2, max_late=LOOSE)
    sim = MujocoPlant(paper_arm_mjcf(), GRID, ["tau1", "tau2"], ["theta1", "theta2"], KP, KD)
    ref = sim.run(_u())
    # the claim is for a loop that kept its ticks within a step (jitter <= 2 ms): up to five
    # trials, the first that did is judged; a machine that did in none cannot check it
    for _ in range(5):
        _settle(rt)
        trial = rt.run(_u())
        if trial.timing["max_jitter"] <= GRID.dt:
            break
    else:
        pytest.skip(f"the loop did not keep its ticks within 2 ms in 5 trials: {trial.timing}")
    # the device holds each command over its tick where the simulation interpolates: half a
    # step of delay; a late tick holds one longer by its jitter (at most a step, above).
    # Allowed: the output's largest motion in 1.5 steps + 1 ms (or the jitter, when larger)
    speed = np.max(np.abs(np.gradient(ref.y, GRID.dt, axis=0)), axis=0)
    err = np.max(np.abs(trial.y - ref.y), axis=0)
    slack = 1.5 * GRID.dt + max(1e-3, trial.timing["max_jitter"])
    assert np.all(err <= speed * slack), (err, speed, trial.timing)
    assert np.all(err < 0.1 * np.ptp(ref.y, axis=0)), (err, trial.timing)
    timing = trial.timing
    assert timing["ticks"] + timing["missed"] == GRID.n_nodes
    assert {"late", "max_jitter", "median_jitter", "repeated", "faults"} <= set(timing)
    assert trial.x is not None and trial.x.shape == (GRID.n_nodes, 4)


def test_the_wait_runs_on_the_clock_until_the_ball(standin):
    rt = RealtimeDevice(standin, GRID, 2, max_late=LOOSE)
    _settle(rt)
    rt.run(_u())
    t = time.monotonic()
    rest = rt.rest(0.01, 10.0)
    wall = time.monotonic() - t
    assert rest.reached and rest.distance <= 0.01
    # the wait is the tick clock's time, ticks the loop skipped on a loaded machine included
    ticks = rest.timing["ticks"] + rest.timing["missed"]
    assert rest.delta_t == pytest.approx(ticks * GRID.dt)
    # it waited in real time: never faster than the tick clock (the upper bound is a guard
    # against a hang; a loaded machine adds its set-up time)
    assert rest.delta_t - GRID.dt <= wall <= rest.delta_t + 5.0, (wall, rest.timing)
    assert rest.y.shape == (rest.timing["ticks"], 2)


@pytest.mark.parametrize(
    ("mode", "want"),
    [
        ("raise", "RuntimeError: bus error (injected)"),
        ("nan", "channel 1 read nan"),
        ("short", "has 1 values, expected 2"),
    ],
)
def test_a_fault_is_retried_once_then_stops_naming_trial_and_sample(standin, mode, want):
    """A device that keeps failing: stop() at the fault, a wait (which fails as well, the
    fault persisting), and the run stops with both named."""
    dev = FaultyDevice(standin, mode, at=50)
    rt = RealtimeDevice(dev, GRID, 2, max_late=LOOSE, retries=1)
    stops = standin.stops
    with pytest.warns(philc.errors.PhilcWarning, match="retrying after a wait"):
        with pytest.raises(DeviceError, match=re.escape(want)) as info:
            rt.run(_u())
    msg = str(info.value)
    # sample 49 is the 50th call: later only if ticks were missed before it (a loaded machine)
    assert int(re.search(r"trial 1 at sample (\d+)", msg).group(1)) >= 49, msg
    assert "the run stops" in msg, msg
    assert standin.stops >= stops + 2  # stop() at each fault


def test_retries_spent_stop_the_run(standin):
    """Faults in every attempt's trial (not in the waits): after retries + 1 attempts."""
    dev = FaultyDevice(standin, "raise", at=50, times=2, in_waits=False)
    rt = RealtimeDevice(dev, GRID, 2, max_late=LOOSE, retries=1)
    rt._ball = (0.05, 10.0, None)
    with pytest.warns(philc.errors.PhilcWarning, match="retrying"):
        with pytest.raises(DeviceError, match=r"the run stops after 2 attempts"):
            rt.run(_u())


def test_a_single_fault_is_retried_and_the_trial_completes(standin):
    dev = FaultyDevice(standin, "raise", at=30, times=1)
    rt = RealtimeDevice(dev, GRID, 2, max_late=LOOSE, retries=1)
    with pytest.warns(philc.errors.PhilcWarning, match="device fault in trial 1 at sample"):
        trial = rt.run(_u())
    assert trial.timing["faults"] == 1 and np.all(np.isfinite(trial.y))


def test_a_hang_stops_the_device_within_the_timeout(standin):
    dev = FaultyDevice(standin, "hang", at=20)
    rt = RealtimeDevice(dev, GRID, 2, max_late=LOOSE, timeout=0.3)
    stops = standin.stops
    with pytest.raises(DeviceError, match=r"did not answer for 0.3 s \(sample \d+\)"):
        rt.run(_u())
    # stopped after the device had not answered for the timeout, not before (and, a guard
    # against waiting forever, within seconds of it)
    assert 0.3 <= dev.stopped_at - dev.hung_at <= 0.3 + 5.0, (dev.hung_at, dev.stopped_at)
    assert standin.stops == stops + 1


def test_ctrl_c_during_a_trial_stops_the_device_and_sends_nothing_more(standin):
    import _thread
    import threading

    dev = FaultyDevice(standin)  # no fault: counts the calls
    rt = RealtimeDevice(dev, GRID, 2, max_late=LOOSE)
    stops = standin.stops

    def interrupt_once_running() -> None:  # an event, not a wall time: early in the 0.4 s trial
        while dev.calls < 5:
            time.sleep(0.001)
        _thread.interrupt_main()

    # interrupt_main does nothing while SIGINT is ignored, as it is in a process started in
    # the background by a shell (a CI job): Python's Ctrl-C handler for the test's duration
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        threading.Thread(target=interrupt_once_running, daemon=True).start()
        with pytest.raises(KeyboardInterrupt):
            rt.run(_u())
    finally:
        signal.signal(signal.SIGINT, previous)
    calls = dev.calls
    assert 0 < calls < GRID.n_nodes and standin.stops >= stops + 1
    time.sleep(0.2)
    assert dev.calls == calls  # the tick thread sent nothing after the interrupt


class _AsyncDevice:
    """The stand-in behind an asyncio driver's interface (async exchange and stop)."""

    def __init__(self, inner):
        self.inner, self.rest_point, self.stops = inner, inner.rest_point, 0

    async def exchange(self, u):
        await asyncio.sleep(0)
        return self.inner.exchange(u)

    async def stop(self):
        self.stops += 1
        self.inner.stop()


def test_an_asyncio_device_is_driven_as_a_blocking_one(standin):
    dev = _AsyncDevice(standin)
    rt = philc.SafePlant(
        RealtimeDevice(dev, GRID, 2, max_late=LOOSE), philc.Safety(y_upper=[0.01, 1.0])
    )
    _settle(rt.plant)  # an async wait as well
    trial = rt.run(_u())
    assert trial.timing["ticks"] + trial.timing["missed"] > 10 and np.all(np.isfinite(trial.y))
    assert trial.unsafe is not None and dev.stops == 1  # the async stop() ran


def test_a_trial_with_too_many_late_ticks_is_run_again(standin):
    """Ten exchanges of 30 ms (three ticks each, at 100 Hz) make the first attempt late; it is
    discarded, the arm waits, and the repeat (on time) is the period's trial."""
    grid = philc.TimeGrid(L=0.4, dt=0.01)  # 100 Hz: late by > 5 ms only when made so
    dev = FaultyDevice(standin, "slow", at=10, times=10)
    dev.delay = 0.03
    rt = RealtimeDevice(dev, grid, 2, max_late=5)
    rt._ball = (0.01, 10.0, None)  # the scheduler's ball, as after a first wait
    try:
        trial = rt.run(_u(grid))
    except DeviceError as exc:  # every repeat late as well: the machine's load, not the rule
        if "cannot keep" not in str(exc):
            raise
        pytest.skip(f"this machine did not keep 100 Hz in any repeat: {exc}")
    assert trial.timing["repeated"] >= 1 and trial.timing["discarded_late"][0] > 5
    assert trial.timing["late"] <= 5  # else it would have been run again


def test_the_envelope_aborts_a_device_trial_at_the_sample(standin):
    rt = philc.SafePlant(
        RealtimeDevice(standin, GRID, 2, max_late=LOOSE), philc.Safety(y_upper=[0.01, 1.0])
    )
    _settle(rt.plant)
    stops = standin.stops
    trial = rt.run(_u())
    assert trial.unsafe is not None and "stop() was called" in trial.unsafe
    k = int(trial.unsafe.split("at sample ")[1].split(" ")[0])
    assert 0 < k < GRID.n_nodes - 1
    assert trial.timing["ticks"] + trial.timing["missed"] == k + 1
    assert standin.stops == stops + 1
    # after the abort nothing is measured: the output is held at the last reading (from its
    # time stamp on, a little after tick k on a loaded machine)
    tail = trial.y[k + 10 :]
    np.testing.assert_array_equal(tail, np.broadcast_to(tail[-1], tail.shape))


def _toml(tmp_path, periods=4):
    text = f"""
name = "rig"
[plant]
model = "device"
factory = "{PLUGIN}:from_env"
channels = ["theta1", "theta2"]
[plant.args]
KP = [120.0, 60.0]
KD = [40.0, 12.0]
[grid]
L = 0.3
dt = 2e-3
[cost.tracking.waypoints]
times = [0.0, 0.15, 0.3]
values = [[0.0, 0.0], [0.1, -0.1], [0.0, 0.0]]
[law]
kind = "lbfgs"
[scheduler]
kind = "repetitive"
b = 0.02
max_wait = 5.0
periods = {periods}
[device]
retries = 0
max_late = 1000   # the suite shares 2 cores: no repeats for late ticks here
"""
    path = tmp_path / "rig.toml"
    path.write_text(text)
    return path


@pytest.mark.slow
def test_a_device_run_from_toml_stops_on_a_fault_and_resumes(tmp_path, monkeypatch):
    from philc.engine.runner import resume_run, run_spec
    from philc.store import RunStore

    monkeypatch.setenv("PHILC_TEST_FAULT", "raise:400")
    out = tmp_path / "run"
    # the 400th exchange falls in trial 3 or, on a loaded machine, in the wait after it (the
    # waits run on the wall clock): either way the error names the period
    fault = r"period (\d+) .*device fault in trial \1(, in the wait after it)? at"
    with pytest.raises(DeviceError, match=fault) as info:
        run_spec(_toml(tmp_path), out, progress=False)
    store = RunStore(out)
    assert len(store.trial_files()) == info.value.trial - 1
    assert store.read_meta()["status"] == "failed"
    monkeypatch.delenv("PHILC_TEST_FAULT")
    done = resume_run(out, progress=False)
    assert len(done) == 4 and RunStore(out).read_meta()["status"] == "complete"
    summary = json.loads((out / "summary.json").read_text())
    assert all("timing" in p and p["timing"]["ticks"] > 0 for p in summary["periods"])
    assert done.nominal_costs[-1] < done.nominal_costs[0]
    # reading the run back (status, report) does not connect to the device: its rest point
    # was stored at the start
    from philc.engine.runner import finish
    from philc.experiments.status import status_text

    monkeypatch.setenv("PHILC_TEST_FAULT", "no-connection")
    assert "4 of 4 periods" in status_text(out)
    finish(out, figures=False)
    assert "Device timing over 4 trials" in (out / "report.md").read_text()


def test_device_keys_are_checked():
    from philc.config import ConfigError, RunSpec

    example = RunSpec.from_toml(Path(__file__).parents[1] / "examples" / "standin_rig.toml")
    assert example.device is not None and example.safety["u_rate"] == 3000.0

    base = {
        "plant": {"model": "device", "factory": f"{PLUGIN}:from_env", "channels": ["a", "b"]},
        "cost": {"tracking": {"reference": "rest-to-rest"}},
    }
    with pytest.raises(ConfigError, match=r"\[plant\] factory.*no callable 'nope'"):
        RunSpec.from_dict({**base, "plant": {**base["plant"], "factory": f"{PLUGIN}:nope"}})
    with pytest.raises(ConfigError, match=r"\[device\] retries"):
        RunSpec.from_dict({**base, "device": {"retries": -1}})
    with pytest.raises(ConfigError, match=r"\[device\].*model = \"device\" only"):
        RunSpec.from_dict({"cost": base["cost"], "device": {"retries": 1}})
    with pytest.raises(ConfigError, match=r"\[noise\].*simulated plants"):
        RunSpec.from_dict({**base, "noise": {"std": 0.001}})


@pytest.mark.slow
def test_the_stand_in_exits_with_its_parent(tmp_path):
    """A killed parent leaves no physics process behind (the stand-in checks every 0.5 s)."""
    import signal
    import subprocess

    psutil = pytest.importorskip("psutil")
    script = (
        f"import sys, time; sys.path.insert(0, {str(PLUGIN.parent)!r})\n"
        "from faulty_device import paper_standin\n"
        "dev = paper_standin(); print(dev._proc.pid, flush=True); time.sleep(600)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        child = psutil.Process(int(parent.stdout.readline()))
        assert child.is_running()
    finally:
        parent.send_signal(signal.SIGKILL)
        parent.wait()
    child.wait(timeout=10)  # raises psutil.TimeoutExpired if it outlives its parent

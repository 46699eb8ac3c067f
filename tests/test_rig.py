"""At the rig: `philc init` from an MJCF to a run that learns, and `--confirm` before each trial."""

import os
import pty
import re
import select
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from philc.engine.runner import run_spec
from philc.experiments.init_file import write_init
from philc.experiments.init_robot import BANDWIDTH, DAMPING_RATIO, inspect_model

mujoco = pytest.importorskip("mujoco")

# A 4-joint arm nobody tuned for philc: gravity, dry friction, position servos (kp, kv), a
# keyframe 'home', joint ranges, and a tendon actuator that philc init must skip and list.
SERVO_ARM = """
<mujoco model="servo-arm">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <default><joint damping="0.5" frictionloss="0.2" armature="0.01"/></default>
  <worldbody>
    <body name="l1" pos="0 0 0.1">
      <joint name="j1" type="hinge" axis="0 0 1" range="-2.5 2.5"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.04" mass="2.0" contype="0" conaffinity="0"/>
      <body name="l2" pos="0.3 0 0">
        <joint name="j2" type="hinge" axis="0 1 0" range="-1.8 1.8"/>
        <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.035" mass="1.5" contype="0" conaffinity="0"/>
        <body name="l3" pos="0.25 0 0">
          <joint name="j3" type="hinge" axis="0 1 0" range="-2.2 0.1"/>
          <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.03" mass="1.0" contype="0" conaffinity="0"/>
          <body name="l4" pos="0.2 0 0">
            <joint name="j4" type="hinge" axis="1 0 0" range="-2.9 2.9"/>
            <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.025" mass="0.4" contype="0" conaffinity="0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon><fixed name="t"><joint joint="j3" coef="1"/><joint joint="j4" coef="1"/></fixed></tendon>
  <actuator>
    <position name="a1" joint="j1" kp="300" kv="30" ctrlrange="-2.5 2.5" forcerange="-60 60"/>
    <position name="a2" joint="j2" kp="300" kv="30" ctrlrange="-1.8 1.8" forcerange="-60 60"/>
    <position name="a3" joint="j3" kp="150" kv="15" ctrlrange="-2.2 0.1" forcerange="-30 30"/>
    <position name="a4" joint="j4" kp="50" kv="5" ctrlrange="-2.9 2.9" forcerange="-10 10"/>
    <motor name="squeeze" tendon="t" gear="1"/>
  </actuator>
  <keyframe><key name="home" qpos="0 0.4 -1.0 0"/></keyframe>
</mujoco>
"""


@pytest.fixture(scope="module")
def servo_arm(tmp_path_factory):
    path = tmp_path_factory.mktemp("arm") / "servo_arm.xml"
    path.write_text(SERVO_ARM)
    return path


def test_init_reads_servos_home_and_skips_the_tendon(servo_arm):
    init = inspect_model(str(servo_arm))
    assert init.joints == ["j1", "j2", "j3", "j4"]
    assert any("squeeze" in s and "tendon" in s for s in init.skipped)
    np.testing.assert_array_equal(init.KP, [300, 300, 150, 50])  # kp · gear², gear 1
    np.testing.assert_array_equal(init.KD, [30, 30, 15, 5])
    np.testing.assert_array_equal(init.setpoint, [0, 0.4, -1.0, 0])
    assert init.setpoint_from == "keyframe 'home'" and init.gravity
    np.testing.assert_array_equal(init.force_limits[:, 1], [60, 60, 30, 10])
    # every waypoint leaves 10 % of its joint's range clear beyond it
    lo, hi = init.ranges[:, 0], init.ranges[:, 1]
    way = init.setpoint + init.amplitude
    assert np.all(way >= lo + 0.1 * (hi - lo) - 1e-12) and np.all(
        way <= hi - 0.1 * (hi - lo) + 1e-12
    )
    assert np.all(np.abs(init.amplitude) > 0)


def test_init_rule_gains_are_the_stated_rule():
    """Reacher has motors: KP = M_ii ω², KD = 2ζω M_ii − d, from MuJoCo's mass matrix at the
    setpoint (computed here independently through MujocoPlant)."""
    from philc.plants.mujoco_plant import MujocoPlant
    from philc.signals import TimeGrid

    init = inspect_model("package:gymnasium/envs/mujoco/assets/reacher.xml")
    plant = MujocoPlant(init.file, TimeGrid(1.0, init.dt), init.actuators, init.joints, 1.0, 1.0)
    M = np.diag(plant.mass_matrix(init.setpoint))
    damping = plant.model.dof_damping[plant._dadr]
    np.testing.assert_allclose(init.KP, M * BANDWIDTH**2, rtol=1e-12)
    np.testing.assert_allclose(init.KD, 2 * DAMPING_RATIO * BANDWIDTH * M - damping, rtol=1e-12)


def test_every_number_in_the_written_file_says_where_it_came_from(tmp_path, servo_arm):
    path, summary = write_init(str(servo_arm), tmp_path / "arm.toml")
    text = path.read_text()
    tomllib.loads(text)
    number = re.compile(r"^\s*\w+\s*=\s*(-?[\d.]|\[\s*[\[\-\d.])")
    for line in text.splitlines():
        if number.match(line):
            assert "#" in line, f"no comment on: {line}"
    assert "skipped 1" in summary and "4 servos" in summary
    with pytest.raises(Exception, match="exists; pass --force"):
        write_init(str(servo_arm), path)


@pytest.mark.parametrize(
    "model",
    [
        "package:gymnasium/envs/mujoco/assets/reacher.xml",
        "package:gymnasium/envs/mujoco/assets/pusher_v5.xml",
        "servo",
    ],
)
def test_init_then_run_with_no_edit_learns_1000x_in_150_periods(tmp_path, servo_arm, model):
    """The issue's target, on examples/robots' MJCFs and on the unseen servo arm (the paper arm's
    MJCF and vendor arms are in benchmarks/bench_init.py)."""
    path, _ = write_init(str(servo_arm) if model == "servo" else model, tmp_path / "r.toml")
    history = run_spec(path, progress=False)
    assert len(history) == 150
    ratio = history.nominal_costs[0] / history.learned.cost
    assert ratio >= 1e3, ratio


def _cli(*args, **kw):
    return subprocess.run(
        [sys.executable, "-m", "philc.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
        **kw,
    )


def test_init_cli_errors_are_one_line(tmp_path, capsys):
    res = _cli(
        "init", "package:gymnasium/envs/mujoco/assets/reacher.xml", "--joints", "joint1,nope"
    )
    assert res.returncode == 2 and "['nope'] are not actuated joints" in res.stderr
    assert res.stderr.count("\n") == 1
    from philc.cli import main  # the same main() in this process: a CLI process costs seconds

    assert main(["init", str(tmp_path / "none.xml")]) == 2
    err = capsys.readouterr().err
    assert "no such MJCF file" in err and err.count("\n") == 1


def _config(tmp_path: Path) -> Path:
    from philc.experiments.reproduce import paper_spec

    spec = paper_spec("tracking").with_(
        {
            "grid.dt": 0.01,
            "grid.L": 1.0,
            "scheduler.periods": 3,
            "law.kind": "lbfgs",
            "law.gain": None,
            "law.eps": None,
        }
    )
    path = tmp_path / "c.toml"
    path.write_text(spec.to_toml())
    return path


def test_confirm_without_a_terminal_refuses_at_once(tmp_path):
    out = tmp_path / "run"
    res = _cli(
        "run", str(_config(tmp_path)), "--out", str(out), "--confirm", stdin=subprocess.DEVNULL
    )
    assert res.returncode == 2 and "--confirm needs a terminal" in res.stderr
    assert not out.exists()


def _read_until(fd: int, pattern: str, timeout: float = 120.0) -> str:
    buf = ""
    end = time.time() + timeout
    while pattern not in buf and time.time() < end:
        ready, _, _ = select.select([fd], [], [], 0.5)
        if ready:
            try:
                buf += os.read(fd, 4096).decode(errors="replace")
            except OSError:
                break
    assert pattern in buf, buf[-2000:]
    return buf


def test_confirm_shows_each_trial_and_stops_on_no(tmp_path):
    """In a terminal: the first trial is shown (sparkline, max|u|) and sent on 'y'; the second
    shows max|Δu| against the first; 'n' sends nothing and ends the run, resumable."""
    from philc.store import RunStore

    out = tmp_path / "run"
    master, slave = pty.openpty()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "philc.cli",
            "run",
            str(_config(tmp_path)),
            "--out",
            str(out),
            "--confirm",
            "--no-figures",
        ],
        stdin=slave,
        stdout=slave,
        stderr=slave,
        close_fds=True,
    )
    os.close(slave)
    try:
        first = _read_until(master, "send it?")
        assert "trial 1:" in first and "max|u|" in first
        os.write(master, b"y\n")
        second = _read_until(master, "send it?")
        assert "trial 2:" in second and "max|Δu|" in second
        assert re.search(r"[▁▂▃▄▅▆▇█]{20,}", second)
        os.write(master, b"n\n")
        rest = _read_until(master, "interrupted")
        assert "the operator (--confirm)" in rest
        assert proc.wait(60) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
    store = RunStore(out)
    assert len(store.trial_files()) == 1 and store.read_meta()["status"] == "interrupted"


def test_python_dash_m_philc_is_the_cli():
    res = subprocess.run(
        [sys.executable, "-m", "philc", "--version"], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0 and res.stdout.startswith("philc ")


def test_init_stand_in_writes_the_same_robot_as_a_real_time_device(tmp_path, servo_arm):
    """`philc init --stand-in`: the same gains, setpoint and physics step behind the device
    loop; the stand-in's rest point is the simulated plant's."""
    from philc.config import RunSpec, build

    sim, _ = write_init(str(servo_arm), tmp_path / "sim.toml")
    rig, _ = write_init(str(servo_arm), tmp_path / "rig.toml", standin=True)
    s_sim, s_rig = RunSpec.from_toml(sim), RunSpec.from_toml(rig)
    assert s_rig.plant.kind == "device" and s_rig.device is not None
    args = s_rig.plant["args"]
    assert args["KP"] == s_sim.feedback["KP"] and args["setpoint"] == s_sim.feedback["setpoint"]
    setup = build(s_rig)
    try:
        np.testing.assert_allclose(setup.rest_point, build(s_sim).rest_point, rtol=0, atol=1e-12)
    finally:
        setup.close()

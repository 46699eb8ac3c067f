"""`philc init` proves the file it writes: the rule's gains when a joint's own damping
dominates, the force the reference takes (against forward dynamics), smaller waypoints where
an actuator is too weak, the first waits, and `philc init --check` of an edited file."""

import copy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")

from philc.config import RunSpec, build  # noqa: E402
from philc.experiments.init_check import (  # noqa: E402
    FORCE_SHARE,
    WAIT_SHARE,
    check_spec,
    reference_input,
)
from philc.experiments.init_file import write_init  # noqa: E402
from philc.experiments.init_robot import (  # noqa: E402
    BANDWIDTH,
    DAMPING_RATIO,
    inspect_model,
    rule_gains,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_rig import SERVO_ARM  # noqa: E402

# Two links, the second light with heavy joint damping: d = 5 against M_22 ~ 1e-3.
DAMPED = """
<mujoco model="damped">
  <option timestep="0.002" gravity="0 0 0"/>
  <worldbody>
    <body name="a">
      <joint name="j1" type="hinge" axis="0 0 1" range="-2 2" damping="0.1"/>
      <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.04" mass="3" contype="0" conaffinity="0"/>
      <body name="b" pos="0.4 0 0">
        <joint name="j2" type="hinge" axis="0 0 1" range="-2 2" damping="5"/>
        <geom type="capsule" fromto="0 0 0 0.05 0 0" size="0.01" mass="0.05" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="m1" joint="j1" gear="1" ctrlrange="-50 50"/>
    <motor name="m2" joint="j2" gear="1" ctrlrange="-50 50"/>
  </actuator>
</mujoco>
"""


def _slow_rate(m: float, c: float, k: float) -> float:
    """The decay rate of the slowest root of m s² + c s + k (numpy's polynomial roots)."""
    return float(np.min(-np.roots([m, c, k]).real))


@pytest.mark.parametrize(("mii", "d"), [(1.0, 0.1), (1e-3, 5.0), (1e-3, 0.0), (0.2, 3.0)])
def test_the_rule_settles_every_joint_at_the_rules_rate(mii, d):
    """Whether or not the joint's own damping dominates, the closed loop's slowest pole decays
    at least as fast as the rule's second-order loop, ζω (to rounding); where the damping
    does not dominate the gains are the rule's, M ω² and 2ζωM − d."""
    kp, kd, why = rule_gains(mii, d)
    r = DAMPING_RATIO * BANDWIDTH
    assert _slow_rate(mii, d + kd, kp) >= r * (1 - 1e-9), (kp, kd)
    if 2 * DAMPING_RATIO * BANDWIDTH * mii > d:
        assert (kp, kd, why) == (mii * BANDWIDTH**2, 2 * DAMPING_RATIO * BANDWIDTH * mii - d, "")
    else:
        assert kd == 0.0


def test_a_joint_whose_damping_dominates_waits_like_the_others(tmp_path):
    """The issue's arm: a light joint with heavy damping got KD = 0 and relaxed for seconds.
    Now its slow pole is at -ζω: the first waits end well within the budget."""
    xml = tmp_path / "damped.xml"
    xml.write_text(DAMPED)
    init = inspect_model(str(xml))
    M, d = init.inertia[1], init.damping[1]
    assert init.KD[1] == 0.0 and "damping dominates" in init.gains_from[1]
    assert _slow_rate(M, d, init.KP[1]) == pytest.approx(DAMPING_RATIO * BANDWIDTH, rel=1e-9)
    path, summary = write_init(str(xml), tmp_path / "damped.toml")
    check = check_spec(RunSpec.from_toml(path))
    assert check.ok and all(check.reached), check.problems
    assert max(check.waits) <= WAIT_SHARE * check.max_wait
    assert "checked on the model" in summary


def test_the_reference_force_is_what_forward_dynamics_turns_into_the_reference(tmp_path):
    """τ_inv (what the actuators must deliver) applied as a generalised force in MuJoCo's
    forward dynamics, actuation off, gives back the reference's acceleration (at a few nodes; to 1e-6 of its size: the soft constraints of the
    joint friction make mj_inverse and mj_forward agree to MuJoCo's solver tolerance)."""
    import mujoco

    xml = tmp_path / "servo.xml"
    xml.write_text(SERVO_ARM.replace('frictionloss="0.2"', 'frictionloss="0"'))
    path, _ = write_init(str(xml), tmp_path / "servo.toml")
    setup = build(RunSpec.from_toml(path))
    tau, _, _, _ = reference_input(setup)
    plant = setup.plant()
    while not hasattr(plant, "_qadr"):
        plant = plant.plant
    m, g = plant.model, setup.grid
    q = np.asarray(next(t for t in setup.cost.terms if t.name == "tracking").reference)
    qd = np.gradient(q, g.dt, axis=0, edge_order=2)
    qdd = np.gradient(qd, g.dt, axis=0, edge_order=2)
    m = copy.deepcopy(m)  # without the actuators (the PD runs inside them): τ is the only force
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    d = mujoco.MjData(m)
    for k in (100, 500, 750, 1200):
        d.qpos[:], d.qvel[:], d.ctrl[:] = m.qpos0, 0.0, 0.0
        d.qpos[plant._qadr], d.qvel[plant._dadr] = q[k], qd[k]
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[plant._dadr] = tau[k]
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(
            d.qacc[plant._dadr], qdd[k], rtol=0, atol=1e-6 * np.max(np.abs(qdd)) + 1e-9
        )


def test_a_weak_actuator_gets_a_smaller_waypoint_and_says_so(tmp_path):
    """j4's actuator cut to ±0.5: the reference chosen first takes 0.51 of force there, more
    than half the range; the written file's waypoint is smaller, and its reference fits."""
    xml = tmp_path / "weak.xml"
    xml.write_text(SERVO_ARM.replace('forcerange="-10 10"', 'forcerange="-0.5 0.5"'))
    first = inspect_model(str(xml)).amplitude
    path, summary = write_init(str(xml), tmp_path / "weak.toml")
    assert "j4: waypoint" in summary
    check = check_spec(RunSpec.from_toml(path))
    assert check.ok and np.all(check.peak_force <= FORCE_SHARE * check.force_range)
    written = np.array(RunSpec.from_toml(path).term("tracking")["waypoints"]["values"][1])
    assert abs(written[3]) < abs(first[3]) and np.allclose(written[:3], first[:3], atol=1e-4)


def test_check_refuses_an_edited_file_whose_wait_does_not_settle(tmp_path):
    """`philc init --check`: KP and KD lowered a hundredfold by hand, the wait after the first
    probe no longer ends within the budget: refused in one line naming the wait and a joint."""
    xml = tmp_path / "servo.xml"
    xml.write_text(SERVO_ARM)
    path, _ = write_init(str(xml), tmp_path / "servo.toml")
    text = path.read_text()
    kp = next(ln for ln in text.splitlines() if ln.startswith("KP = "))
    kd = next(ln for ln in text.splitlines() if ln.startswith("KD = "))
    soft = text.replace(kp, "KP = [3.0, 3.0, 1.5, 0.5]").replace(kd, "KD = [0.3, 0.3, 0.15, 0.05]")
    edited = tmp_path / "edited.toml"
    edited.write_text(soft)
    ok = subprocess.run(
        [sys.executable, "-m", "philc.cli", "init", "--check", str(path)],
        capture_output=True,
        text=True,
    )
    assert ok.returncode == 0 and "checked on the model" in ok.stderr, ok.stderr
    res = subprocess.run(
        [sys.executable, "-m", "philc.cli", "init", "--check", str(edited)],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2, res.stderr
    line = res.stderr.strip()
    assert "\n" not in line and "Traceback" not in line, line
    assert "the wait after period" in line and "joint '" in line, line


def test_waits_that_stall_in_dry_friction_get_a_ball_around_its_dead_band(tmp_path, monkeypatch):
    """A PD loop with dry friction f stops anywhere within f/KP of its setpoint. When the
    check's waits do not settle (here: reported so for b = 0.002, as a stalled wait is; the
    first three periods of a real arm rarely move it far enough to stall), init sets
    b = 2 ‖f/KP‖, says so, and checks the file again with it (the real check, which passes)."""
    import philc.experiments.init_check as check_module

    xml = tmp_path / "sticky.xml"
    xml.write_text(DAMPED.replace('damping="5"', 'damping="0.5" frictionloss="0.3"'))
    real = check_module.check_spec

    def stalled_at_the_default(spec):  # noqa: ANN001, ANN202
        check = real(spec)
        if spec.scheduler["b"] == 0.002:
            check.problems.append("the wait after period 2 (probe) took 19 s of max_wait = 20 s")
        return check

    monkeypatch.setattr(check_module, "check_spec", stalled_at_the_default)
    path, summary = write_init(str(xml), tmp_path / "sticky.toml")
    spec = RunSpec.from_toml(path)
    init = inspect_model(str(xml))
    band = float(np.linalg.norm(init.friction / init.KP))
    assert "b 0.002 ->" in summary and "dry friction" in summary, summary
    assert spec.scheduler["b"] == pytest.approx(2 * band, rel=5e-3)  # written to 3 figures
    assert real(spec).ok


def test_dry_friction_writes_the_dead_band_as_b_stalled(tmp_path):
    """Where the check's waits settle at b = 0.002 (they start near the setpoint) but dry
    friction's dead band is wider, the file keeps b = 0.002 and adds b_stalled = 2 ‖f/KP‖:
    the ball a run widens to if a later wait stalls in the band (a zoo arm's run stopped at
    period 14 without it). A friction-free arm gets no b_stalled."""
    xml = tmp_path / "sticky.xml"
    xml.write_text(DAMPED.replace('damping="5"', 'damping="0.5" frictionloss="0.3"'))
    spec = RunSpec.from_toml(write_init(str(xml), tmp_path / "sticky.toml")[0])
    init = inspect_model(str(xml))
    band = float(np.linalg.norm(init.friction / init.KP))
    assert spec.scheduler["b"] == 0.002
    assert spec.scheduler["b_stalled"] == pytest.approx(2 * band, rel=5e-3)
    smooth = tmp_path / "smooth.xml"
    smooth.write_text(DAMPED)
    plain = RunSpec.from_toml(write_init(str(smooth), tmp_path / "smooth.toml")[0])
    assert plain.scheduler.get("b_stalled") is None


def test_dry_friction_writes_probes_past_the_stiction_band(tmp_path):
    """The file's ``[law]``: ``scaling = "channels"`` for every robot, and ``probe_min`` =
    3 × each joint's ``frictionloss`` where the model has dry friction (none without). With
    ``--model`` a model with dry friction keeps that L-BFGS (its derivative across the stiction
    band is not the plant's). Where that probe leaves the envelope (the
    same arm with ranges of ±2°: MJCF angles are degrees by default), the check halves
    probe_min until it does not, and says so."""
    sticky = DAMPED.replace('damping="5"', 'damping="0.5" frictionloss="0.3"')
    xml = tmp_path / "sticky.xml"
    xml.write_text(sticky.replace("<option", '<compiler angle="radian"/>\n  <option'))
    for model_law in (False, True):
        out = tmp_path / f"sticky{int(model_law)}.toml"
        spec = RunSpec.from_toml(write_init(str(xml), out, model_law=model_law)[0])
        assert spec.law["probe_min"] == pytest.approx([0.0, 0.9], rel=1e-12)
        assert spec.law["kind"] == "lbfgs" and spec.law["scaling"] == "channels"
        assert ("this MJCF has dry friction" in out.read_text()) == model_law
    smooth = tmp_path / "smooth.xml"
    smooth.write_text(DAMPED)
    plain = RunSpec.from_toml(write_init(str(smooth), tmp_path / "smooth.toml")[0])
    assert plain.law["scaling"] == "channels" and plain.law.get("probe_min", 0.0) == 0.0
    narrow = tmp_path / "narrow.xml"
    narrow.write_text(sticky)
    path, summary = write_init(str(narrow), tmp_path / "narrow.toml")
    lowered = RunSpec.from_toml(path).law["probe_min"][1]
    assert 0.0 <= lowered < 0.9 and "probe_min 3 f ->" in summary, summary
    assert check_spec(RunSpec.from_toml(path)).ok

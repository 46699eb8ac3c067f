"""MuJoCo trials with the PD as MuJoCo's own actuators, run by mujoco.rollout."""

from __future__ import annotations

import numpy as np
import pytest

import philc
from philc.systems import PlanarArm

mujoco = pytest.importorskip("mujoco")
from philc.plants import MujocoPlant, paper_arm_mjcf, planar_arm_mjcf  # noqa: E402

ARM = philc.TwoLinkArm()


def _input(grid: philc.TimeGrid) -> np.ndarray:
    return np.stack([10 * np.sin(grid.t), 5 * np.cos(grid.t)], -1)


def _plant(engine: str, grid: philc.TimeGrid, **kw: object) -> MujocoPlant:
    return MujocoPlant(
        paper_arm_mjcf(),
        grid,
        ["tau1", "tau2"],
        ["theta1", "theta2"],
        ARM.KP,
        ARM.KD,
        engine=engine,
        **kw,
    )


def test_rollout_engine_agrees_with_the_jax_model_closer_than_the_python_loop() -> None:
    grid = philc.TimeGrid(2.0, 1e-3)
    u = _input(grid)
    ref = philc.simulate(ARM.closed_loop(), grid, u, np.zeros(4)).x
    errors = {e: np.max(np.abs(_plant(e, grid).run(u).x - ref)) for e in ("python", "rollout")}
    # measured: python 8.1e-4 (PD held over each 0.5 ms physics step), rollout 2.6e-7 (the PD
    # inside MuJoCo's RK4 stages); the current JAX–MuJoCo bound is 1e-3
    assert errors["rollout"] < 1e-6 < errors["python"] < 1e-3


def test_rollout_engine_state_time_and_rest_match_the_protocol() -> None:
    grid = philc.TimeGrid(1.0, 1e-3)
    u = _input(grid)
    a, b = _plant("python", grid), _plant("rollout", grid)
    a.run(u)
    tb = b.run(u)
    assert np.array_equal(tb.x[0], np.zeros(4)) and np.allclose(tb.x[-1], b.state, atol=1e-15)
    assert a.time == b.time == 1.0
    ra, rb = a.rest(0.05, 20.0), b.rest(0.05, 20.0)
    assert rb.reached and abs(ra.delta_t - rb.delta_t) <= 2 * grid.dt
    assert np.linalg.norm(b.state) <= 0.05 and b.time == pytest.approx(1.0 + rb.delta_t)
    # the wait continues from where the trial ended: a second trial from the new state
    x_before = b.state
    assert np.allclose(b.run(u).x[0], x_before, atol=1e-14)


def test_rollout_engine_saturation_counts_the_pd_force_too() -> None:
    grid = philc.TimeGrid(1.0, 1e-3)
    # a 250 N m step exceeds the motor limit (ctrlrange 200) until the PD force opposes it
    u = np.zeros((grid.n_nodes, 2))
    u[:, 0] = 250.0
    trial = _plant("rollout", grid).run(u)
    sat = trial.saturated
    # independently: the force the motor is asked for, u - KP q - KD q' (q' by central
    # differences), exceeds the limit at 36 of the 1001 samples (the first 36, until the PD force
    # has grown); saturation is counted per physics step, 2 per 1 ms sample: 71 measured. Bound:
    # twice the samples to ±2 steps (the crossing falls inside one sample)
    q = trial.y[:, 0]
    asked = 250.0 - ARM.KP[0] * q - ARM.KD[0] * np.gradient(q, grid.dt)
    over = int(np.sum(np.abs(asked) > 200.0))
    assert 20 <= over <= 60, over
    assert abs(int(sat[0]) - 2 * over) <= 2, (sat, over)
    assert sat[1] == 0


def test_light_link_stable_with_mujocos_implicit_pd_where_the_python_pd_chatters() -> None:
    # wrist inertia 1.3e-4 kg m² about its joint, KD = 1: the PD velocity mode has |λ| ≈ 7700 1/s;
    # held explicitly over a 0.5 ms physics step (|λ h| ≈ 3.8 > 2) it chatters
    arm = PlanarArm([0.5, 0.05], [1.0, 0.05], [0.02, 1e-4], friction=[0.1, 0.0])
    xml = planar_arm_mjcf(arm, ctrlrange=20.0, integrator="implicitfast")
    grid = philc.TimeGrid(1.0, 1e-3)
    u = np.zeros((grid.n_nodes, 2))
    u[: grid.n_nodes // 2, 1] = 0.05
    kw = dict(substeps=2)
    python = MujocoPlant(
        xml, grid, ["tau1", "tau2"], ["q1", "q2"], [5.0, 0.5], [1.0, 1.0], engine="python", **kw
    )
    rollout = MujocoPlant(
        xml, grid, ["tau1", "tau2"], ["q1", "q2"], [5.0, 0.5], [1.0, 1.0], engine="rollout", **kw
    )
    chatter = python.run(u)
    smooth = rollout.run(u)
    assert chatter.saturated[1] > 100  # the explicit PD oscillates into its limits
    assert smooth.saturated[1] == 0
    assert np.max(np.abs(smooth.y[:, 1])) < 0.2  # a bounded, physical response (0.05/0.5 = 0.1)
    assert np.max(np.abs(np.diff(smooth.y[:, 1]))) < 1e-2


def test_coupled_gains_need_the_python_engine() -> None:
    grid = philc.TimeGrid(1.0, 1e-3)
    KP = [[20.0, 1.0], [1.0, 10.0]]
    plant = MujocoPlant(paper_arm_mjcf(), grid, ["tau1", "tau2"], ["theta1", "theta2"], KP, ARM.KD)
    assert plant.engine == "python"
    with pytest.raises(philc.errors.InvalidArgumentError, match="diagonal KP and KD"):
        MujocoPlant(
            paper_arm_mjcf(),
            grid,
            ["tau1", "tau2"],
            ["theta1", "theta2"],
            KP,
            ARM.KD,
            engine="rollout",
        )


# hinge joints off their bodies' origins with tilted axes, a slide joint, armature, gravity:
# every term of the sensor momentum p_j = a_j·(L + (c - o_j) × m v) + r_j q̇_j is exercised
_MIXED = """
<mujoco>
  <option timestep="0.0005" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="a" pos="0 0 1">
      <joint name="j1" type="hinge" axis="0 0.3 1" pos="0.1 0 0" armature="0.02" damping="0.3"/>
      <inertial pos="0.4 0.05 0" mass="1.5" diaginertia="0.08 0.1 0.12"/>
      <body pos="0.8 0 0">
        <joint name="j2" type="slide" axis="1 0.2 0" armature="0.05" damping="0.5"/>
        <inertial pos="0.1 0 0.02" mass="0.7" diaginertia="0.01 0.02 0.015"/>
        <body pos="0.3 0 0">
          <joint name="j3" type="hinge" axis="1 1 0" pos="0 0.05 0" damping="0.2"/>
          <inertial pos="0.2 0 0" mass="0.4" diaginertia="0.004 0.006 0.005"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="m1" joint="j1"/> <motor name="m2" joint="j2" gear="2"/> <motor name="m3" joint="j3"/>
  </actuator>
</mujoco>
"""


def _mixed(source: object, grid: philc.TimeGrid) -> MujocoPlant:
    names = ["j1", "j2", "j3"]
    return MujocoPlant(
        source, grid, ["m1", "m2", "m3"], names, [30.0, 40.0, 5.0], [3.0, 4.0, 0.5],
        gravity_compensation=isinstance(source, str),
    )  # fmt: skip


def test_momenta_from_sensors_equal_the_mass_matrix_product() -> None:
    grid = philc.TimeGrid(1.0, 1e-3)
    # the compiled model cannot take the sensors (nor gravity compensation): both plants are
    # then built from the same MJCF with gravity compensation off, and differ only in that
    xml = _MIXED.replace("-9.81", "0")
    sensed = MujocoPlant(xml, grid, ["m1", "m2", "m3"], ["j1", "j2", "j3"], 30.0, 3.0)
    compiled = mujoco.MjModel.from_xml_string(xml)
    per_node = MujocoPlant(compiled, grid, ["m1", "m2", "m3"], ["j1", "j2", "j3"], 30.0, 3.0)
    # the caller's compiled model is left as it was (the plant rewrote a copy's actuators)
    assert compiled.actuator_biastype[0] == 0 and per_node.model.actuator_biastype[0] != 0
    assert sensed._rollout.sensors is not None and per_node._rollout.sensors is None
    t = grid.t[:, None]
    u = np.array([20.0, 30.0, 2.0]) * np.sin(np.array([3.0, 5.0, 7.0]) * t)
    ta, tb = sensed.run(u), per_node.run(u)
    assert np.min(np.max(np.abs(tb.x[:, 3:]), axis=0)) > 0.01  # every momentum moves
    # same physics (the sensors do not act), momenta as two evaluations of M(q) q̇: 1e-12
    np.testing.assert_allclose(ta.x, tb.x, rtol=0, atol=1e-12)
    # at every node, including the last (its sensors come from a forward pass)
    x = sensed.state
    np.testing.assert_allclose(ta.x[-1], x, rtol=0, atol=1e-13)
    ra, rb = sensed.rest(0.05, 20.0), per_node.rest(0.05, 20.0)
    assert ra.delta_t == rb.delta_t and abs(ra.distance - rb.distance) < 1e-12


def test_sensor_momenta_with_gravity_compensation_and_unnamed_bodies() -> None:
    grid = philc.TimeGrid(0.5, 1e-3)
    plant = _mixed(_MIXED, grid)
    assert plant._rollout.sensors is not None
    u = np.ones((grid.n_nodes, 3))
    x = plant.run(u).x
    # against M(q) q̇ from MuJoCo's full mass matrix at the last node
    d = plant.data
    M = np.zeros((3, 3))
    mujoco.mj_fullM(plant.model, d, M) if not hasattr(d, "qM") else mujoco.mj_fullM(
        plant.model, M, d.qM
    )
    np.testing.assert_allclose(x[-1, 3:], M @ d.qvel, rtol=0, atol=1e-12)
    # the user's file is unchanged and the added sites/sensors are in memory only
    assert "philc" not in _MIXED and plant.model.nsensor == 15


def test_integrator_option_trades_accuracy_for_steps() -> None:
    grid = philc.TimeGrid(2.0, 1e-3)
    u = _input(grid)
    ref = philc.simulate(ARM.closed_loop(), grid, u, np.zeros(4)).x
    fast = _plant("rollout", grid, integrator="implicitfast")
    assert fast.model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    err = np.max(np.abs(fast.run(u).x - ref))
    # measured 4.8e-4 over 4 s (first order in the 0.5 ms step): inside the 1e-3 JAX–MuJoCo
    # bound, and far from RK4's 2.6e-7
    assert 1e-5 < err < 1e-3
    with pytest.raises(philc.errors.InvalidArgumentError, match="`integrator` must be one of"):
        _plant("rollout", grid, integrator="rk4")


def test_a_model_without_constraints_skips_the_constraint_pipeline_with_the_same_numbers(
    monkeypatch,
) -> None:
    from philc.plants import mujoco_plant

    grid = philc.TimeGrid(1.0, 1e-3)
    u = _input(grid)
    bits = mujoco.mjtDisableBit
    skipped = int(bits.mjDSBL_CONTACT | bits.mjDSBL_CONSTRAINT)
    fast = _plant("rollout", grid)
    assert fast.model.opt.disableflags & skipped == skipped
    monkeypatch.setattr(mujoco_plant, "constraint_free", lambda m: False)
    full = _plant("rollout", grid)
    assert full.model.opt.disableflags & skipped == 0
    np.testing.assert_array_equal(fast.run(u).x, full.run(u).x)
    ra, rb = fast.rest(0.05, 20.0), full.rest(0.05, 20.0)
    assert ra.delta_t == rb.delta_t and ra.distance == rb.distance
    # a joint limit, a possible contact or an equality constraint keeps the pipeline
    monkeypatch.undo()
    limited = _MIXED.replace('<joint name="j3" type="hinge"', '<joint name="j3" limited="true" '
                             'range="-1 1" type="hinge"')  # fmt: skip
    assert not mujoco_plant.constraint_free(mujoco.MjModel.from_xml_string(limited))
    touching = _MIXED.replace(
        '<inertial pos="0.2 0 0"', '<geom size="0.05" contype="1" conaffinity="1"/><inertial pos="0.2 0 0"'
    )  # fmt: skip
    assert not mujoco_plant.constraint_free(mujoco.MjModel.from_xml_string(touching))
    assert mujoco_plant.constraint_free(mujoco.MjModel.from_xml_string(_MIXED))

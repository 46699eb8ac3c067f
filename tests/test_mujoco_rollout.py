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
    sat = _plant("rollout", grid).run(u).saturated
    assert sat[0] > 0 and sat[1] == 0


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

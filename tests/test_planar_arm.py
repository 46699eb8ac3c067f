"""The planar n-link arm: against the paper's arm, against MuJoCo, and its rest points."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import brentq

import philc
from philc.config import ConfigError
from philc.systems import PlanarArm, TwoLinkArm

ARM3 = dict(
    lengths=[0.5, 0.4, 0.3],
    masses=[2.0, 1.5, 1.0],
    inertias=[0.04, 0.02, 0.01],
    friction=[0.3, 0.2, 0.1],
    gravity=9.81,
)
KP3, KD3 = [60.0, 40.0, 20.0], [8.0, 5.0, 2.0]


def _input(t: np.ndarray, m: int) -> np.ndarray:
    return np.stack([np.sin((k + 1) * np.pi * t / 2) * (2.0 / (k + 1)) for k in range(m)], -1)


def test_two_links_with_the_papers_parameters_are_the_papers_arm() -> None:
    planar, paper = PlanarArm.from_paper(), TwoLinkArm()
    for q in np.random.default_rng(0).uniform(-np.pi, np.pi, (20, 2)):
        diff = np.asarray(planar.mass_matrix(jnp.asarray(q)) - paper.mass_matrix(jnp.asarray(q)))
        assert np.max(np.abs(diff)) < 1e-12
    grid = philc.TimeGrid(4.0, 1e-3)
    u = 10.0 * _input(grid.t, 2)
    a = philc.simulate(planar.closed_loop(paper.KP, paper.KD), grid, u, np.zeros(4))
    b = philc.simulate(paper.closed_loop(), grid, u, np.zeros(4))
    assert np.max(np.abs(a.x - b.x)) < 1e-10
    assert np.max(np.abs(b.y)) > 0.1  # the trial moves


def test_pendulum_rest_point_is_the_analytic_equilibrium() -> None:
    # one link, centre of mass c from the joint: KP q + m g c cos q = 0
    arm = PlanarArm([1.0], [1.0], [0.1], com=[0.6], gravity=9.81)
    x = philc.equilibrium(arm.closed_loop([10.0], [2.0]))
    q = brentq(lambda q: 10.0 * q + 9.81 * 0.6 * np.cos(q), -np.pi / 2, 0.0, xtol=1e-15)
    assert abs(x[0] - q) < 1e-12 and x[1] == 0.0
    # compensated: the setpoint; a setpoint without gravity: the setpoint
    xc = philc.equilibrium(arm.closed_loop([10.0], [2.0], [0.3], True), [0.3, 0.0])
    assert np.max(np.abs(xc - [0.3, 0.0])) < 1e-14
    flat = PlanarArm([1.0, 1.0], [1.0, 1.0], [0.1, 0.1])
    xs = philc.equilibrium(flat.closed_loop([5.0, 5.0], [1.0, 1.0], [0.4, -0.2]))
    assert np.max(np.abs(xs - [0.4, -0.2, 0, 0])) < 1e-12


def test_unstable_rest_point_is_refused() -> None:
    # KP too weak to hold the link up: Newton from the setpoint finds the inverted, unstable
    # branch or none at all
    arm = PlanarArm([1.0], [1.0], [0.1], gravity=9.81)
    with pytest.raises(philc.errors.SimulationError, match="rest point"):
        philc.equilibrium(arm.closed_loop([0.0], [1.0]), [np.pi / 2, 0.0])


@pytest.mark.parametrize("compensate", [False, True])
def test_planar_arm_matches_mujoco_on_its_generated_mjcf(compensate: bool) -> None:
    pytest.importorskip("mujoco")
    from philc.plants import MujocoPlant, planar_arm_mjcf

    arm = PlanarArm(**ARM3)
    setpoint = [0.5, 0.2, -0.1] if compensate else None
    system = arm.closed_loop(KP3, KD3, setpoint, compensate)
    guess = np.zeros(6) if setpoint is None else np.r_[setpoint, 0, 0, 0]
    x0 = philc.equilibrium(system, guess)
    grid = philc.TimeGrid(2.0, 1e-3)
    u = _input(grid.t, 3)
    ref = philc.simulate(system, grid, u, x0)
    xml = planar_arm_mjcf(arm)
    errors = []
    for substeps in (2, 4):
        plant = MujocoPlant(
            xml,
            grid,
            ["tau1", "tau2", "tau3"],
            ["q1", "q2", "q3"],
            KP3,
            KD3,
            substeps=substeps,
            setpoint=setpoint,
            gravity_compensation=compensate,
        )
        # the rest point solved from MuJoCo's forces is the JAX model's equilibrium
        assert np.max(np.abs(plant.rest_point - x0)) < 1e-10
        q = np.array([0.3, -0.7, 1.1])
        diff = plant.mass_matrix(q) - np.asarray(arm.mass_matrix(jnp.asarray(q)))
        assert np.max(np.abs(diff)) < 1e-12
        errors.append(np.max(np.abs(plant.run(u).y - ref.y)))
    # measured 2.1e-8 / 5.3e-9 (of 0.6 rad of motion) with the PD inside MuJoCo's RK4: the
    # input is held over each physics step (at its midpoint), a second-order error
    assert errors[1] < 2e-8
    assert 3.5 < errors[0] / errors[1] < 4.5


def test_mjcf_writes_limits_and_ctrlrange() -> None:
    from philc.plants import planar_arm_mjcf

    arm = PlanarArm([1.0, 1.0], [1.0, 1.0], [0.1, 0.1], limits=[[-1, 1], [-2, 0.5]])
    xml = planar_arm_mjcf(arm, ctrlrange=50.0, joint_names=["shoulder", "elbow"])
    assert 'name="elbow"' in xml and 'range="-2.0 0.5"' in xml and 'ctrlrange="-50.0 50.0"' in xml
    with pytest.raises(philc.errors.InvalidArgumentError, match="joint_names"):
        planar_arm_mjcf(arm, joint_names=["a"])


def test_bad_planar_arms_are_refused() -> None:
    with pytest.raises(philc.errors.InvalidArgumentError, match="masses"):
        PlanarArm([1.0, 1.0], [1.0], [0.1, 0.1])
    with pytest.raises(philc.errors.InvalidArgumentError, match="lengths"):
        PlanarArm([1.0, -1.0], [1.0, 1.0], [0.1, 0.1])
    with pytest.raises(philc.errors.InvalidArgumentError, match="limits"):
        PlanarArm([1.0], [1.0], [0.1], limits=[[1.0, 0.0]])


def _planar_config(**feedback: object) -> dict:
    return {
        "plant": {"model": "planar-arm", **ARM3},
        "feedback": {"KP": KP3, "KD": KD3, **feedback},
        "grid": {"L": 1.0, "dt": 0.002},
        "cost": {
            "tracking": {"waypoints": {"times": [0.0, 1.0], "values": [[0, 0, 0], [0, 0, 0]]}}
        },
        "scheduler": {"periods": 2},
    }


def test_planar_arm_from_a_configuration_rests_at_its_equilibrium() -> None:
    from philc.config import build

    spec = philc.RunSpec.from_dict(_planar_config())
    setup = build(spec)
    arm = PlanarArm(**ARM3)
    x_star = philc.equilibrium(arm.closed_loop(KP3, KD3))
    assert np.max(np.abs(setup.rest_point - x_star)) < 1e-12
    assert np.array_equal(setup.x0, setup.rest_point)  # x0 defaults to the rest point
    plant = setup.plant()
    assert np.array_equal(plant.state, setup.x0)
    # at rest: a zero-input trial stays within 1e-12 of it
    trial = plant.run(setup.run_grid.zeros(3))
    assert np.max(np.abs(trial.x - x_star)) < 1e-12
    comp = build(
        philc.RunSpec.from_dict(_planar_config(setpoint=[0.1, 0.2, 0.3], gravity_compensation=True))
    )
    assert np.max(np.abs(comp.rest_point - [0.1, 0.2, 0.3, 0, 0, 0])) < 1e-14


def test_planar_arm_configuration_errors_name_the_key() -> None:
    bad = _planar_config()
    bad["plant"]["masses"] = [1.0, 1.0]
    with pytest.raises(ConfigError, match="masses"):
        philc.RunSpec.from_dict(bad)
    with pytest.raises(ConfigError, match="gravity_compensation"):
        philc.RunSpec.from_dict(
            {"cost": {"tracking": {}}, "feedback": {"gravity_compensation": True}}
        )
    missing = _planar_config()
    del missing["feedback"]
    with pytest.raises(ConfigError, match="KP"):
        philc.RunSpec.from_dict(missing)


@pytest.mark.parametrize("n", [1, 2, 3, 7])  # 4-6 take no path that 3 and 7 do not
def test_closed_form_kinetic_energy_matches_a_dense_solve(n) -> None:
    import jax

    from philc.systems.planar_arm import half_inverse_quadratic

    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, n))
    M = jnp.asarray(A @ A.T + 0.1 * np.eye(n))  # condition numbers up to ~1e3
    p = jnp.asarray(rng.normal(size=n))

    def dense(M_, p_):
        return 0.5 * p_ @ jnp.linalg.solve(M_, p_)

    def on_symmetric(f):  # the closed forms read one triangle; M(q) is symmetric for every q
        return jax.jit(lambda T, p_: f(0.5 * (T + T.T), p_))

    ref = float(dense(M, p))
    assert abs(float(half_inverse_quadratic(M, p)) - ref) <= 1e-12 * ref
    # first and second derivatives: the vector field and its linearisation
    for f in (jax.grad, jax.hessian):
        for arg in (0, 1):
            a = np.asarray(jax.jit(f(on_symmetric(half_inverse_quadratic), argnums=arg))(M, p))
            b = np.asarray(jax.jit(f(on_symmetric(dense), argnums=arg))(M, p))
            assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(b))

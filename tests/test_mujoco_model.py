"""The MJCF as a model: MuJoCo's step linearised (philc.plants.MujocoModel), checked against
finite differences of the plant's own trials and against the JAX model of the same arm."""

import numpy as np
import pytest
from test_mujoco_rollout import _plant as arm_plant

import philc
from philc import linearize
from philc.errors import InvalidArgumentError
from philc.laws import law_model
from philc.plants import MujocoModel, MujocoPlant, paper_arm_mjcf

ARM = philc.TwoLinkArm()
GRID = philc.TimeGrid(2.0, 1e-3)


def _plant(engine="auto"):
    return arm_plant(engine, GRID)


def _signals(rng):
    u = 5.0 * np.stack([np.sin(GRID.t), 0.5 * np.cos(2 * GRID.t)], axis=1)
    du = np.cumsum(rng.standard_normal(u.shape), axis=0) * 0.05
    return u, du


def _plant_difference(plant, x0, u, du, e=1e-4):
    """Central difference of the plant's own trial map along du: its error is O(e²) of the
    third derivative, about 3e-9 relative here (where centred MuJoCo differences meet it)."""
    plant.reset(x0)
    yp = plant.run(u + e * du).y
    plant.reset(x0)
    ym = plant.run(u - e * du).y
    return (yp - ym) / (2 * e)


@pytest.mark.parametrize("engine", ["rollout", "python"])
@pytest.mark.parametrize(("centered", "bound"), [(False, 1e-6), (True, 2e-8)])
def test_the_linearisation_is_the_plants_derivative(rng, engine, centered, bound):
    """G du from MuJoCo's step Jacobians against a central difference of the plant's trials.
    Forward differences at eps = 1e-6: measured 9.6e-8 (rollout engine) and 8.8e-9 (python),
    bound 1e-6, the forward difference's first-order error; centred: 2.7e-9 and 3.5e-9, at
    the reference's own floor, bound 2e-8, which forward differences miss on the rollout
    engine."""
    plant = _plant(engine)
    model = MujocoModel(plant, centered=centered)
    u, du = _signals(rng)
    x0 = plant.x0.copy()
    trial = plant.run(u)
    jac = model.jacobians(GRID, u, x0, trial.x)
    fd = _plant_difference(plant, x0, u, du)
    assert np.max(np.abs(fd)) > 0.1
    assert np.linalg.norm(jac.jvp(du) - fd) / np.linalg.norm(fd) <= bound


def test_the_transposed_recurrence_is_the_transpose(rng):
    """⟨w, G v⟩ = ⟨Gᵀ w, v⟩ for the two recurrences of StepJacobians: measured 1.3e-14."""
    plant = _plant()
    u, du = _signals(rng)
    jac = MujocoModel(plant).jacobians(GRID, u, plant.x0)
    w = rng.standard_normal(u.shape)
    lhs, rhs = np.sum(w * jac.jvp(du)), np.sum(jac.vjp(w) * du)
    assert abs(lhs - rhs) <= 1e-12 * abs(lhs)


def test_the_mjcf_and_the_jax_model_linearise_alike(rng):
    """The same arm twice: MuJoCo's RK4 at 0.5 ms with forward differences, philc's RK4 at
    1 ms with exact derivatives. Their trials agree to 1.8e-8 rad (test_mujoco); their G du
    to 3.0e-7 relative (the two discretisations and the differences), bound 1e-6."""
    u, du = _signals(rng)
    system = ARM.closed_loop()
    x = philc.simulate(system, GRID, u, np.zeros(4)).x
    jax_g = linearize.step_jacobians(system, GRID, x, u).jvp(du)
    mj_g = MujocoModel(_plant()).jacobians(GRID, u, np.zeros(4)).jvp(du)
    assert np.linalg.norm(mj_g - jax_g) / np.linalg.norm(jax_g) <= 1e-6


def test_the_free_response_to_a_start_state_change_is_second_order_exact():
    """y(x0 + s δ) − y(x0) − Φ(s δ) is O(s²): the relative error halves with s (measured
    1.1e-4, 4.9e-5, 2.4e-5 for s = 1, 1/2, 1/4)."""
    plant = _plant()
    model = MujocoModel(plant)
    u = 5.0 * np.stack([np.sin(GRID.t), 0.5 * np.cos(2 * GRID.t)], axis=1)
    jac = model.jacobians(GRID, u, np.zeros(4))
    plant.reset(np.zeros(4))
    y0 = plant.run(u).y
    delta = np.array([0.01, -0.02, 0.03, 0.01])
    errors = []
    for s in (1.0, 0.5, 0.25):
        plant.reset(s * delta)
        y1 = plant.run(u).y
        free = jac.jvp(None, model.offset(s * delta, np.zeros(4)))
        errors.append(np.linalg.norm(y1 - y0 - free) / np.linalg.norm(y1 - y0))
    assert errors[0] <= 3e-4
    for a, b in zip(errors, errors[1:], strict=False):
        assert 1.7 <= a / b <= 2.3


def test_a_wrong_model_linearised_along_the_plants_states_or_its_own(rng):
    """A plant 20 % heavier than the model (both links' mass and inertia): the model's G du,
    along the plant's measured node states or along its own trial from the measured start, is
    2.2 % from the plant's derivative either way (measured 2.23 % and 2.26 %), so the laws take
    the second, which a stored run can replay (it stores a trial's start, not its states)."""
    heavy = paper_arm_mjcf().read_text()
    for old, new in (
        ('mass="2.0" diaginertia="0.292 0.292 0.292"', 'mass="2.4" diaginertia="0.35 0.35 0.35"'),
        ('mass="1.5" diaginertia="0.225 0.225 0.225"', 'mass="1.8" diaginertia="0.27 0.27 0.27"'),
    ):
        heavy = heavy.replace(old, new)
    assert heavy != paper_arm_mjcf().read_text()
    plant = MujocoPlant(heavy, GRID, ["tau1", "tau2"], ["theta1", "theta2"], ARM.KP, ARM.KD)
    model = MujocoModel(_plant())
    u, du = _signals(rng)
    x0 = plant.x0.copy()
    trial = plant.run(u)
    fd = _plant_difference(plant, x0, u, du)
    along = model.jacobians(GRID, u, x0, trial.x).jvp(du)
    own = model.jacobians(GRID, u, x0).jvp(du)
    errors = [np.linalg.norm(g - fd) / np.linalg.norm(fd) for g in (along, own)]
    assert all(0.01 <= e <= 0.03 for e in errors)
    assert abs(errors[0] - errors[1]) <= 0.05 * errors[1]


def test_bad_models_are_refused_by_name():
    with pytest.raises(InvalidArgumentError, match="`plant` must be a philc.MujocoPlant"):
        MujocoModel(object())
    with pytest.raises(InvalidArgumentError, match="`model` must be a PortHamiltonianSystem"):
        law_model("robot.xml")
    model = MujocoModel(_plant())
    with pytest.raises(InvalidArgumentError, match="`grid` must be the model's grid"):
        model.jacobians(philc.TimeGrid(1.0, 1e-3), np.zeros((1001, 2)), np.zeros(4))

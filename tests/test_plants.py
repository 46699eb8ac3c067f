import numpy as np
import pytest
from scipy.linalg import expm

import philc
from philc.errors import InvalidArgumentError


def _msd_plant(x0):
    sys_ = philc.mass_spring_damper(1.0, 4.0, 1.0)
    g = philc.TimeGrid(1.0, 1e-3)
    return sys_, g, philc.SimulatedPlant(sys_, g, x0=np.zeros(2))


def test_rest_time_matches_matrix_exponential():
    """Wait from x = (1, 0): the first node with |x| <= b, from the exact solution e^{At} x."""
    sys_, g, plant = _msd_plant(np.zeros(2))
    plant.reset(np.array([1.0, 0.0]))
    plant.rest_point = np.zeros(2)
    res = plant.rest(0.05, 20.0)
    A = (sys_.J - sys_.R) @ np.diag([4.0, 1.0])
    step = expm(A * g.dt)
    x, k = np.array([1.0, 0.0]), 0
    while np.linalg.norm(x) > 0.05:
        x, k = step @ x, k + 1
    assert res.reached and res.delta_t == pytest.approx(k * g.dt, abs=1e-12)
    assert res.distance <= 0.05 and plant.time == pytest.approx(k * g.dt)


def test_rest_is_capped_and_reports_not_reached():
    sys_, g, plant = _msd_plant(np.zeros(2))
    plant.reset(np.array([1.0, 0.0]))
    plant.rest_point = np.zeros(2)
    res = plant.rest(1e-9, 2.5)
    assert not res.reached and res.delta_t == pytest.approx(2.5) and res.distance > 1e-9


def test_rest_ends_at_once_inside_the_ball():
    _, _, plant = _msd_plant(np.zeros(2))
    res = plant.rest(0.1, 5.0)
    assert res.reached and res.delta_t == 0.0


def test_run_carries_state_and_time():
    sys_, g, plant = _msd_plant(np.zeros(2))
    u = np.ones((g.n_nodes, 1))
    t1 = plant.run(u)
    t2 = plant.run(u)
    np.testing.assert_array_equal(t2.x[0], t1.x[-1])
    assert t1.t0 == 0.0 and t2.t0 == pytest.approx(1.0) and plant.time == pytest.approx(2.0)
    plant.reset()
    assert plant.time == 0.0 and np.all(plant.state == 0)


def test_custom_norm_and_rest_point():
    sys_ = philc.mass_spring_damper(1.0, 4.0, 1.0)
    g = philc.TimeGrid(1.0, 1e-3)
    plant = philc.SimulatedPlant(
        sys_, g, x0=np.array([1.0, 0.0]), rest_point=np.zeros(2), state_norm=lambda dx: abs(dx[0])
    )
    res = plant.rest(0.05, 20.0)
    assert res.reached and abs(plant.state[0]) <= 0.05


def test_plant_rejects_bad_arguments():
    sys_, g, plant = _msd_plant(np.zeros(2))
    with pytest.raises(InvalidArgumentError, match="`b` must be positive; got -0.1"):
        plant.rest(-0.1, 1.0)
    with pytest.raises(InvalidArgumentError, match="`max_wait` must be positive"):
        plant.rest(0.1, 0.0)
    with pytest.raises(InvalidArgumentError, match=r"`x0` must have shape \(2\)"):
        philc.SimulatedPlant(sys_, g, x0=np.zeros(3))
    with pytest.raises(InvalidArgumentError, match="`grid` must be a TimeGrid"):
        philc.SimulatedPlant(sys_, 0.01)
    assert isinstance(plant, philc.Plant)

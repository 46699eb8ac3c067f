"""Black-box plants: the MuJoCo arm, a third-party MuJoCo model, a user's callback, noise."""

from importlib import resources

import numpy as np
import pytest

import philc
from philc.config import RunSpec, build
from philc.engine.runner import resume_run, run_config
from philc.errors import InvalidArgumentError
from philc.experiments import tracking_reference
from philc.plants import CallbackPlant, MujocoPlant, NoisyPlant, paper_arm_mjcf

ARM = philc.TwoLinkArm()


def _arm_plant(grid, **kw):
    return MujocoPlant(
        paper_arm_mjcf(), grid, ["tau1", "tau2"], ["theta1", "theta2"], ARM.KP, ARM.KD, **kw
    )


def test_mjcf_mass_matrix_matches_the_paper(rng):
    plant = _arm_plant(philc.TimeGrid(1.0, 1e-3))
    for q in rng.uniform(-np.pi, np.pi, size=(10, 2)):
        M = np.asarray(ARM.mass_matrix(q))
        np.testing.assert_allclose(plant.mass_matrix(q), M, rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    ("engine", "bound_y", "bound_p"), [("rollout", 1e-7, 6e-7), ("python", 2e-4, 1e-3)]
)
def test_mujoco_trial_matches_the_jax_model(engine, bound_y, bound_p):
    """Same input, same PD, MuJoCo's RK4 at 0.5 ms against philc's RK4 at 1 ms. With the PD
    inside MuJoCo (the rollout engine, the default) only the two integrations differ: measured
    1.8e-8 rad in q and 1.2e-7 in p = M(q) q-dot, bounds 1e-7 and 6e-7. With the PD held over each
    physics step (the Python engine) the zero-order hold is first order in the step: measured
    9.9e-5 rad and 4.1e-4 (2.0e-5 rad at 0.1 ms), bounds 2e-4 and 1e-3."""
    g = philc.TimeGrid(4.0, 1e-3)
    u = 5.0 * np.stack([np.sin(g.t), 0.5 * np.cos(2 * g.t)], axis=1)
    tr = _arm_plant(g, engine=engine).run(u)
    ref = philc.simulate(ARM.closed_loop(), g, u, np.zeros(4))
    assert np.max(np.abs(ref.y)) > 0.2
    assert np.max(np.abs(tr.y - ref.y)) <= bound_y
    assert np.max(np.abs(tr.x[:, 2:] - ref.x[:, 2:])) <= bound_p  # p from MuJoCo's q-dot
    assert tr.saturated.tolist() == [0, 0]


@pytest.mark.parametrize("engine", ["python", "rollout"])
def test_actuator_limits_clip_and_are_counted(engine):
    xml = paper_arm_mjcf().read_text().replace('ctrlrange="-200 200"', 'ctrlrange="-1 1"')
    g = philc.TimeGrid(1.0, 1e-3)
    plant = MujocoPlant(
        xml, g, ["tau1", "tau2"], ["theta1", "theta2"], ARM.KP, ARM.KD, engine=engine
    )
    u = np.tile([50.0, 0.2], (g.n_nodes, 1))
    tr = plant.run(u)
    assert tr.saturated[0] == 2 * g.n_steps  # every physics step of channel 1 hit +1 N m
    assert 0 <= tr.saturated[1] < 2 * g.n_steps
    # the force on the joint never exceeds the motor's limit (python: ctrl clipped; rollout:
    # the actuator's force range)
    assert np.all(np.abs(plant.data.actuator_force) <= 1.0 + 1e-12)


def test_law_projects_onto_box_limits():
    g = philc.TimeGrid(4.0, 1e-2)
    cost = philc.Cost(philc.Tracking(tracking_reference(g.t)))
    law = philc.VariationalSymmetryLaw(cost, g, 120.0, bounds=(-0.5, [0.5, 0.2]))
    u = philc.run_repetitive(_arm_plant(g, substeps=10), law, cost, 6, 0.05).final_input
    assert u[:, 0].max() <= 0.5 and u[:, 1].max() <= 0.2 and u.min() >= -0.5
    assert u[:, 1].max() == 0.2  # the limit is active
    with pytest.raises(InvalidArgumentError, match="lower <= upper"):
        philc.VariationalSymmetryLaw(cost, g, 1.0, bounds=(1.0, -1.0)).init(g.zeros(2))


def test_bad_models_and_names_are_rejected_before_running(tmp_path):
    g = philc.TimeGrid(1.0, 1e-3)
    args = (["tau1", "tau2"], ["theta1", "theta2"], ARM.KP, ARM.KD)
    with pytest.raises(InvalidArgumentError, match="no such MJCF file"):
        MujocoPlant(tmp_path / "missing.xml", g, *args)
    with pytest.raises(InvalidArgumentError, match="does not parse as MJCF"):
        MujocoPlant("<mujoco><worldbody><body></mujoco>", g, *args)
    with pytest.raises(InvalidArgumentError, match="no actuator named 'motor9'.*tau1"):
        MujocoPlant(paper_arm_mjcf(), g, ["tau1", "motor9"], ["theta1", "theta2"], ARM.KP, ARM.KD)
    with pytest.raises(InvalidArgumentError, match="no joint named 'elbow'"):
        MujocoPlant(paper_arm_mjcf(), g, ["tau1", "tau2"], ["theta1", "elbow"], ARM.KP, ARM.KD)
    with pytest.raises(
        InvalidArgumentError, match="not a whole number of the model's physics steps"
    ):
        MujocoPlant(paper_arm_mjcf(), philc.TimeGrid(1.2, 0.0012), *args)  # 0.0012 = 2.4 x 0.5 ms
    with pytest.raises(InvalidArgumentError, match="does not drive joint"):
        MujocoPlant(paper_arm_mjcf(), g, ["tau2", "tau1"], ["theta1", "theta2"], ARM.KP, ARM.KD)
    plant = MujocoPlant(paper_arm_mjcf(), g, *args)
    with pytest.raises(
        InvalidArgumentError, match=r"`u` must be a signal of shape .*\(1001, 2\).*\(1001, 3\)"
    ):
        plant.run(np.zeros((g.n_nodes, 3)))


@pytest.mark.slow
def test_third_party_reacher_learns_100x():
    """gymnasium's reacher.xml, loaded unmodified: joints joint0/joint1, its two motors
    (gear 200, ctrlrange +-1), PD KP = (20, 10), KD = (12, 3.5), physics step overridden to 1 ms.
    The claim (docs/blackbox.md): the cost falls by more than 1e4 in 200 periods (measured
    28 000x by ``benchmarks/bench_learning.py``), not monotonically (the gain is far too high
    for this plant's scale: it rises, measured 31 times), and the actuator limits are never
    reached. The first cost is that of the zero input, which leaves the arm at rest at q = 0:
    1/2 ||y_d||^2 on the grid (trapezoid rule), to rounding."""
    path = str(resources.files("gymnasium").joinpath("envs/mujoco/assets/reacher.xml"))
    g = philc.TimeGrid(4.0, 0.01)
    plant = MujocoPlant(
        path, g, [0, 1], ["joint0", "joint1"], (20.0, 10.0), (12.0, 3.5), substeps=10
    )
    yd = tracking_reference(g.t, 4.0, "rest-to-rest")
    cost = philc.Cost(philc.Tracking(yd))
    law = philc.VariationalSymmetryLaw(cost, g, 120.0)
    h = philc.run_repetitive(plant, law, cost, 200, 0.05)
    c = np.asarray(h.nominal_costs)
    assert c[0] == pytest.approx(0.5 * philc.norm(g, yd) ** 2, rel=1e-12)
    assert c[0] / np.min(c) > 1e4 and c[0] / c[-1] > 1e4, (c[0], c[-1])
    assert np.any(np.diff(c) > 0)  # not monotone at this gain
    assert sum(int(r.saturated.sum()) for r in h.records) == 0  # the limits were never reached


def test_mujoco_through_a_configuration_and_resume(tmp_path):
    cfg = RunSpec.from_dict(
        {
            "name": "mj",
            "plant": {"model": "mujoco", "substeps": 10},
            "grid": {"dt": 0.01},
            "cost": {"tracking": {"reference": "rest-to-rest"}},
            "scheduler": {"periods": 6},
        }
    )
    full = run_config(cfg, tmp_path / "a", progress=False)
    assert np.all(np.diff(full.nominal_costs) < 0)
    run_config(cfg, tmp_path / "b", periods=3, progress=False)
    resumed = resume_run(tmp_path / "b", periods=6, progress=False)
    # The stored state is (q, p); restoring MuJoCo's velocity as M^-1 p is exact to rounding
    # only (measured 7e-17 rad after 3 more periods), unlike the bit-identical simulated plant.
    for a, b in zip(full.records, resumed.records, strict=True):
        np.testing.assert_allclose(a.y, b.y, rtol=0, atol=1e-12)


def test_noise_of_1e3_rad_still_learns_100x():
    g = philc.TimeGrid(4.0, 1e-3)
    cost = philc.Cost(philc.Tracking(tracking_reference(g.t)))
    for repeats, periods in ((1, 200), (2, 200)):
        plant = NoisyPlant(philc.SimulatedPlant(ARM.closed_loop(), g), std=1e-3, seed=7)
        law = philc.VariationalSymmetryLaw(cost, g, 120.0, repeats=repeats)
        h = philc.run_repetitive(plant, law, cost, periods, 0.05)
        c = h.nominal_costs
        assert c[0] / c[-1] >= 100, (repeats, c[0], c[-1])


def test_callback_plant_drives_the_repetitive_scheme():
    """A stand-in device: a simulated arm behind callbacks, with a 2-sample delay and noise."""
    g = philc.TimeGrid(4.0, 1e-2)
    device = philc.SimulatedPlant(ARM.closed_loop(), g)
    rng = np.random.default_rng(3)

    def run(u):
        delayed = np.vstack([np.repeat(u[:1], 2, axis=0), u[:-2]])
        tr = device.run(delayed)
        return tr.y + 1e-4 * rng.standard_normal(tr.y.shape), tr.x

    def rest(b, max_wait):
        r = device.rest(b, max_wait)
        return r.delta_t, r.reached, r.x

    plant = CallbackPlant(g, 2, run, rest, reset=device.reset)
    cost = philc.Cost(philc.Tracking(tracking_reference(g.t)))
    law = philc.VariationalSymmetryLaw(cost, g, 120.0)
    h = philc.run_repetitive(plant, law, cost, 40, 0.05)
    assert h.nominal_costs[-1] < 0.05 * h.nominal_costs[0]
    assert h.records[-1].x_after is not None and h.records[1].delta_t > 0
    bad = CallbackPlant(g, 2, lambda u: np.zeros((3, 2)), rest)
    with pytest.raises(InvalidArgumentError, match="the output returned by `run`"):
        bad.run(g.zeros(2))
    with pytest.raises(InvalidArgumentError, match="`rest` must return"):
        CallbackPlant(g, 2, run, lambda b, w: 0.0).rest(0.1, 1.0)


@pytest.mark.parametrize("problem", ["tracking", "optimal"])
def test_paper_problems_on_mujoco_match_the_jax_model(problem):
    """The shipped configuration with plant = mujoco, on a 10 ms grid for speed: monotone, and the
    final cost within 10 % of the JAX model's (full runs: README, 0.07 % apart)."""
    from philc.experiments.reproduce import paper_spec

    base = paper_spec(problem)
    mj = paper_spec(f"{problem}-mujoco")
    finals = []
    for spec in (base, mj):
        spec = spec.with_({"grid.dt": 0.01})
        if spec.plant.kind == "mujoco":
            spec = spec.with_({"plant.substeps": 20})
        setup = build(spec)
        h = philc.run_repetitive(setup.plant(), setup.law(), setup.cost, 30, spec.scheduler["b"])
        assert h.monotone
        finals.append(h.final_cost)
    assert abs(finals[1] / finals[0] - 1) <= 0.10, finals


def test_integrator_from_a_configuration_and_the_fingerprint_at_its_default():
    import mujoco

    base = {"name": "mj", "plant": {"model": "mujoco"}, "cost": {"tracking": {}}}
    spec = RunSpec.from_dict({**base, "plant": {"model": "mujoco", "integrator": "implicitfast"}})
    plant = build(spec).plant()
    assert plant.model.opt.integrator == int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
    default = RunSpec.from_dict(base)
    assert build(default).plant().model.opt.integrator == int(
        mujoco.mjtIntegrator.mjINT_RK4
    )  # 'model' keeps the file's RK4
    # run directories made before the key existed still resume: it is not fingerprinted at
    # 'model', and is at any other value
    explicit = RunSpec.from_dict({**base, "plant": {"model": "mujoco", "integrator": "model"}})
    assert explicit.fingerprint() == default.fingerprint() != spec.fingerprint()
    with pytest.raises(Exception, match="integrator"):
        RunSpec.from_dict({**base, "plant": {"model": "mujoco", "integrator": "rk4"}})

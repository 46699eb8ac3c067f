"""Measurement noise: the estimate, the cost floor, rig realism, acceptance under noise, stopping."""

import numpy as np
import pytest

import philc
from philc.config import ConfigError, RunSpec
from philc.costs import Cost, InputEnergy, TimeSymmetry, Tracking, ViaPoints
from philc.laws import LBFGSLaw
from philc.noise_level import NoiseAccumulator, residual_stats
from philc.plants import NoisyPlant
from philc.signals import TimeGrid, window
from philc.systems import mass_spring_damper_chain

GRID = TimeGrid(2.0, 2e-3)


def _chain_plant(grid=GRID):
    system = mass_spring_damper_chain([1.0, 0.5], [4.0, 2.0], [0.8, 0.6])
    return philc.SimulatedPlant(system, grid)


def _smooth_input(grid, m=2):
    t = grid.t[:, None]
    return 0.5 * np.sin(2 * np.pi * t / grid.L * np.arange(1, m + 1))


def _mc(cost, grid, std, y, draws, seed=1):
    """Monte-Carlo of Γ(u, y + n) − Γ(u, y) for a perfect input (y its exact output)."""
    rng = np.random.default_rng(seed)
    u = grid.zeros(y.shape[1])
    base = cost.value(grid, u, y).total
    vals = [
        cost.value(grid, u, y + std * rng.standard_normal(y.shape)).total - base
        for _ in range(draws)
    ]
    return np.mean(vals), np.std(vals, ddof=1)


def _costs(grid, m):
    yd = 0.3 * np.cos(2 * np.pi * grid.t / grid.L)[:, None] * np.ones(m)  # time-symmetric
    F = window(grid, [0.0, grid.L / 2, grid.L], 0.1)
    return {
        "tracking": Cost(Tracking(yd, 2.0)),
        "optimal (10)": Cost(ViaPoints(yd, F, 100.0), TimeSymmetry(10.0), InputEnergy(1e-3)),
    }


@pytest.mark.parametrize("name", ["tracking", "optimal (10)"])
def test_floor_equals_a_monte_carlo_of_a_perfect_input(name):
    """The analytic floor E ½⟨n, Γ_yy n⟩ against 4000 draws of the measured cost of an input
    whose output is exactly the reference (bound: 4 standard errors of the Monte-Carlo mean)."""
    std = np.array([1e-3, 2e-3])
    cost = _costs(GRID, 2)[name]
    y = np.asarray(cost.terms[0].reference)
    floor, spread = cost.noise_moments(GRID, std)
    mean, sd = _mc(cost, GRID, std, y, 4000)
    assert abs(mean - floor) <= 4 * sd / np.sqrt(4000)
    if name == "tracking":  # ½σ²L per channel, weight 2
        assert floor == pytest.approx(2.0 * 0.5 * np.sum(std**2) * GRID.L, rel=1e-12)
        assert spread == pytest.approx(sd, rel=0.1)  # one term: exact sd, MC within 10 %
    else:  # three terms: the spread is an upper bound (standard deviations added)
        assert spread >= 0.95 * sd


def test_floor_of_the_observation_tail():
    """Restricted terms and the tail's own term on the extended window, against Monte-Carlo."""
    std = np.array([1.5e-3, 1e-3])
    yd = 0.2 * np.sin(GRID.t)[:, None] * np.ones(2)
    ext, cost, _ = philc.tail.extend(Cost(Tracking(yd)), GRID, philc.tail.ObservationTail(1.0, 3.0))
    y = np.zeros((ext.n_nodes, 2))
    y[: GRID.n_nodes] = yd
    floor, _ = cost.noise_moments(ext, std)
    mean, sd = _mc(cost, ext, std, y, 3000)
    assert abs(mean - floor) <= 4 * sd / np.sqrt(3000)
    assert floor == pytest.approx(0.5 * np.sum(std**2) * (GRID.L + 3.0 * 1.0), rel=1e-12)


def test_a_term_without_noise_moments_is_estimated_by_monte_carlo():
    class Plain:  # a user's term: only the protocol
        name = "plain"

        def __init__(self, inner):
            self.inner = inner

        def __getattr__(self, a):
            if a == "noise_moments":
                raise AttributeError(a)
            return getattr(self.inner, a)

    yd = np.zeros((GRID.n_nodes, 2))
    exact = Cost(Tracking(yd)).noise_moments(GRID, 1e-3)[0]
    approx = Cost(Plain(Tracking(yd))).noise_moments(GRID, 1e-3)[0]
    assert approx == pytest.approx(exact, rel=0.01)  # 64 draws of 2002 nodes: ~0.4 % error


def test_sigma_estimated_from_the_waits_and_from_the_trials():
    """σ within 5 % per channel after 3 periods (the issue asks 20 %), waits preferred."""
    std = np.array([1e-3, 3e-4])
    plant = NoisyPlant(_chain_plant(), std, seed=4)
    acc = NoiseAccumulator()
    for _ in range(3):
        trial = plant.run(_smooth_input(GRID))
        acc.add_trial(trial.y)
        wait = plant.rest(1e-3, 10.0)
        assert wait.y is not None and wait.y.shape[1] == 2
        acc.add_wait(*residual_stats(wait.y))
    sigma, source, _ = acc.std()
    assert source == "waits"
    assert np.all(np.abs(sigma / std - 1) < 0.05)
    trials_only = NoiseAccumulator(trial_ss=acc.trial_ss, trial_n=acc.trial_n).std()
    assert trials_only[1] == "trials" and np.all(np.abs(trials_only[0] / std - 1) < 0.05)


def test_quantisation_seeded_and_resumable():
    q = 1e-3
    a = NoisyPlant(_chain_plant(), 2e-4, seed=7, resolution=q)
    b = NoisyPlant(_chain_plant(), 2e-4, seed=7, resolution=q)
    u = _smooth_input(GRID)
    ta, tb = a.run(u), b.run(u)
    assert np.array_equal(ta.y, tb.y)
    assert np.allclose(ta.y / q, np.round(ta.y / q), atol=1e-9)  # on the count grid
    assert np.abs(ta.y - ta.y_true).max() <= q / 2 + 6 * 2e-4
    # a second trial after restoring the state at trial 1 sees the same noise as an uninterrupted one
    a.rest(1e-3, 5.0)
    x, t = a.state, a.time
    t2 = a.run(u)
    c = NoisyPlant(_chain_plant(), 2e-4, seed=7, resolution=q)
    c.restore(x, t, 1)
    assert np.array_equal(c.run(u).y, t2.y)


def test_true_output_equals_a_noise_free_replay_also_with_actuator_noise():
    clean = _chain_plant()
    noisy = NoisyPlant(_chain_plant(), 1e-3, seed=2, input_std=0.05)
    u = _smooth_input(GRID)
    trial = noisy.run(u)
    assert np.array_equal(trial.u, u)  # the commanded input is recorded
    assert np.array_equal(trial.y_true, clean.run(u).y)
    # the actuator noise moved the physics: the state differs from the clean plant's
    assert not np.allclose(noisy.state, clean.state)


def _arm_spec(**noise):
    d = RunSpec.from_toml(philc.experiments.reproduce.paper_config_path("tracking")).to_dict()
    d["law"] = {"kind": "lbfgs"}
    d["grid"]["dt"] = 2e-3
    d["scheduler"]["periods"] = 200
    d["noise"] = {"seed": 0, **noise}
    return RunSpec.from_dict(d)


@pytest.fixture(scope="module")
def noisy_run():
    """The paper's arm at σ = 1 mrad, lbfgs with no gain, stopped at 2.5 × the floor."""
    spec = _arm_spec(std=1e-3).with_({"scheduler.stop_at_floor": 2.5})
    return philc.engine.runner.run_spec(spec, progress=False)


def test_learning_to_the_floor_stops_there_and_says_so(noisy_run):
    h = noisy_run
    est = h.noise
    assert est.source == "waits" and np.all(np.abs(est.std / 1e-3 - 1) < 0.05)
    assert h.stopped and "noise floor reached" in h.stopped
    assert len(h) < 200
    last3 = h.nominal_costs[-3:]
    assert np.all(last3 <= 2.5 * est.floor)
    # a measured cost is the true cost plus about the floor: the learned input is near it
    assert h.learned.true_cost <= 1.5 * est.floor
    # the true cost is that of a noise-free replay of the trial from its own start state
    setup = philc.config.build(_arm_spec(std=1e-3))
    for r in (h.nominal[0], h.learned):
        replay = philc.simulate(setup.system, setup.run_grid, r.u, r.x_start)
        assert r.true_cost == setup.run_cost.value(setup.run_grid, r.u, replay.y).total
    rejected = np.mean([k == "rejected" for k in h.kinds])
    assert rejected <= 0.10


def test_acceptance_rate_of_an_equally_good_candidate():
    """Two measurements of the same true cost: rejected at the stated 2.3 % (z = 2; bound 5 %
    over 400 draws), and about half the time without the tolerance (v0.2)."""
    grid = TimeGrid(1.0, 1e-3)
    yd = np.zeros((grid.n_nodes, 1))
    y_true = 0.01 * np.sin(2 * np.pi * grid.t)[:, None]
    cost = Cost(Tracking(yd))
    rng = np.random.default_rng(3)
    rates = {}
    for z in (2.0, 0.0):
        law = LBFGSLaw(cost, grid, 1.0, noise_tolerance=z)
        state = law.init(grid.zeros(1))
        rejected = 0
        for _ in range(400):
            y1 = y_true + 1e-3 * rng.standard_normal(y_true.shape)
            s = state.evolve(
                stage="candidate",
                data={
                    "y": y1,
                    "cost": cost.value(grid, state.u, y1).total,
                    "d": grid.zeros(1),
                    "g": grid.zeros(1),
                    "alpha": 1.0,
                    "k0": 1.0,
                },
            )
            y2 = y_true + 1e-3 * rng.standard_normal(y_true.shape)
            trial = philc.Trial(0.0, grid.t, state.u, y2, noise_std=np.array([1e-3]))
            rejected += law.update(s, trial)[1].kind == "rejected"
        rates[z] = rejected / 400
    assert rates[2.0] <= 0.05
    assert 0.4 <= rates[0.0] <= 0.6


@pytest.mark.parametrize(
    "key, value, words",
    [
        ("noise.std", -1e-3, "non-negative"),
        ("noise.std", float("nan"), "finite"),
        ("noise.std", [1e-3], "one per channel"),
        ("noise.resolution", -1.0, "non-negative"),
        ("noise.input_std", [0.1, -0.1], "non-negative"),
        ("scheduler.stop_at_floor", 0.5, "at least 1"),
        ("law.probe", "big", "one of"),
    ],
)
def test_bad_noise_keys_are_refused_by_name(key, value, words):
    with pytest.raises(ConfigError) as err:
        _arm_spec(std=1e-3).with_({key: value})
    table, name = key.split(".")
    assert f"[{table}] {name}" in str(err.value) and words in str(err.value)


def test_a_plant_too_noisy_to_learn_is_warned_about():
    spec = _arm_spec(std=0.8).with_({"scheduler.periods": 3})  # floor 2.6, first cost 1.35 + 2.6
    with pytest.warns(philc.errors.PhilcWarning, match="floor"):
        philc.engine.runner.run_spec(spec, progress=False)


def test_sigma_of_a_mujoco_plant_from_its_trials():
    """A black box that reports no output during its waits: σ from the trials' own outputs,
    within 5 % per channel after two periods, and the noise-free cost of every trial."""
    pytest.importorskip("mujoco")
    from pathlib import Path

    path = Path(__file__).parents[1] / "examples" / "robots" / "reacher.toml"
    d = RunSpec.from_toml(path).to_dict()
    d["scheduler"]["periods"] = 2
    d["noise"] = {"std": [1e-3, 2e-3], "seed": 5}
    h = philc.engine.runner.run_spec(RunSpec.from_dict(d), progress=False)
    est = h.noise
    assert est.source == "trials"
    assert np.all(np.abs(est.std / np.array([1e-3, 2e-3]) - 1) < 0.05)
    # the first trial (u = 0 from rest) without noise is the noise-free run's first trial
    d.pop("noise")
    d["scheduler"]["periods"] = 1
    clean = philc.engine.runner.run_spec(RunSpec.from_dict(d), progress=False)
    assert h.records[0].true_cost == pytest.approx(clean.records[0].cost, rel=1e-12)
    assert all(r.true_cost is not None for r in h.records)


def test_sigma_from_repeated_trials_in_reset_ilc():
    """The paper's law with repeats = 2 in reset-based ILC: pairs of trials of one input from
    one state, whose difference is pure noise (no wait, so no wait samples)."""
    std = np.array([2e-3, 5e-4])
    plant = NoisyPlant(_chain_plant(), std, seed=9)
    y_d = 0.1 * np.sin(np.pi * GRID.t)[:, None] * np.ones(2)
    cost = Cost(Tracking(y_d))
    law = philc.VariationalSymmetryLaw(cost, GRID, 1.0, repeats=2)
    h = philc.run_ilc(plant, law, cost, 4)
    est = h.noise
    assert est.source == "repeats"
    assert np.all(np.abs(est.std / std - 1) < 0.05)


def test_status_shows_the_learned_cost_beside_the_last_trial(tmp_path):
    """`philc status` reads the learned (last accepted nominal) input's cost, not whatever trial
    came last (a probe or a rejected candidate measures something else)."""
    from philc.experiments.status import status, status_text

    out = tmp_path / "run"
    h = philc.engine.runner.run_spec(
        _arm_spec(std=1e-3).with_({"scheduler.periods": 6}), out, progress=False
    )
    s = status(out)
    assert s["learned_cost"] == h.learned.cost and s["learned_period"] == h.learned.index
    assert s["last_kind"] == h.records[-1].kind and h.records[-1].kind != "nominal"
    assert f"learned input: cost {h.learned.cost:.6g}" in status_text(out)


@pytest.mark.parametrize(
    "key, value", [("scheduler.max_wait", 1e308), ("scheduler.periods", 10**13)]
)
def test_a_time_scale_that_would_overflow_is_refused_by_name(key, value):
    with pytest.raises(ConfigError, match=rf"\[scheduler\] {key.split('.')[1]}.*grid steps"):
        _arm_spec().with_({key: value})


def test_report_cost_table_shows_the_learned_cost_beside_each_sampled_trial(tmp_path):
    from philc.report import write_report

    out = tmp_path / "run"
    h = philc.engine.runner.run_spec(
        _arm_spec(std=1e-3).with_({"scheduler.periods": 10}), out, progress=False
    )
    text = write_report(out).read_text()
    last_nominal = [r for r in h.records if r.kind == "nominal"][-1]
    row = next(ln for ln in text.splitlines() if ln.startswith("| 10 |"))
    assert f"{last_nominal.cost:.4g} (period {last_nominal.index})" in row
    assert f"{h.records[9].cost:.4g} ({h.records[9].kind})" in row
    assert "## Measurement noise" in text and "floor" in text


def test_noise_free_lbfgs_rejects_few_candidates_and_still_learns_fast():
    """Paper tracking without noise (b = 0.05, the paper's ball), 200 periods: the restarts'
    repeated measurements give the start-state spread r², so a candidate no worse than the
    accepted input by more than that spread is kept. The claim (docs/noise.md) is a comparison
    with the same law and ``noise_tolerance = 0``: fewer rejected trials (measured 7.5 % against
    13 %), a learned cost no higher (4.65e-6 against 5.55e-6), and, as before, at most 10 % of
    the trials rejected and 1000x by period 11 (measured 11)."""
    d = RunSpec.from_toml(philc.experiments.reproduce.paper_config_path("tracking")).to_dict()
    d["law"] = {"kind": "lbfgs"}
    d["scheduler"]["periods"] = 200
    runs = {}
    for tol in (2.0, 0.0):
        d["law"]["noise_tolerance"] = tol
        runs[tol] = philc.engine.runner.run_spec(RunSpec.from_dict(d), progress=False)
    h, plain = runs[2.0], runs[0.0]
    rejected = {t: np.mean([k == "rejected" for k in r.kinds]) for t, r in runs.items()}
    assert rejected[2.0] < rejected[0.0] and rejected[2.0] <= 0.10, rejected
    assert h.learned.cost <= plain.learned.cost, (h.learned.cost, plain.learned.cost)
    costs = h.nominal_costs
    first = next(r.index for r in h.nominal if r.cost <= costs[0] / 1000)
    assert first <= 11
    assert h.final_state["repeat_spread"].size >= 1


def _paper_law_spec(std, anneal):
    d = RunSpec.from_toml(philc.experiments.reproduce.paper_config_path("tracking")).to_dict()
    d["law"] = {"kind": "variational-symmetry", "gain": 120.0, "anneal": anneal}
    d["scheduler"]["periods"] = 200
    if std:
        d["noise"] = {"std": std, "seed": 0}
    return RunSpec.from_dict(d)


def test_annealed_paper_law_learns_below_its_fixed_gain_floor():
    """σ = 10 mrad: the fixed gain K = 120 stalls at 0.8–0.9 × the floor (0.92 at period 200);
    annealed (K/(1 + (i − i0)/5) from the stall) it keeps improving: measured 0.52 ×. Bound:
    annealed ≤ 0.7 × the fixed gain's noise-free cost, well outside their seed-to-seed spread."""
    run = philc.engine.runner.run_spec
    fixed = run(_paper_law_spec(1e-2, False), progress=False)
    annealed = run(_paper_law_spec(1e-2, True), progress=False)
    assert annealed.final_state["anneal_from"] is not None
    assert fixed.final_state["anneal_from"] is None
    assert annealed.learned.true_cost <= 0.7 * fixed.learned.true_cost
    assert annealed.learned.true_cost <= 0.6 * annealed.noise.floor


def test_anneal_without_noise_is_the_papers_law():
    """No noise, no floor: the gain never anneals and the run is the paper's, bit for bit."""
    run = philc.engine.runner.run_spec
    a = run(_paper_law_spec(0, True).with_({"scheduler.periods": 40}), progress=False)
    b = run(_paper_law_spec(0, False).with_({"scheduler.periods": 40}), progress=False)
    assert a.final_state["anneal_from"] is None
    assert np.array_equal(a.nominal_costs, b.nominal_costs)


def test_anneal_must_be_a_bool():
    with pytest.raises(ConfigError, match=r"\[law\] anneal: must be true or false; got 1"):
        _paper_law_spec(0, 1)


def test_lbfgs_keeps_the_short_memory_only_near_the_noise_floor():
    """``floor_memory`` pairs once the accepted cost is within NEAR_FLOOR × the floor that σ
    implies, ``memory`` above it and without noise."""
    from philc.laws.lbfgs import NEAR_FLOOR

    grid = TimeGrid(1.0, 0.01)
    cost = Cost(Tracking(np.zeros((grid.n_nodes, 2))))
    law = LBFGSLaw(cost, grid, memory=10, floor_memory=5)
    sigma = np.array([1e-3, 2e-3])
    floor = cost.noise_moments(grid, sigma)[0]
    state = law.init(np.zeros((grid.n_nodes, 2)))
    at = {
        c: law._memory(state.evolve(data={**state.data, "cost": c}), sigma)
        for c in (0.5 * NEAR_FLOOR * floor, 2.0 * NEAR_FLOOR * floor)
    }
    assert list(at.values()) == [5, 10]
    assert law._memory(state.evolve(data={**state.data, "cost": floor}), np.zeros(2)) == 10
    assert (
        LBFGSLaw(cost, grid, memory=3, floor_memory=5)._memory(
            state.evolve(data={**state.data, "cost": floor}), sigma
        )
        == 3
    )
    with pytest.raises(philc.errors.InvalidArgumentError, match="floor_memory"):
        LBFGSLaw(cost, grid, floor_memory=0)

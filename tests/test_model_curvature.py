"""ModelCurvatureLaw: the measured gradient with the model's curvature (Levenberg–Marquardt),
from Python and from TOML, with the model exact, wrong, and as an MJCF."""

import numpy as np
import pytest

import philc
from philc.config import ConfigError, RunSpec, build
from philc.engine.runner import run_spec
from philc.errors import InvalidArgumentError
from philc.experiments.init_file import init_config
from philc.experiments.init_robot import inspect_model
from philc.experiments.reproduce import paper_config_path
from philc.laws import LBFGSLaw, ModelCurvatureLaw, NormOptimalLaw, law_model
from philc.laws.model_curvature import TAU

GRID = philc.TimeGrid(L=2.0, dt=0.01)
COST = philc.Cost(philc.Tracking(0.25 * np.sin(np.pi * GRID.t / 2.0)[:, None] ** 2))
TRUE = philc.mass_spring_damper(1.0, 4.0, 3.0)


def _run(law, periods, b=0.01, plant=None):
    plant = plant or philc.SimulatedPlant(TRUE, GRID)
    return philc.run_repetitive(plant, law, COST, periods, b=b)


def _trials_to(history, factor):
    c0 = history.nominal_costs[0]
    return next((r.index for r in history.nominal if r.cost <= c0 / factor), None)


def test_the_step_is_the_dense_levenberg_marquardt_solve(rng):
    """The band solve of (GᵀPG + S + λW) δu = −W g against the same equation built densely
    from G's columns (unit inputs through the forward recurrence) and solved by numpy:
    measured 2.3e-15 relative, bound 1e-9 (the two factorisations' rounding at a condition
    number near 1/λ)."""
    law = ModelCurvatureLaw(COST, GRID, TRUE)
    model = law_model(TRUE)
    u = 0.2 * np.sin(np.outer(GRID.t, [1.0]))
    jac = model.jacobians(GRID, u, np.zeros(2))
    g = rng.standard_normal(u.shape)
    lam = 1e-3
    du = law._solve_many(jac, g[None], lam)[0]
    n = u.size
    G = np.stack([jac.jvp(e.reshape(u.shape)).ravel() for e in np.eye(n)], axis=1)
    P, S = (m.toarray() for m in law._hessians)
    W = np.diag(np.repeat(GRID.weights, 1))
    want = np.linalg.solve(G.T @ P @ G + S + lam * W, -W @ g.ravel())
    assert np.linalg.norm(du.ravel() - want) <= 1e-9 * np.linalg.norm(want)


def test_the_step_descends_however_wrong_the_model(rng):
    """⟨g, δu⟩_W < 0 for any model: (GᵀPG + S + λW) is positive definite. Models from the
    plant itself to 5× the mass and 20× the damping, random gradients."""
    u = 0.2 * np.sin(np.outer(GRID.t, [1.0]))
    for mass, damping in ((1.0, 3.0), (2.0, 30.0), (5.0, 60.0), (0.3, 0.5)):
        model = philc.mass_spring_damper(mass, 4.0, damping)
        law = ModelCurvatureLaw(COST, GRID, model)
        jac = law_model(model).jacobians(GRID, u, np.zeros(2))
        for _ in range(5):
            g = rng.standard_normal(u.shape)
            du = law._solve_many(jac, g[None], 1e-4)[0]
            assert philc.signals.inner(GRID, g, du) < 0


def test_the_exact_model_learns_in_a_few_trials_and_lambda_follows_the_prediction():
    """The model exact: 1e3x below the first cost at trial 3 (nominal, probe, the first
    candidate; L-BFGS needs 20 here), 1e6x at trial 7, no rejection; the model predicted
    well (ρ ≈ 1), so λ shrank by Madsen–Nielsen's factor 1/3 at the accepted steps. The ball
    b = 1e-4: with b = 0.01 every trial's own start moves its cost by up to 2e-5, which is the
    floor a measured cost then meets (1e6x below 0.023 is 2.3e-8)."""
    h = _run(ModelCurvatureLaw(COST, GRID, TRUE), 12, b=1e-4)
    assert _trials_to(h, 1e3) == 3
    assert _trials_to(h, 1e6) <= 7
    assert h.kinds.count("rejected") == 0
    lams = [r.info["lam"] for r in h.records if r.kind == "probe"]
    assert lams[1] == pytest.approx(lams[0] / 3.0, rel=1e-6)
    lbfgs = _run(LBFGSLaw(COST, GRID), 30)
    assert _trials_to(lbfgs, 1e3) > 3 * _trials_to(h, 1e3)


def test_a_badly_wrong_model_still_converges_and_is_reported():
    """Twice the mass and ten times the damping: the law still reaches 1e3x (measured at
    trial 25 of 40), more slowly than with the exact model; its first probe measures the
    model's gradient 82 % off the plant's, and the report says so. Norm-optimal ILC with
    the same model diverges (r from 1e-6 to 1e-4: stopped at period 6 or 7)."""
    wrong = philc.mass_spring_damper(2.0, 4.0, 30.0)
    for r in (1e-6, 1e-4):
        with pytest.raises(philc.errors.DivergenceError):
            _run(NormOptimalLaw(COST, GRID, wrong, r), 40)
    h = _run(ModelCurvatureLaw(COST, GRID, wrong), 40)
    assert _trials_to(h, 1e3) is not None
    assert _trials_to(h, 1e3) > 3
    first = next(r for r in h.records if r.kind == "probe")
    assert first.info["disagreement"] > 0.5
    lines = "\n".join(philc.report.model_lines(h))
    assert f"{100 * first.info['disagreement']:.2g} %" in lines


def test_norm_optimal_with_a_wrong_model_is_biased_where_this_law_is_not():
    """An optimal-control cost with an input penalty (ViaPoints + InputEnergy): norm-optimal
    ILC with a wrong model converges to the wrong model's optimum, this law to the plant's.
    The plant's optimum from an optimiser with the true model (norm-optimal on the plant's own
    model, run to convergence); bound: this law within 1 % of it, norm-optimal with the wrong
    model at least 5 % above it (measured 0.08 % and 17 %)."""
    yd = 0.3 * np.cos(2 * np.pi * GRID.t / GRID.L)[:, None]
    F = philc.signals.window(GRID, [0.0, GRID.L / 2, GRID.L], 0.1)
    cost = philc.Cost(philc.ViaPoints(yd, F, 100.0), philc.InputEnergy(1e-2))
    wrong = philc.mass_spring_damper(1.6, 4.0, 8.0)

    def final(law, periods):
        plant = philc.SimulatedPlant(TRUE, GRID)
        h = philc.run_repetitive(plant, law, cost, periods, b=1e-9)
        return cost.value(
            GRID, h.learned.u, philc.SimulatedPlant(TRUE, GRID).run(h.learned.u).y
        ).total

    best = final(NormOptimalLaw(cost, GRID, TRUE, 1e-6), 15)
    ours = final(ModelCurvatureLaw(cost, GRID, wrong), 40)
    biased = final(NormOptimalLaw(cost, GRID, wrong, 1e-6), 40)
    assert ours <= 1.01 * best
    assert biased >= 1.05 * best


def test_noise_learns_to_the_floor_with_few_rejections():
    """σ = 1 mrad on the paper's arm (tracking, dt = 2 ms, L-BFGS's noise test): the learned
    input's noise-free cost within 3x the noise floor after 120 periods (measured 1.3x) with
    at most 10 % of the trials rejected (measured 0)."""
    d = RunSpec.from_toml(paper_config_path("tracking")).to_dict()
    d["law"] = {"kind": "model-curvature"}
    d["grid"]["dt"] = 2e-3
    d["scheduler"]["periods"] = 120
    d["noise"] = {"seed": 0, "std": 1e-3}
    h = run_spec(RunSpec.from_dict(d), progress=False)
    assert h.learned.true_cost <= 3.0 * h.noise.floor
    assert np.mean([k == "rejected" for k in h.kinds]) <= 0.10


def test_the_mjcf_as_a_model_from_toml_learns_the_paper_arm_in_six_trials(tmp_path):
    """`philc init paper-arm --model`'s file: the MJCF is the plant and the law's model. 1e3x
    below the first cost within 6 trials (measured 3), every experiment counted."""
    init = inspect_model("paper-arm")
    text = init_config(init, "pa", model=True).replace("periods = 150", "periods = 8")
    path = tmp_path / "pa.toml"
    path.write_text(text)
    spec = RunSpec.from_toml(path)
    assert spec.law.kind == "model-curvature"
    assert spec.law.get("model")["file"] == "paper-arm"
    run = tmp_path / "run"
    h = run_spec(spec, run, progress=False, report=True, figures=False, gifs=False)
    assert _trials_to(h, 1e3) <= 6
    # the run says how far its model is from the plant: report, summary, status
    from philc.experiments.status import status_text

    first = next(r for r in h.records if r.kind == "probe").info["disagreement"]
    assert "## The model against the plant" in (run / "report.md").read_text()
    import json

    periods = json.loads((run / "summary.json").read_text())["periods"]
    assert periods[1]["model_disagreement"] == pytest.approx(first)
    assert f"{100 * first:.2g} % off at the first probe" in status_text(run)


def _paper_arm_dict(**law):
    import tomllib

    d = tomllib.loads(init_config(inspect_model("paper-arm"), "pa", model=True))
    if law:
        d["law"] = law
    return d


def test_model_tables_are_checked_by_name(tmp_path):
    bad = _paper_arm_dict(kind="model-curvature", model={"model": "mujoco", "file": "nowhere.xml"})
    with pytest.raises(ConfigError, match="nowhere.xml"):
        RunSpec.from_dict(bad, "pa.toml", None, tmp_path)
    free = _paper_arm_dict(kind="lbfgs", model={"model": "mujoco", "file": "paper-arm"})
    with pytest.raises(ConfigError, match="model-free: it takes no"):
        RunSpec.from_dict(free, "pa.toml", None, tmp_path)
    cg = _paper_arm_dict(
        kind="norm-optimal", solver="cg", model={"model": "mujoco", "file": "paper-arm"}
    )
    with pytest.raises(InvalidArgumentError, match="needs a JAX model"):
        build(RunSpec.from_dict(cg, "pa.toml", None, tmp_path)).law()


def test_a_law_state_resumes_bit_identically():
    """The law is a pure function of its state: a second law object fed the stored states
    asks for the same inputs (the linearisation is a memo, recomputed the same)."""
    law = ModelCurvatureLaw(COST, GRID, TRUE)
    h = _run(law, 8)
    twin = ModelCurvatureLaw(COST, GRID, TRUE)
    for r in h.records[:-1]:
        assert np.array_equal(twin.request(r.law_state).u, law.request(r.law_state).u)


def test_tau_is_a_small_share_of_the_measured_curvature():
    """The first λ is τκ plus the model's curvature error along the probe: with the model
    exact, τκ to the precision of that error (a few % of τκ here)."""
    h = _run(ModelCurvatureLaw(COST, GRID, TRUE), 2)
    probe = h.records[1]
    assert probe.info["lam"] == pytest.approx(TAU * probe.info["curvature"], rel=0.05)


def test_a_rejected_step_is_tried_on_the_other_gradient_when_the_two_disagree():
    """‖g − g_m‖ ≥ ‖g‖: a rejected step on the measured gradient is solved again on the
    model's at the same λ (the plant decides); below that, λ grows by ν on the same gradient."""
    from types import SimpleNamespace

    law = ModelCurvatureLaw(COST, GRID, TRUE)
    state = _run(law, 2, b=1e-9).records[-1].law_state  # after the first probe
    assert state.stage == "candidate" and state["source"] == "measured"
    worse = SimpleNamespace(y=np.full(state.u.shape, 10.0))  # a candidate whose cost rose
    jac = law._jacobians(state.u, state["x"])
    for disagreement, source, lam in ((2.0, "model", state["lam"]), (0.5, "measured", None)):
        st = state.evolve(data={"disagreement": disagreement})
        new, outcome = law.update(st, worse)
        assert outcome.kind == "rejected" and new["source"] == source
        if source == "model":
            assert new["lam"] == lam
            want = law._solve_many(jac, st["g_model"][None], lam)[0]
            np.testing.assert_allclose(new["d"], want, rtol=1e-12, atol=0)
        else:
            assert new["lam"] == pytest.approx(st["lam"] * st["nu"])


def test_philc_init_model_writes_the_law_and_its_model(tmp_path, capsys):
    from philc.cli import main

    path = tmp_path / "arm.toml"
    assert main(["init", "paper-arm", "--model", "-o", str(path)]) == 0
    spec = RunSpec.from_toml(path)
    assert spec.law.kind == "model-curvature"
    model = spec.law.get("model")
    assert model["model"] == "mujoco" and model["file"] == "paper-arm"
    assert model["KP"] == spec.feedback.values()["KP"]  # [plant]'s and [feedback]'s own keys
    assert "checked on the model" in capsys.readouterr().err


def test_a_cost_moved_by_the_trials_own_start_is_not_divergence():
    """At its floor the law's accepted costs are measured from starts anywhere in the ball:
    with b = 0.05 they vary more than 10x (the rise check as it was, 3 nominal costs above 10x
    the best, fires at period 55). Each accepted candidate reports how much its own start
    moved its cost (``start_effect``, its cost less its cost referred to the accepted start),
    and the check allows 10x that: the 60 periods run."""
    plant = philc.SimulatedPlant(TRUE, GRID)
    law = ModelCurvatureLaw(COST, GRID, TRUE)
    h = philc.run_repetitive(plant, law, COST, 60, b=0.05, rise_factor=10.0)
    assert len(h) == 60
    best, rising, fired = np.inf, 0, False
    for r in h.nominal:  # the check without the start effect
        rising = rising + 1 if r.cost > 10.0 * best else 0
        best = min(best, r.cost)
        fired = fired or rising >= 3
    assert fired
    effects = [r.info["start_effect"] for r in h.nominal if "start_effect" in r.info]
    assert effects and max(effects) > 0

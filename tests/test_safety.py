"""The safety envelope: input limits and rate before sending, the trust region, unsafe trials."""

from pathlib import Path

import numpy as np
import pytest

import philc
from philc.config import ConfigError
from philc.engine.runner import resume_run, run_spec
from philc.experiments.reproduce import paper_spec
from philc.store import open_run

GRID = philc.TimeGrid(L=1.0, dt=0.01)


def test_limit_input_clips_then_rate_limits_forward(rng):
    u = rng.normal(scale=3.0, size=(GRID.n_nodes, 2))
    safety = philc.Safety(u_max=[2.0, 1.0], u_rate=[50.0, 20.0])
    sent, changed = safety.limit_input(GRID, u)
    assert np.all(np.abs(sent) <= [2.0, 1.0])
    assert np.all(np.abs(np.diff(sent, axis=0)) <= np.array([50.0, 20.0]) * GRID.dt * (1 + 1e-12))
    np.testing.assert_array_equal(changed, np.count_nonzero(sent != u, axis=0))
    # the slew-rate limiter, written out sample by sample (an independent reference)
    ref = np.clip(u, [-2.0, -1.0], [2.0, 1.0])
    for k in range(1, ref.shape[0]):
        for c, r in enumerate([0.5, 0.2]):
            ref[k, c] = min(max(ref[k, c], ref[k - 1, c] - r), ref[k - 1, c] + r)
    np.testing.assert_allclose(sent, ref, rtol=0, atol=1e-14)
    # an input inside the envelope is sent bit for bit
    calm = 0.1 * np.sin(2 * np.pi * GRID.t)[:, None] * [1.0, 0.5]
    same, none = safety.limit_input(GRID, calm)
    assert same is calm or np.array_equal(same, calm)
    assert none.tolist() == [0, 0]


def test_first_violation_is_the_first_sample_outside():
    y = np.zeros((GRID.n_nodes, 2))
    y[40, 1] = 0.6
    y[55, 0] = -0.9
    y[70:, 0] = np.nan
    s = philc.Safety(y_lower=[-0.8, -1.0], y_upper=0.5)
    assert s.first_violation(y) == (40, 1)
    y[40, 1] = 0.0
    assert s.first_violation(y) == (55, 0)
    y[55, 0] = 0.0
    assert s.first_violation(y) == (70, 0)  # not finite is outside
    assert "sample 70" in s.describe(y, (70, 0), GRID)


@pytest.mark.parametrize(
    ("kwargs", "want"),
    [
        ({"u_max": -1.0}, "`u_max` must be > 0"),
        ({"u_rate": [1.0, 0.0]}, "`u_rate` must be > 0"),
        ({"step": 0.0}, "step"),
        ({"y_lower": [0.0, 1.0], "y_upper": [1.0, 1.0]}, "`y_lower` must be below `y_upper`"),
        ({"u_max": [[1.0]]}, "one value per channel"),
    ],
)
def test_bad_safety_arguments_are_named(kwargs, want):
    with pytest.raises(philc.errors.InvalidArgumentError, match=want):
        philc.Safety(**kwargs)


def _spec(periods=30, **safety):
    spec = paper_spec("tracking").with_(
        {
            "scheduler.periods": periods,
            "grid.dt": 0.01,
            "law.kind": "lbfgs",
            "law.gain": None,
            "law.eps": None,
        }
    )
    return spec.with_(safety=safety) if safety else spec


@pytest.fixture(scope="module")
def free_run():
    return run_spec(_spec(), progress=False)


def _updates(history):
    """‖Δū‖∞ of every accepted update, in order."""
    us = [r.u for r in history.records if r.kind == "nominal"]
    steps = [float(np.max(np.abs(b - a))) for a, b in zip(us, us[1:], strict=False)]
    return np.array([s for s in steps if s > 0])


@pytest.mark.parametrize("kind", ["lbfgs", "variational-symmetry"])
def test_the_trust_region_scales_every_update(kind):
    """Every update is within the trust region; the first (same probe, same gradient as
    without it) is the unconstrained one scaled, direction kept."""
    changes = {} if kind == "lbfgs" else {"law.kind": kind, "law.gain": 120.0}
    free = run_spec(_spec(8).with_(changes), progress=False)
    held = run_spec(_spec(8, step=0.5).with_(changes), progress=False)
    steps = _updates(held)
    assert steps.size >= 2 and np.all(steps <= 0.5 * (1 + 1e-12)), steps
    first = next(i for i, r in enumerate(free.records) if r.kind == "nominal" and i > 0)
    du = free.records[first].u - free.records[0].u
    assert np.max(np.abs(du)) > 0.5  # the unconstrained step is larger: the test means something
    expect = free.records[0].u + du * (0.5 / np.max(np.abs(du)))
    np.testing.assert_allclose(held.records[first].u, expect, rtol=0, atol=1e-12)


def test_unsafe_trials_shrink_the_next_step_and_learning_goes_on(free_run):
    """An envelope 0.05 rad around the learned output (the early steps overshoot it): the
    unsafe trials are recorded as such, no update after one is larger than half the change
    that led to it, and the run still learns (≥ 1000× in 30 periods; 3e4× without)."""
    y = free_run.records[-1].y
    held = run_spec(
        _spec(y_lower=list(y.min(0) - 0.05), y_upper=list(y.max(0) + 0.05)), progress=False
    )
    kinds = held.kinds
    assert kinds.count("unsafe") >= 2, kinds
    # independent of what the law records: the change that led to an unsafe candidate is the
    # candidate sent against the accepted input before it, and every update from that input on
    # is at most half of it
    checked = 0
    for i, r in enumerate(held.records):
        if r.kind != "unsafe" or r.requested != "candidate":
            continue
        j = max(k for k in range(i) if held.records[k].kind == "nominal")
        change = float(np.max(np.abs(r.u - held.records[j].u)))
        later = _updates(philc.History(held.grid, held.records[j:]))
        assert np.all(later <= 0.5 * change * (1 + 1e-12)), (r.index, change, later)
        checked += 1
    assert checked, "an unsafe candidate tightens the trust region"
    assert held.nominal_costs[0] / held.final_cost >= 1e3
    learned = held.learned.y
    assert (
        philc.Safety(y_lower=y.min(0) - 0.05, y_upper=y.max(0) + 0.05).first_violation(learned)
        is None
    )


def test_an_unsafe_initial_input_is_refused_by_name():
    with pytest.raises(philc.UnsafeTrialError, match="initial input"):
        run_spec(_spec(4, y_lower=[0.2, 0.2], y_upper=[1.0, 1.0]), progress=False)


def test_safety_from_toml_is_stored_and_resumes_bit_for_bit(tmp_path, free_run):
    y = free_run.records[-1].y
    spec = _spec(
        24,
        y_lower=list(y.min(0) - 0.05),
        y_upper=list(y.max(0) + 0.05),
        u_max=20.0,
        u_rate=2000.0,
    )
    cfg = tmp_path / "safe.toml"
    cfg.write_text(spec.to_toml())
    whole = run_spec(cfg, progress=False)
    out = tmp_path / "run"
    run_spec(cfg, out, periods=9, progress=False)
    resumed = resume_run(out, periods=24, progress=False)
    assert resumed.kinds == whole.kinds and "unsafe" in whole.kinds
    np.testing.assert_array_equal(open_run(out)["u"].values, np.stack([r.u for r in whole.records]))
    import json

    summary = json.loads((out / "summary.json").read_text())
    assert summary["unsafe_trials"] == whole.kinds.count("unsafe")
    flagged = [p for p in summary["periods"] if p["kind"] == "unsafe"]
    assert flagged and all("left the envelope" in p["unsafe"] for p in flagged)
    from philc.experiments.status import status_text

    assert f"unsafe trials (left the envelope): {len(flagged)}" in status_text(out)


def test_a_safe_plant_holds_a_python_law_to_its_step():
    """From Python: Safety(step=) on a SafePlant holds a law built without a trust region."""
    from philc.config import build

    setup = build(_spec(6))
    plant = philc.SafePlant(setup.plant(), philc.Safety(step=0.25))
    law = setup.law()
    assert law.max_step is None
    state = setup.initial_state(law)
    us = []
    for _ in range(6):
        state, rec = philc.step(plant, law, state, setup.run_cost, setup.schedule())
        us.append(state.u)
    steps = [np.max(np.abs(b - a)) for a, b in zip(us, us[1:], strict=False)]
    assert max(steps) > 0.2 and max(steps) <= 0.25 * (1 + 1e-12), steps


def test_default_envelope_is_the_joint_ranges_less_a_margin():
    pytest.importorskip("mujoco")
    from philc.config import RunSpec, build

    reacher = Path(philc.__file__).parent / "examples" / "robots" / "reacher.toml"
    spec = RunSpec.from_toml(reacher).with_(safety={"y_margin": 0.1})
    setup = build(spec)
    plant = setup.plant()
    ranges = plant.plant.joint_limits
    s = plant.safety
    for c in range(2):
        lo, hi = ranges[c]
        if np.isfinite(lo):
            assert s.y_lower[c] == pytest.approx(lo + 0.1 * (hi - lo))
            assert s.y_upper[c] == pytest.approx(hi - 0.1 * (hi - lo))
        else:
            assert s.y_lower is None or not np.isfinite(s.y_lower[c])


def test_bad_safety_keys_are_named():
    with pytest.raises(ConfigError, match=r"\[safety\] y_upper"):
        _spec(y_lower=[0.0, 0.0], y_upper=[0.0, 1.0])
    with pytest.raises(ConfigError, match=r"\[safety\] y_margin"):
        _spec(y_margin=0.5)
    with pytest.raises(ConfigError, match=r"\[safety\] u_rate"):
        _spec(u_rate=[1.0])

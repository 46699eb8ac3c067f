"""Three fixed arms of the zoo (``philc.experiments.zoo``), arms nobody tuned for: what
`philc init` promises of its file holds on each. Either it refuses in one line, or the file it
writes runs all its periods with no edit: every wait reaches the ball, and it learns 1000x
below the first cost. (The zoo at large is ``benchmarks/bench_zoo.py``'s to measure.)"""

import pytest

pytest.importorskip("mujoco")

import numpy as np  # noqa: E402

from philc.config import RunSpec  # noqa: E402
from philc.engine.runner import run_spec  # noqa: E402
from philc.errors import PhilcError  # noqa: E402
from philc.experiments.init_file import write_init  # noqa: E402
from philc.experiments.zoo import zoo, zoo_arm  # noqa: E402


def test_the_zoo_is_its_seed():
    assert zoo_arm(5).xml == zoo_arm(5).xml and zoo_arm(5).xml != zoo_arm(6).xml
    assert [a.seed for a in zoo(3, 1)] == [a.seed for a in zoo(3, 1)]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_init_files_of_zoo_arms_run_with_no_edit(tmp_path, seed):
    arm = zoo_arm(seed)
    xml = tmp_path / f"{arm.name}.xml"
    xml.write_text(arm.xml)
    try:
        path, _ = write_init(str(xml), tmp_path / f"{arm.name}.toml")
    except PhilcError as exc:  # refused before any trial: one line, naming why
        assert "\n" not in str(exc) and str(exc).startswith("philc init: "), exc
        return
    history = run_spec(path, progress=False)
    assert history.stopped is None and len(history) == 150, history.stopped
    assert all(r.reached for r in history.records), arm.description
    # measured: 1.1e9, 1.5e10, 5.7e7 below the first cost; 1000x at trials 5, 3, 14
    c0 = history.nominal_costs[0]
    assert history.learned.cost <= c0 / 1e3, arm.description
    assert _trials_to(history, 1e3) <= 30, arm.description


def _trials_to(history, factor):
    c0 = history.nominal_costs[0]
    return next((r.index for r in history.nominal if r.cost <= c0 / factor), np.inf)


def _zoo_file(tmp_path, seed):
    arm = zoo_arm(seed)
    xml = tmp_path / f"{arm.name}.xml"
    xml.write_text(arm.xml)
    return RunSpec.from_toml(write_init(str(xml), tmp_path / f"{arm.name}.toml")[0])


def test_init_files_scale_each_joint_and_probe_past_friction(tmp_path):
    """Zoo arm 2 (7 joints, dry friction on 4, servo stiffnesses 70-11000): init's file
    learns 1000x at trial 14 (measured; 5.7e7 in 150 periods). One K0 for all joints
    (``scaling = "scalar"``) stalls (measured 1.95x); probes not held above the friction
    (``probe_min = 0``) take 31 trials (measured) to 1000x."""
    spec = _zoo_file(tmp_path, 2)
    law = spec.to_dict()["law"]
    assert law["scaling"] == "channels" and max(law["probe_min"]) > 0, law
    full = run_spec(spec, progress=False)
    scalar = run_spec(spec.with_({"law.scaling": "scalar"}), progress=False)
    plain = run_spec(spec.with_({"law.probe_min": 0.0}), periods=40, progress=False)
    assert _trials_to(full, 1e3) <= 20
    assert scalar.nominal_costs[0] / scalar.learned.cost < 10
    assert _trials_to(plain, 1e3) >= 1.5 * _trials_to(full, 1e3)


def test_a_cost_measured_again_from_another_start_is_not_divergence(tmp_path):
    """Zoo arm 442430276 (2 joints, dry friction): at its floor a restart measures the
    accepted input again from another point of the ball and finds it 15x dearer (5.4e-7
    against 3.7e-8), so 3 nominal costs exceed 10x the best. That is the start, not the law:
    the run goes on (it had stopped as "diverging" at period 100)."""
    history = run_spec(_zoo_file(tmp_path, 442430276), progress=False)
    assert len(history) == 150 and history.stopped is None
    best, rising, fired = np.inf, 0, False
    for r in history.nominal:  # the check without the repeats
        rising = rising + 1 if r.cost > 10.0 * best else 0
        best = min(best, r.cost)
        fired = fired or rising >= 3
    assert fired

"""The examples run as documented."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.slow
def test_manual_loop_keeps_learning_across_sessions(tmp_path):
    out = tmp_path / "by-hand"
    costs = []
    for _ in range(3):
        res = subprocess.run(
            [sys.executable, str(EXAMPLES / "manual_loop.py"), str(out)],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert res.returncode == 0, res.stderr
        costs.append(float(res.stdout.split("cost ")[1].split(",")[0]))
    # nominal periods 1 and 3 of one learning run (period 2 is the probe), in three processes
    assert costs[0] > costs[2]


def test_philc_examples_copies_what_the_guides_run(tmp_path):
    """The examples ship inside the package (a wheel has them) and `philc examples DIR` copies
    them out: every file of the repository's examples/ arrives, and the sweep files' base
    (package:philc/...) still resolves from the copy."""
    from philc.engine.sweep import SweepSpec
    from philc.experiments.examples import copy_examples, examples_directory

    shipped = sorted(
        p.relative_to(examples_directory())
        for p in examples_directory().rglob("*")
        if p.suffix in (".toml", ".py") and "__pycache__" not in p.parts
    )
    assert Path("robots/paper_arm.toml") in shipped and len(shipped) >= 15
    res = subprocess.run(
        [sys.executable, "-m", "philc", "examples", str(tmp_path / "ex")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert sorted(p.relative_to(tmp_path / "ex") for p in (tmp_path / "ex").rglob("*.*")) == shipped
    assert len(SweepSpec.from_toml(tmp_path / "ex" / "robustness_quick.toml").points) == 72
    again = subprocess.run(
        [sys.executable, "-m", "philc", "examples", str(tmp_path / "ex")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert again.returncode == 2 and again.stderr.count("\n") == 1 and "--force" in again.stderr
    assert len(copy_examples(tmp_path / "ex", force=True)) == len(shipped)


def test_a_plant_kind_a_cost_and_a_law_each_in_one_file(tmp_path):
    """examples/plugins.toml uses a plant kind (pendulum_plant.py), a cost term
    (output_rate_cost.py) and a law (momentum_law.py) that are each one file and registered by
    `plugins` alone: `philc run` learns with them (≥ 100x in 40 periods; measured 750x), stores
    them in the run's configuration, and the new cost's gradient is the Riesz representer
    of its value (a central difference, to 1e-7 relative: the term is quadratic, so the
    difference is exact up to rounding)."""
    import importlib.util
    import json

    import numpy as np

    import philc
    from philc.config import COSTS

    out = tmp_path / "plugins"
    res = subprocess.run(
        [sys.executable, "-m", "philc", "run", str(EXAMPLES / "plugins.toml"), "--out", str(out),
         "--no-figures"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    config = json.loads((out / "run.json").read_text())["config"]
    assert config["plant"]["model"] == "pendulum" and config["law"]["kind"] == "momentum"
    assert "output_rate" in config["cost"]
    periods = json.loads((out / "summary.json").read_text())["periods"]
    nominal = [p["cost"] for p in periods if p["kind"] == "nominal"]
    assert len(periods) == 40 and nominal[-1] < nominal[0] / 100

    spec = importlib.util.spec_from_file_location(
        "output_rate_demo", EXAMPLES / "output_rate_cost.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    try:
        grid = philc.TimeGrid(1.0, 0.01)
        term = module.OutputRate(grid, 0.3)
        rng = np.random.default_rng(0)
        u, y, v = (rng.standard_normal((grid.n_nodes, 2)) for _ in range(3))
        h = 1e-4
        fd = (term.value(grid, u, y + h * v) - term.value(grid, u, y - h * v)) / (2 * h)
        assert philc.signals.inner(grid, term.grad_y(grid, u, y), v) == pytest.approx(fd, rel=1e-7)
        assert term.value(grid, u, y) == pytest.approx(
            0.5 * philc.signals.inner(grid, y, term.hess_y(y)), rel=1e-12
        )
    finally:
        COSTS.unregister("output_rate")

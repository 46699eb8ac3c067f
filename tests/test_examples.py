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

"""The examples run as documented."""

import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_manual_loop_keeps_learning_across_sessions(tmp_path):
    out = tmp_path / "by-hand"
    costs = []
    for _ in range(5):
        res = subprocess.run(
            [sys.executable, str(EXAMPLES / "manual_loop.py"), str(out)],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert res.returncode == 0, res.stderr
        costs.append(float(res.stdout.split("cost ")[1].split(",")[0]))
    # nominal periods 1, 3, 5 of one learning run, across five processes
    assert costs[0] > costs[2] > costs[4]

import json

import numpy as np
import pytest

import philc
from philc.config import RunSpec
from philc.errors import InvalidArgumentError
from philc.experiments import tracking_problem
from philc.experiments.compare import apply_mismatch, compare, default_laws, parse_mismatch
from philc.laws import PTypeLaw

COARSE = """name = "tracking"
[grid]
dt = 0.01
[cost.tracking]
reference = "continuous"
[scheduler]
periods = 6
"""


def _coarse_tracking():
    return RunSpec.from_dict(
        {
            "name": "tracking",
            "grid": {"dt": 0.01},
            "cost": {"tracking": {"reference": "continuous"}},
            "scheduler": {"periods": 6},
        }
    )


def test_compare_writes_table_plot_and_json(tmp_path):
    data = compare(_coarse_tracking(), periods=6, mismatch="default", out=tmp_path)
    for name in ("compare.json", "compare.md", "compare.png", "compare.pdf"):
        assert (tmp_path / name).stat().st_size > 0
    js = json.loads((tmp_path / "compare.json").read_text())
    assert js["optimum"] == data["optimum"] and js["optimum"] < 1e-6
    assert js["mismatch"] == {"b1": 1.2, "b2": 0.8, "b3": 1.2, "friction": 2.0, "KD": 0.75}
    names = [law["name"] for law in js["laws"]]
    assert names == [spec.name for spec in default_laws("tracking")]
    for law in js["laws"]:
        assert len(law["costs"]) == 6 and law["trials_per_update"] in (1, 2, 3)
    paper = js["laws"][0]
    assert paper["kinds"] == ["nominal", "probe"] * 3
    assert "| law | trials/update |" in (tmp_path / "compare.md").read_text()


def test_mismatch_spec_is_checked():
    assert parse_mismatch("b1*1.1,KD*2") == {"b1": 1.1, "KD": 2.0}
    with pytest.raises(InvalidArgumentError, match="NAME\\*FACTOR"):
        parse_mismatch("mass")
    with pytest.raises(InvalidArgumentError, match="'mass' is not a numeric key of"):
        apply_mismatch(_coarse_tracking(), parse_mismatch("mass*2"))
    spec = apply_mismatch(_coarse_tracking(), {"b1": 1.5, "KD": 2.0, "friction": 3.0})
    assert spec.plant["b1"] == 2.292 * 1.5 and spec.feedback["KD"] == [24.0, 7.0]
    assert spec.plant["friction"] == [1.5, 1.5]
    with pytest.raises(InvalidArgumentError, match="must be positive"):
        parse_mismatch("b1*-1")


def test_paper_law_beats_ptype_by_100x_on_tracking():
    """200 periods each on the paper's tracking problem (repetitive scheme, b = 0.05)."""
    p = tracking_problem()
    paper = p.run(200).final_cost
    h = philc.run_repetitive(p.plant(), PTypeLaw(p.cost, p.grid, 2.0), p.cost, 200, p.b)
    best_ptype = float(np.min(h.nominal_costs))
    assert paper * 100 <= best_ptype, (paper, best_ptype)  # measured 3.06e-5 against 0.030


def test_compare_cli_runs(tmp_path, monkeypatch):
    """The CLI end to end, on the coarse grid and with one law to keep it short."""
    from philc.cli import main
    from philc.experiments import compare as cmp

    only_ptype = [s for s in cmp.default_laws("tracking") if s.name.startswith("P-type (")]
    monkeypatch.setattr(cmp, "default_laws", lambda problem: only_ptype)
    cfg = tmp_path / "coarse.toml"
    cfg.write_text(COARSE)
    assert main(["compare", "--config", str(cfg), "--periods", "3", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "compare.json").read_text())
    assert [law["name"] for law in data["laws"]] == ["P-type (gamma 2)"]
    assert len(data["laws"][0]["costs"]) == 3


def test_compare_rest_to_rest_records_kinds_and_waits(tmp_path):
    cfg = RunSpec.from_dict(
        {
            "name": "rest-to-rest",
            "grid": {"dt": 0.01},
            "cost": {"tracking": {"reference": "rest-to-rest"}},
            "scheduler": {"periods": 8},
        }
    )
    lbfgs = [s for s in default_laws("rest-to-rest") if s.name == "L-BFGS + tail"]
    data = compare(cfg, periods=8, out=tmp_path, laws=lbfgs)
    row = data["laws"][0]
    assert row["tail"] and len(row["kinds"]) == len(row["delta_t"]) == 8
    assert set(row["kinds"]) <= {"nominal", "probe", "rejected"}
    assert len(row["costs_with_tail"]) == 8 and row["costs"][0] <= row["costs_with_tail"][0]
    assert "Δt ≤ 0.05 s from period" in (tmp_path / "compare.md").read_text()


def test_theorem3_study_writes_its_table(tmp_path):
    from philc.experiments.theorem3 import theorem3_study

    data = theorem3_study(b_values=(0.1,), periods=4, out=tmp_path)
    assert [r["b"] for r in data["rows"]] == [0.1]
    for name in ("theorem3.json", "theorem3.md", "theorem3.png"):
        assert (tmp_path / name).stat().st_size > 0

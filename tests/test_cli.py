"""End-to-end tests of the `philc` command on short runs with a coarse grid."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from philc.cli import main
from philc.config import ConfigError, RunSpec
from philc.engine.runner import run_config
from philc.experiments.reproduce import paper_config_path
from philc.store import RunStore, open_run

load = RunSpec.from_toml

COARSE = """
name = "{name}"
[grid]
L = 4.0
dt = 0.01
[cost.tracking]
reference = "rest-to-rest"
[law]
gain = 120.0
[scheduler]
b = 0.05
periods = {periods}
"""


def _config(tmp_path: Path, name="short", periods=6) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(COARSE.format(name=name, periods=periods))
    return path


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "philc.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_run_writes_every_file_and_summary_matches_records(tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(_config(tmp_path)), "--out", str(out)]) == 0
    for name in ("config.toml", "run.json", "summary.json", "final_input.nc", "report.md"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    ds = open_run(out)
    assert (
        [p["index"] for p in summary["periods"]] == list(range(1, 7)) == ds["index"].values.tolist()
    )
    np.testing.assert_array_equal([p["cost"] for p in summary["periods"]], ds["cost"].values)
    np.testing.assert_array_equal([p["delta_t"] for p in summary["periods"]], ds["delta_t"].values)
    np.testing.assert_array_equal([p["t0"] for p in summary["periods"]], ds["t0"].values)
    assert [p["kind"] for p in summary["periods"]] == ["nominal", "probe"] * 3
    nominal = [p["cost"] for p in summary["periods"] if p["kind"] == "nominal"]
    assert summary["final_cost"] == nominal[-1]
    assert summary["monotone"] == bool(np.all(np.diff(nominal) <= 0))
    assert (
        summary["parameters"]["grid"]["dt"] == 0.01 and summary["parameters"]["law"]["eps"] == 1.0
    )
    figs = out / "figures"
    for stem in (
        "fig04_reference",
        "fig05_periods_1_8",
        "fig06_period_vs_reference",
        "fig07_cost",
        "fig08_delta_t",
        "end_state",
        "learned_input",
    ):
        for ext in ("png", "pdf"):
            assert (figs / f"{stem}.{ext}").stat().st_size > 1000, stem
    for gif in ("arm_first_nominal.gif", "arm_last_nominal.gif"):
        assert (figs / gif).stat().st_size > 1000
    with xr.open_dataset(out / "final_input.nc", engine="scipy") as fin:
        assert fin["u"].shape == (401, 2)
    report = (out / "report.md").read_text()
    assert "| 1 |" in report and "Δt(i)" in report and "rest-to-rest" in report
    backend = json.loads((out / "run.json").read_text())["trials"]
    assert backend in ("C", "XLA: no C compiler found ($CC, cc or gcc)")
    assert f"trials computed as {backend}." in report


@pytest.mark.slow
def test_reproduce_all_in_parallel_equals_the_sequential_runs(tmp_path, capsys):
    import json

    # in parallel the learning, figures, GIFs and report of each problem are separate tasks
    for workers, out, draw in (
        ("1", tmp_path / "seq", ["--no-figures"]),
        ("2", tmp_path / "par", []),
    ):
        args = ["reproduce", "all", "--out", str(out), "--periods", "3", *draw]
        assert main([*args, "--workers", workers]) == 0
    text = capsys.readouterr().out
    assert text.count("wall time [s]") == 2 and "learning" in text
    for name in ("tracking", "optimal", "rest-to-rest"):
        seq = json.loads((tmp_path / "seq" / name / "summary.json").read_text())
        par = json.loads((tmp_path / "par" / name / "summary.json").read_text())
        assert seq["periods"] == par["periods"] and len(seq["periods"]) == 3
        assert seq["final_cost"] == par["final_cost"]
        figures = tmp_path / "par" / name / "figures"
        pngs = sorted(p.stem for p in figures.glob("*.png"))
        assert len(pngs) >= 7 and pngs == sorted(p.stem for p in figures.glob("*.pdf"))
        gifs = sorted(p.name for p in figures.glob("*.gif"))
        assert gifs == ["arm_first_nominal.gif", "arm_last_nominal.gif"]
        # the report, written after both drawing tasks, shows every figure and GIF
        report = (tmp_path / "par" / name / "report.md").read_text()
        assert all(f"figures/{f}.png" in report for f in pngs)
        assert all(f"figures/{g}" in report for g in gifs)


def test_reproduce_optimal_draws_its_figures(tmp_path, capsys):
    assert (
        main(["reproduce", "optimal", "--out", str(tmp_path), "--periods", "4", "--no-gifs"]) == 0
    )
    # it ends with the newcomer's table: first and learned cost, from summary.json, beside
    # the paper's figures
    import json

    summary = json.loads((tmp_path / "optimal" / "summary.json").read_text())
    first, learned = summary["periods"][0]["cost"], summary["final_cost"]
    printed = capsys.readouterr().out.splitlines()
    head = next(i for i, t in enumerate(printed) if t.startswith("problem "))
    assert "first cost" in printed[head] and "learned cost" in printed[head]
    row = printed[head + 1].split()
    assert row[:4] == ["optimal", "4", f"{first:.3g}", f"{learned:.3g}"], row
    assert f"{first / learned:.2g}" == row[4] and "Fig. 10, 11" in printed[head + 1]
    figs = tmp_path / "optimal" / "figures"
    for stem in (
        "fig09_joint1",
        "fig09_joint2",
        "fig10_cost",
        "fig11_delta_t",
        "via_points",
        "learned_input",
    ):
        assert (figs / f"{stem}.png").stat().st_size > 1000
    report = (tmp_path / "optimal" / "report.md").read_text()
    assert "Via-point error" in report and "max |y − 𝓡(y)|" in report


def test_existing_run_is_not_overwritten_without_force(tmp_path, capsys):
    cfg = _config(tmp_path)
    out = tmp_path / "run"
    assert main(["run", str(cfg), "--out", str(out), "--no-figures"]) == 0
    before = (out / "summary.json").read_text()
    assert main(["run", str(cfg), "--out", str(out), "--no-figures"]) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "summary.json").read_text() == before
    assert (
        main(["run", str(cfg), "--out", str(out), "--no-figures", "--force", "--periods", "2"]) == 0
    )
    assert len(json.loads((out / "summary.json").read_text())["periods"]) == 2


def _start_run(cfg: Path, out: Path, until_trials: int, stderr: int) -> subprocess.Popen:
    """A real `philc run` in the background, returned once ``until_trials`` trials are on disk."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "philc.cli", "run", str(cfg), "--out", str(out), "--no-figures"],
        stdout=subprocess.DEVNULL,
        stderr=stderr,
        text=True,
    )
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "trials").glob("*.nc"))) < until_trials:
        time.sleep(0.05)
    return proc


@pytest.mark.slow
def test_kill_and_resume_is_bit_identical(tmp_path):
    """SIGKILL a real `philc run` mid-way; `philc resume` ends with the uninterrupted history."""
    cfg = _config(tmp_path, "long", periods=100)  # 80 periods (>= 0.4 s) after the kill's cue
    out = tmp_path / "killed"
    proc = _start_run(cfg, out, until_trials=20, stderr=subprocess.DEVNULL)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = RunStore(out).trial_files()
    assert 20 <= len(kept) < 100, "the kill must land mid-run"
    partial = open_run(out)  # every finished trial is readable
    assert partial.sizes["trial"] == len(kept)
    assert json.loads((out / "run.json").read_text())["status"] == "running"

    res = _cli("resume", str(out), "--no-figures")
    assert res.returncode == 0, res.stderr
    ref = tmp_path / "reference"
    run_config(load(cfg), ref, progress=False)
    a, b = open_run(out), open_run(ref)
    assert a.sizes["trial"] == b.sizes["trial"] == 100
    for var in ("u", "y", "cost", "delta_t", "t0", "x_after", "x_start", "x_end"):
        np.testing.assert_array_equal(a[var].values, b[var].values, err_msg=var)
    assert (a["kind"].values == b["kind"].values).all()
    assert json.loads((out / "run.json").read_text())["status"] == "complete"


def test_malformed_toml_names_the_file_and_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid]\nL = 4.0\ndt = = 0.01\n")
    assert main(["run", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "not valid TOML" in err and "line 3" in err


def test_unknown_key_and_bad_value_name_key_file_and_line(tmp_path, capsys):
    path = tmp_path / "typo.toml"
    path.write_text('[cost.tracking]\nreference = "continuous"\n[law]\ngian = 3.0\n')
    with pytest.raises(ConfigError, match=r"typo.toml: \[law\] gian \(line 4\): unknown key"):
        load(path)
    path.write_text("[cost.tracking]\n[scheduler]\nperiods = 10\nb = -0.1\n")
    with pytest.raises(
        ConfigError, match=r"\[scheduler\] b \(line 4\): must be positive; got -0.1"
    ):
        load(path)
    path.write_text('[cost.tracking]\nreference = "sine"\n')
    with pytest.raises(
        ConfigError, match=r"\[cost.tracking\] reference \(line 2\): must be one of"
    ):
        load(path)
    path.write_text("[grid]\ndt = 0.003\n[cost.tracking]\n")
    with pytest.raises(ConfigError, match=r"\[grid\] dt \(line 2\): must divide L"):
        load(path)
    path.write_text("[cost.speed]\nweight = 1.0\n")
    with pytest.raises(ConfigError, match=r"\[cost.speed\] \(line 1\): unknown cost term"):
        load(path)
    assert main(["run", str(tmp_path / "missing.toml")]) == 2
    assert "no such configuration file" in capsys.readouterr().err


def test_shipped_configs_are_the_documented_defaults():
    t = load(paper_config_path("tracking"))
    assert t.law["gain"] == 120.0 and t.law["eps"] == 1.0 and t.scheduler["b"] == 0.05
    o = load(paper_config_path("optimal"))
    assert (
        o.term("via_points")["weight"] == 100.0 and o.law["eps"] == 0.1 and o.scheduler["b"] == 0.02
    )
    assert load(paper_config_path("rest-to-rest")).term("tracking")["reference"] == "rest-to-rest"


def test_help_on_every_command():
    for cmd in (
        [],
        ["reproduce"],
        ["run"],
        ["resume"],
        ["plot"],
        ["status"],
        ["compare"],
        ["theorem3"],
    ):
        res = _cli(*cmd, "--help")
        assert res.returncode == 0 and "usage: philc" in res.stdout


def test_sigterm_stops_a_run_like_ctrl_c(tmp_path):
    """What systemd, Docker, Kubernetes and SLURM send: one line, status 'interrupted', exit 130."""
    cfg = _config(tmp_path, "term", periods=300)
    out = tmp_path / "term"
    proc = _start_run(cfg, out, until_trials=5, stderr=subprocess.PIPE)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1].startswith("philc: interrupted by SIGTERM;")
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "interrupted" and meta["completed_periods"] < 300


def test_a_byte_order_mark_is_accepted_and_warnings_are_one_line(tmp_path):
    cfg = tmp_path / "bom.toml"
    text = COARSE.format(name="bom", periods=3) + "[noise]\nstd = 0.8\n"
    cfg.write_bytes(b"\xef\xbb\xbf" + text.encode())
    res = _cli("run", str(cfg), "--out", str(tmp_path / "bom"), "--no-figures")
    assert res.returncode == 0, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if "warning" in ln.lower()]
    assert lines and all(ln.startswith("philc: warning: ") for ln in lines), res.stderr
    assert "PhilcWarning" not in res.stderr and "floor" in res.stderr


def test_the_cli_reference_is_current():
    from philc.cli import cli_reference

    shipped = (Path(__file__).parents[1] / "docs" / "cli.md").read_text()
    assert shipped == cli_reference() + "\n", (
        'regenerate: python -c "from philc.cli import cli_reference; print(cli_reference())" '
        "> docs/cli.md"
    )


def test_the_examples_of_the_store_lock_and_the_results_table_run():
    """Their docstrings' examples (neither name is in the API reference, whose examples
    test_api_examples.py runs)."""
    import doctest

    import philc.report
    import philc.store.lock

    for module in (philc.report, philc.store.lock):
        result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
        assert result.attempted >= 2 and result.failed == 0, (module.__name__, result)

"""Sweeps on a real Dask cluster: same numbers as one-by-one runs, durable across SIGKILL,
an external scheduler, and bad sweep files refused up front."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")
import xarray as xr  # noqa: E402

from philc.cli import main  # noqa: E402
from philc.config import ConfigError  # noqa: E402
from philc.engine.runner import run_spec  # noqa: E402
from philc.engine.sweep import SweepSpec  # noqa: E402
from philc.engine.sweep_run import run_sweep  # noqa: E402
from philc.store import RunStore  # noqa: E402

PLUGIN = Path(__file__).resolve().parent / "plugins" / "slow_plant.py"
BASE = f"""
name = "base"
plugins = ["{PLUGIN}"]
[grid]
dt = 0.01
[cost.tracking]
reference = "rest-to-rest"
[law]
gain = 120.0
[scheduler]
periods = 6
"""
SWEEP = """
[sweep]
base = "base.toml"
combine = "cross"
[sweep.set]
"scheduler.periods" = 6
[sweep.axes]
"law.gain" = [60.0, 120.0]
"scheduler.b" = [0.05, 0.1]
"""


def _files(tmp_path: Path, sweep: str = SWEEP) -> Path:
    (tmp_path / "base.toml").write_text(BASE)
    path = tmp_path / "sweep.toml"
    path.write_text(sweep)
    return path


def _cli(*args: str, delay: float = 0.0, wait: bool = True, gate: Path | None = None, **kw):  # noqa: ANN003, ANN202
    env = {**os.environ, "PHILC_TEST_DELAY": str(delay), "PHILC_TEST_GATE": str(gate or "")}
    cmd = [sys.executable, "-m", "philc.cli", *args]
    if wait:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    return subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
        start_new_session=True,
        **kw,
    )


def _slow_sweep(path: Path, out: Path, gate: Path | None = None) -> subprocess.Popen:
    """`philc sweep` on one local worker in the background, 0.25 s per simulated period (a
    point takes 1.5 s: time to land a kill inside one; each worker process costs seconds of
    imports, and one is enough for what these tests kill). With ``gate``, no period starts
    before that file exists (tests/plugins/slow_plant.py)."""
    args = ("sweep", str(path), "--out", str(out), "--workers", "1", "--no-figures")
    return _cli(*args, delay=0.25, wait=False, gate=gate)


def _one_by_one(sweep: SweepSpec) -> np.ndarray:
    return np.array([run_spec(p.spec, progress=False).final_cost for p in sweep.points])


def test_a_2x2_sweep_on_a_local_cluster_equals_the_runs_one_by_one(tmp_path):
    sweep = SweepSpec.from_toml(_files(tmp_path))
    result = run_sweep(sweep, tmp_path / "out", workers=2, progress=False)
    ds = xr.open_dataset(result.path)
    assert ds["final_cost"].dims == ("law.gain", "scheduler.b")
    assert ds["law.gain"].values.tolist() == [60.0, 120.0]
    np.testing.assert_array_equal(ds["final_cost"].values.ravel(), _one_by_one(sweep))
    assert (ds["error"].values == "").all() and (ds["periods"].values == 6).all()
    # every point is a normal run directory
    for p in sweep.points:
        store = RunStore(tmp_path / "out" / "points" / p.key)
        assert store.read_meta()["status"] == "complete"


@pytest.mark.slow
def test_a_sweep_whose_client_is_killed_finishes_on_rerun_without_redoing_points(tmp_path):
    """Killed mid-sweep: a second sweep into the directory meanwhile is refused (the sweep's
    lock), and the rerun after the kill takes the dead client's lock over and finishes."""
    path = _files(tmp_path)
    out = tmp_path / "out"
    gate = tmp_path / "gate"
    proc = _slow_sweep(path, out, gate)
    deadline = time.time() + 300
    while not (out / "sweep.lock").exists() and time.time() < deadline:
        time.sleep(0.02)
    # one writer per sweep directory: a second sweep into it, started while the first holds its
    # lock (held at the gate: no period of the first runs until the second has been refused),
    # is refused naming the first
    second = _cli("sweep", str(path), "--out", str(out), "--workers", "1", "--no-figures")
    gate.touch()
    assert second.returncode == 2 and f"being written by process {proc.pid}" in second.stderr
    done: list[Path] = []
    while time.time() < deadline:
        done = [
            p
            for p in out.glob("points/*/run.json")
            if json.loads(p.read_text()).get("status") == "complete"
        ]
        if done:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the client and its local cluster
    proc.wait()
    assert done and len(done) < 4, "the kill must land between the first and the last point"
    finished = {p.parent.name: p.parent.joinpath("trials").stat().st_mtime_ns for p in done}
    trials_before = {k: len(list((out / "points" / k / "trials").glob("*.nc"))) for k in finished}
    res = _cli("sweep", str(path), "--out", str(out), "--workers", "1", "--no-figures")
    assert res.returncode == 0, res.stderr
    ds = xr.open_dataset(out / "results.nc")
    sweep = SweepSpec.from_toml(path)
    np.testing.assert_array_equal(ds["final_cost"].values.ravel(), _one_by_one(sweep))
    for key, mtime in finished.items():  # complete points were read, not computed again
        trials = out / "points" / key / "trials"
        assert trials.stat().st_mtime_ns == mtime
        assert len(list(trials.glob("*.nc"))) == trials_before[key]


@pytest.mark.slow
def test_a_sweep_whose_worker_is_killed_finishes_and_keeps_the_finished_trials(tmp_path):
    psutil = pytest.importorskip("psutil")
    path = _files(tmp_path)
    out = tmp_path / "out"
    proc = _slow_sweep(path, out)
    try:
        deadline = time.time() + 300
        started: list[Path] = []
        while time.time() < deadline and not started:
            started = [
                t.parent
                for t in out.glob("points/*/trials")
                if len(list(t.glob("*.nc"))) >= 2
                and json.loads((t.parent / "run.json").read_text()).get("status") != "complete"
            ]
            time.sleep(0.05)
        assert started, "no point reached its second period"
        # the worker processes are the nannies' children; kill them all mid-point
        kids = psutil.Process(proc.pid).children(recursive=True)
        workers = [k for k in kids if "spawn_main" in " ".join(k.cmdline())]
        assert workers, [k.cmdline() for k in kids]
        before = {
            f: f.stat().st_mtime_ns for point in started for f in (point / "trials").glob("*.nc")
        }
        for w in workers:
            w.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=600) == 0  # the nannies restart them and the tasks run again
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    ds = xr.open_dataset(out / "results.nc")
    sweep = SweepSpec.from_toml(path)
    np.testing.assert_array_equal(ds["final_cost"].values.ravel(), _one_by_one(sweep))
    assert (ds["error"].values == "").all()
    for f, mtime in before.items():  # trials finished before the kill were kept, not redone
        assert f.stat().st_mtime_ns == mtime


@pytest.mark.slow
def test_a_sweep_on_an_external_scheduler_and_worker(tmp_path):
    path = _files(tmp_path)
    bindir = Path(sys.executable).parent
    info = tmp_path / "scheduler.json"
    env = {**os.environ}
    sched = subprocess.Popen(
        [
            str(bindir / "dask"),
            "scheduler",
            "--scheduler-file",
            str(info),
            "--port",
            "0",
            "--no-dashboard",
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    worker = None
    try:
        deadline = time.time() + 60
        while not info.is_file() and time.time() < deadline:
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        worker = subprocess.Popen(
            [
                str(bindir / "dask"),
                "worker",
                address,
                "--nworkers",
                "1",
                "--nthreads",
                "1",
                "--no-dashboard",
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        res = _cli(
            "sweep",
            str(path),
            "--out",
            str(tmp_path / "out"),
            "--scheduler",
            address,
            "--no-figures",
        )
        assert res.returncode == 0, res.stderr
        ds = xr.open_dataset(tmp_path / "out" / "results.nc")
        np.testing.assert_array_equal(
            ds["final_cost"].values.ravel(), _one_by_one(SweepSpec.from_toml(path))
        )
    finally:
        for p in (worker, sched):
            if p is not None:
                p.kill()
                p.wait()


@pytest.mark.parametrize(
    "axes, message",
    [
        ('"law.gian" = [1.0]', "point 0.*law.gian"),
        ('"law.gain" = []', "non-empty list"),
        ('"law.gain" = [60.0, -1.0]', "point 1.*law.gain = -1.0.*gain"),
        ('"scheduler.b" = [0.05, "x"]', "point 1"),
    ],
)
def test_bad_sweep_files_are_refused_before_any_work(tmp_path, axes, message, capsys):
    path = _files(tmp_path, SWEEP.split("[sweep.axes]")[0] + "[sweep.axes]\n" + axes + "\n")
    with pytest.raises(ConfigError, match=message):
        SweepSpec.from_toml(path)
    args = ("sweep", str(path), "--out", str(tmp_path / "out"))
    if "gian" in axes:  # the console script once; main() in this process for the others
        res = _cli(*args)
        returncode, stderr = res.returncode, res.stderr
    else:
        returncode, stderr = main(list(args)), capsys.readouterr().err
    assert returncode == 2 and stderr.startswith("philc: error:")
    assert len(stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_an_unreachable_scheduler_is_one_clear_paragraph(tmp_path):
    path = _files(tmp_path)
    res = _cli(
        "sweep", str(path), "--out", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:9"
    )
    assert res.returncode == 2, res.stderr
    assert "cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_random_plants_are_common_across_the_other_axes(tmp_path):
    sweep_text = (
        SWEEP.split("[sweep.axes]")[0]
        + '[sweep.axes]\n"law.gain" = [60.0, 120.0]\nmismatch = [0.0, 0.2]\n'
        + '[sweep.random]\nn = 3\nseed = 4\n[sweep.random.factors]\n"plant.b1" = 1.0\n"plant.friction" = 0.5\n'
    )
    sweep = SweepSpec.from_toml(_files(tmp_path, sweep_text))
    assert sweep.shape == (2, 2, 3) and len(sweep.points) == 12
    b1 = np.array([p.spec.plant["b1"] for p in sweep.points]).reshape(sweep.shape)
    np.testing.assert_array_equal(b1[0], b1[1])  # the same plants for both gains
    assert np.all(b1[:, 0] == 2.292)  # mismatch 0: the nominal plant
    assert np.all(np.abs(b1[:, 1] / 2.292 - 1) <= 0.2) and len(set(b1[0, 1])) == 3


@pytest.fixture(scope="module")
def shared_cluster():
    """One LocalCluster for the tests that only need somewhere to run (each cluster costs
    seconds of start-up: spawned workers importing JAX); its scheduler's address."""
    from philc.engine.cluster import dask_client

    with dask_client(None, 2) as client:
        yield client.scheduler.address


def test_identical_points_run_once_and_link_to_their_twin(tmp_path, shared_cluster):
    sweep_text = (
        SWEEP.split("[sweep.axes]")[0].replace('"scheduler.periods" = 6', '"scheduler.periods" = 3')
        + "[sweep.axes]\nmismatch = [0.0, 0.3]\n"
        + '[sweep.random]\nn = 2\nseed = 4\n[sweep.random.factors]\n"plant.b1" = 1.0\n'
    )
    sweep = SweepSpec.from_toml(_files(tmp_path, sweep_text))
    keys = [p.key for p in sweep.points]
    ran: list[str] = []
    out = tmp_path / "out"
    result = run_sweep(
        sweep, out, address=shared_cluster, progress=False, on_point=lambda k, m, e: ran.append(k)
    )
    # mismatch 0: both samples are the nominal plant, run once; mismatch 0.3: two plants
    assert sorted(ran) == sorted([keys[0], keys[2], keys[3]])
    link = out / "points" / keys[1]
    assert link.is_symlink() and link.resolve() == (out / "points" / keys[0]).resolve()
    final = result.dataset["final_cost"].values
    assert final[0, 0] == final[0, 1] and final[1, 0] != final[1, 1]
    assert np.isfinite(final).all()
    # a rerun reads the three runs and keeps the link
    ran.clear()
    again = run_sweep(
        sweep, out, address=shared_cluster, progress=False, on_point=lambda k, m, e: ran.append(k)
    )
    assert len(ran) == 3 and link.is_symlink()
    np.testing.assert_array_equal(again.dataset["final_cost"].values, final)


def test_points_batched_per_task_equal_the_runs_one_by_one_and_keep_finished_ones(
    tmp_path, shared_cluster
):
    """`batch = 3`: the four points run as two tasks (three runs and one), with the numbers of
    the runs one by one; a point already complete in its directory is read, not run again."""
    sweep = SweepSpec.from_toml(
        _files(tmp_path, SWEEP.replace('combine = "cross"', 'combine = "cross"\nbatch = 3'))
    )
    assert sweep.batch == 3
    out = tmp_path / "out"
    done = sweep.points[1]
    run_spec(done.spec, out / "points" / done.key, progress=False)
    trials = out / "points" / done.key / "trials"
    before = trials.stat().st_mtime_ns, sorted(f.name for f in trials.iterdir())
    result = run_sweep(sweep, out, address=shared_cluster, progress=False)
    np.testing.assert_array_equal(result.dataset["final_cost"].values.ravel(), _one_by_one(sweep))
    assert (trials.stat().st_mtime_ns, sorted(f.name for f in trials.iterdir())) == before


def test_the_figures_drawn_on_the_workers_are_those_drawn_here(tmp_path, shared_cluster):
    """`run_sweep(figures=)` draws each figure on a worker while the dataset is written: the
    PNG files are byte for byte what `sweep_figures` draws in this process (Agg is
    deterministic; the PDF files carry their creation time, so only their form is checked)."""
    from philc.engine.figures import sweep_figures
    from philc.plotting.sweep import figure_stems, render_figure

    sweep_text = (
        SWEEP.split("[sweep.axes]")[0].replace('"scheduler.periods" = 6', '"scheduler.periods" = 3')
        + '[sweep.axes]\n"law.gain" = [60.0, 120.0]\nmismatch = [0.0, 0.3]\n'
        + '[sweep.random]\nn = 2\nseed = 4\n[sweep.random.factors]\n"plant.b1" = 1.0\n'
    )
    sweep = SweepSpec.from_toml(_files(tmp_path, sweep_text))
    figs = tmp_path / "out" / "figures"
    result = run_sweep(
        sweep, tmp_path / "out", address=shared_cluster, progress=False, figures=figs
    )
    stems = figure_stems(result.dataset)
    assert stems == ["sweep_final_cost", "sweep_delta_t_final", "robustness"]
    assert sorted(p.name for p in figs.iterdir()) == sorted(
        f"{s}.{e}" for s in stems for e in ("png", "pdf")
    )
    here = sweep_figures(result.dataset, tmp_path / "here")
    assert len(here) == 6
    for stem in stems:
        assert (figs / f"{stem}.png").read_bytes() == (
            tmp_path / "here" / f"{stem}.png"
        ).read_bytes()
        assert (figs / f"{stem}.pdf").read_bytes().startswith(b"%PDF-")
    with pytest.raises(ValueError, match="stem: expected one of"):
        render_figure(result.dataset, "sweep_nothing")


def test_compare_and_theorem3_in_parallel_give_the_sequential_results(tmp_path, shared_cluster):
    from philc.config import RunSpec
    from philc.experiments.compare import LawEntry, compare
    from philc.experiments.theorem3 import theorem3_study

    base = RunSpec.from_toml(_files(tmp_path).parent / "base.toml")
    laws = [
        LawEntry("paper", {"kind": "variational-symmetry", "gain": 120.0}),
        LawEntry("L-BFGS + tail", {"kind": "lbfgs"}, {"T": 1.0, "w": 1.0}),
        LawEntry("P-type", {"kind": "ptype", "gain": 1.0}),
    ]
    seq = compare(base, periods=4, laws=laws)
    par = compare(base, periods=4, laws=laws, address=shared_cluster)
    for a, b in zip(seq.data["laws"], par.data["laws"], strict=True):
        assert a["name"] == b["name"] and a["costs"] == b["costs"] and a["delta_t"] == b["delta_t"]
    assert seq.data["optimum"] == par.data["optimum"]
    t_seq = theorem3_study((0.1, 0.05), periods=4, config=base)
    t_par = theorem3_study((0.1, 0.05), periods=4, config=base, address=shared_cluster)
    assert t_seq.data == t_par.data


def test_a_point_damaged_by_a_crash_before_its_end_sync_runs_again(tmp_path):
    """``[sweep] sync = "end"`` (the default): a point's periods are renamed into place
    without fsync and the point is flushed when it ends. A point a power cut caught mid-run
    may hold a damaged trial before its last; the sweep sets it aside (``damaged/``) and runs
    it again, giving the undamaged run's numbers; a damaged run of ``sync = "period"`` is an
    error, as before."""
    from philc.engine.sweep_run import _run_points_here

    sweep = SweepSpec.from_toml(_files(tmp_path))
    assert sweep.sync == "end"
    p = sweep.points[0]
    folder = tmp_path / "out" / "points" / p.key
    folder.parent.mkdir(parents=True)
    job = (p.key, p.spec.to_dict(), p.spec.base_dir, str(folder), "end")
    first = _run_points_here([job])[0]
    assert first[2] is None and RunStore(folder).read_meta()["sync"] == "end"
    victim = folder / "trials" / "00002.nc"
    victim.write_bytes(victim.read_bytes()[:100])  # torn: written, never synced
    again = _run_points_here([job])[0]
    assert again[2] is None and again[1]["final_cost"] == first[1]["final_cost"]
    assert (tmp_path / "out" / "damaged" / f"{p.key}.1" / "trials" / "00002.nc").is_file()
    meta = RunStore(folder).read_meta()
    meta["sync"] = "period"
    RunStore(folder).write_meta(meta)
    victim.write_bytes(victim.read_bytes()[:100])
    key, metrics, error = _run_points_here([(*job[:4], "period")])[0]
    assert error is not None and "CorruptRunError" in error and "period 2 of 6" in error
    with pytest.raises(ConfigError, match=r'\[sweep\] sync: must be "end"'):
        SweepSpec.from_toml(
            _files(tmp_path, SWEEP.replace("[sweep.set]", 'sync = "x"\n[sweep.set]'))
        )

"""`philc watch`: the feeds read a directory being written without touching it, the server is
read-only and says errors in one line, and the pages update live in a real browser (Debian's
headless chromium driven by Selenium)."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

pytest.importorskip("bokeh")

from philc.config import RunSpec  # noqa: E402
from philc.engine.runner import run_spec  # noqa: E402
from philc.schedulers import History  # noqa: E402
from philc.store import RunStore  # noqa: E402
from philc.watch import NotWatchableError, RunFeed, SweepFeed, open_feed  # noqa: E402
from philc.watch.server import WatchServer, free_port  # noqa: E402

PLUGIN = Path(__file__).resolve().parent / "plugins" / "slow_plant.py"
BASE = f"""
name = "watched"
plugins = ["{PLUGIN}"]
[grid]
dt = 0.01
[cost.tracking]
reference = "rest-to-rest"
[law]
kind = "lbfgs"
[noise]
std = 1e-3
seed = 1
[scheduler]
periods = 20
"""
SWEEP = """
[sweep]
base = "base.toml"
[sweep.set]
"scheduler.periods" = 4
[sweep.axes]
"noise.seed" = [1, 2, 3]
"""
SHOTS = (
    Path(os.environ.get("PHILC_SCREENSHOTS", "")) if os.environ.get("PHILC_SCREENSHOTS") else None
)


def _snapshot(path: Path) -> dict:
    """Every file under ``path`` with its size and modification time."""
    return {
        str(p): (p.stat().st_size, p.stat().st_mtime_ns)
        for p in sorted(path.rglob("*"))
        if p.is_file() or p.is_symlink()
    }


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("watch")
    (tmp / "base.toml").write_text(BASE)
    spec = RunSpec.from_toml(tmp / "base.toml").with_({"scheduler.periods": 12})
    run_spec(spec, tmp / "run", progress=False)
    return tmp / "run"


def test_feed_reads_new_periods_only_and_skips_a_file_not_yet_readable(finished_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(finished_run, run)
    trials = sorted((run / "trials").glob("*.nc"))
    held = {p.name: p.read_bytes() for p in trials[8:]}
    for p in trials[8:]:
        p.unlink()
    feed = RunFeed(run)
    assert len(feed.history) == 8 and feed.progress_text() == "period 8 of 12"
    version = feed.version
    (run / "trials" / trials[8].name).write_bytes(held[trials[8].name][:100])  # half there
    assert feed.poll() == 0 and len(feed.history) == 8  # not an error: read again next time
    for name, data in held.items():
        (run / "trials" / name).write_bytes(data)
    assert feed.poll() == 4 and feed.version > version
    # the same records as the store's own full read, and only the newest keep their signals
    full = RunStore(run).load_history(feed.grid).history
    assert [r.cost for r in feed.history.records] == [r.cost for r in full.records]
    reference = History(feed.grid, list(full.records), cost=feed.cost).noise
    assert feed.history.noise.floor == pytest.approx(reference.floor, rel=1e-12)
    assert feed.history.noise.std == pytest.approx(reference.std, rel=1e-12)
    with_signals = [r.index for r in feed.history.records if r.y is not None]
    assert with_signals == sorted({full.learned.index, 12})


def test_watching_writes_nothing_and_takes_no_lock(finished_run):
    before = _snapshot(finished_run)
    server = WatchServer(finished_run, port=0)
    thread = threading.Thread(target=server.run_forever, daemon=True)
    thread.start()
    try:
        body = _get(server.url + "api/summary")
        assert body["done"] == 12 and body["status"] == "complete" and body["kind"] == "run"
        assert body["noise"]["floor"] > 0 and len(body["periods"]) == 12
        assert RunStore(finished_run).lock_holder() is None
    finally:
        server.server.io_loop.add_callback(server.server.io_loop.stop)
        thread.join(5)
    assert _snapshot(finished_run) == before


def _get(url: str, method: str = "GET") -> dict:
    req = urllib.request.Request(url, method=method)
    with urllib.request.urlopen(req, timeout=10) as resp:
        return json.loads(resp.read())


def _status(url: str, method: str = "GET") -> tuple[int, bytes]:
    try:
        with urllib.request.urlopen(urllib.request.Request(url, method=method), timeout=10) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read()


def test_the_server_is_read_only_and_keeps_to_the_directory(tmp_path, finished_run):
    sweep = tmp_path / "sweep"
    (sweep / "points").mkdir(parents=True)
    (sweep / "points" / "a").symlink_to(finished_run)  # outside the sweep directory
    shutil.copytree(finished_run, sweep / "points" / "b")
    points = [{"key": k, "coords": {"x": i}, "changes": {}} for i, k in enumerate("abc")]
    (sweep / "sweep.json").write_text(json.dumps({"dims": ["x"], "points": points}))
    feed = SweepFeed(sweep)
    assert feed.counts() == {"done": 1, "running": 0, "failed": 1, "left": 1}
    server = WatchServer(sweep, port=0)
    thread = threading.Thread(target=server.run_forever, daemon=True)
    thread.start()
    try:
        base = server.url
        assert _get(base + "api/summary?point=b")["done"] == 12
        for bad in ("a", "../../etc", "/etc/passwd", "zz"):
            code, body = _status(base + "api/summary?point=" + bad)
            assert code == 404 and b"Traceback" not in body and "error" in json.loads(body)
            assert len(body.strip().splitlines()) == 1, body  # one line of JSON
        for method in ("POST", "DELETE"):
            code, body = _status(base + "api/summary", method)
            assert code == 405 and b"Traceback" not in body, body
            assert len(body.strip().splitlines()) == 1 and "error" in json.loads(body), body
        for path in ("../run.json", "points/b/run.json", "static/../../sweep.json"):
            code, body = _status(base + path)
            assert code in (403, 404) and b"run.json" not in body.replace(path.encode(), b"")
    finally:
        server.server.io_loop.add_callback(server.server.io_loop.stop)
        thread.join(5)


def test_bad_directories_and_busy_ports_are_one_line_errors(tmp_path, finished_run, capsys):
    from philc.cli import main

    with pytest.raises(NotWatchableError, match="neither a philc run"):
        open_feed(tmp_path)
    busy = WatchServer(finished_run, port=0)
    try:
        for args, words in (
            ([str(tmp_path)], "neither a philc run (no run.json) nor a sweep"),
            ([str(tmp_path / "missing")], "is not a directory"),
            (
                [str(finished_run), "--port", str(busy.port)],
                f"port {busy.port} on 127.0.0.1 is in use",
            ),
        ):
            assert main(["watch", *args]) == 2
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and words in err and "Traceback" not in err, err
    finally:
        busy.stop()


def test_a_missing_extra_is_named(monkeypatch, finished_run):
    from philc.watch.server import WatchError

    monkeypatch.setitem(sys.modules, "bokeh.server.server", None)  # as if Bokeh were absent
    with pytest.raises(WatchError, match=r"pip install 'philc\[watch\]'"):
        WatchServer(finished_run, port=0)


# -- in a real browser -------------------------------------------------------------------------
@pytest.fixture
def page(browser):
    """The shared browser on a blank page with its console log drained, before and after (a
    page left open on a stopped server logs its reconnection attempts)."""
    browser.get("about:blank")
    browser.get_log("browser")
    yield browser
    browser.get("about:blank")
    browser.get_log("browser")


_MODEL = """
const doc = window.Bokeh && Bokeh.documents && Bokeh.documents[0];
if (!doc) return null;
const m = doc.get_model_by_name(arguments[0]);
if (!m) return null;
return m.text !== undefined ? m.text : m.data[arguments[1]].length;
"""


#: The progress text and the periods of every point on the cost plot, read in one step of the
#: page's JavaScript.
_PROGRESS_AND_POINTS = """
const doc = window.Bokeh && Bokeh.documents && Bokeh.documents[0];
const m = doc && doc.get_model_by_name("progress");
if (!m) return null;
let periods = [];
for (const k of ["nominal", "probe", "rejected", "unsafe"])
  periods = periods.concat(Array.from(doc.get_model_by_name("cost_" + k).data.i));
periods.sort((a, b) => a - b);
return [m.text, periods];
"""


def _model(drv, name: str, column: str = "i"):  # noqa: ANN001, ANN202
    return drv.execute_script(_MODEL, name, column)


def _until(fn, timeout: float = 30.0, every: float = 0.05):  # noqa: ANN001, ANN202
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = fn()
        if value:
            return value
        time.sleep(every)
    raise AssertionError(f"not within {timeout} s")


def _severe(drv) -> list:  # noqa: ANN001
    return [e for e in drv.get_log("browser") if e["level"] == "SEVERE"]


def _shot(drv, tmp_path: Path, name: str) -> Path:  # noqa: ANN001
    path = tmp_path / name
    drv.save_screenshot(str(path))
    if SHOTS is not None:
        SHOTS.mkdir(parents=True, exist_ok=True)
        shutil.copy(path, SHOTS / name)
    return path


def _philc(*args: str, delay: float) -> subprocess.Popen:
    env = {**os.environ, "PHILC_TEST_DELAY": str(delay)}
    # a process started in the background by a shell (a CI job) ignores SIGINT, and so would
    # its children (an ignored signal survives exec): the child is started with the default
    # disposition, so that Python turns Ctrl-C into KeyboardInterrupt there as at a terminal
    previous = signal.signal(signal.SIGINT, signal.SIG_DFL)
    try:
        return subprocess.Popen(
            [sys.executable, "-m", "philc", *args],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
    finally:
        signal.signal(signal.SIGINT, previous)


@pytest.mark.slow
def test_a_running_run_in_the_browser(page, tmp_path):
    """`philc run --watch`: while the run is in progress, "period N of M" grows and the cost
    plot holds one point per committed period (periods 1..k, each once), never ahead of the
    store, and catches up with it; Ctrl-C stops the run and the view with it. The run is
    planned long (400 periods of 0.25 s) so that a slow start of the view still leaves periods
    to watch; it is interrupted as soon as four have been seen. No wall-clock bound is asserted
    (a loaded machine may be slow); the deadlines are guards against a hang."""
    (tmp_path / "base.toml").write_text(BASE)
    port = free_port()
    proc = _philc(
        "run",
        str(tmp_path / "base.toml"),
        "--out",
        str(tmp_path / "run"),
        "--periods",
        "400",
        "--no-figures",
        "--watch",
        str(port),
        delay=0.25,
    )
    url = f"http://127.0.0.1:{port}/"
    store = RunStore(tmp_path / "run")

    def points() -> list[int]:
        return (page.execute_script(_PROGRESS_AND_POINTS) or (None, []))[1]

    try:
        _until(lambda: _up(url) or proc.poll() is not None, 90)
        page.get(url)
        seen = []
        deadline = time.monotonic() + 300  # a guard: 400 periods take 100 s
        while len({s[0] for s in seen}) < 4 and proc.poll() is None:
            assert time.monotonic() < deadline, seen
            text, shown = page.execute_script(_PROGRESS_AND_POINTS) or (None, [])
            committed = len(store.trial_files())  # read after the page: the store only grows
            if text:
                n = int(re.search(r"period (\d+) of 400", text).group(1))
                # one point per committed period: the points are periods 1..k, each once
                assert shown == list(range(1, len(shown) + 1)), shown
                seen.append((n, len(shown), committed))
            time.sleep(0.2)
        assert len({s[0] for s in seen}) >= 4, seen  # "period N of M" rose while it ran
        # the new points reach the page before the new text, and never before the store has them
        assert all(n <= shown <= c for n, shown, c in seen), seen
        # the view catches up: it shows every period the store held a moment ago
        held = len(store.trial_files())
        _until(lambda: len(points()) >= held or proc.poll() is not None, 60)
        assert len(points()) >= held, (held, points())
        assert _severe(page) == []
        _shot(page, tmp_path, "watch-run.png")
    finally:
        proc.send_signal(signal.SIGINT)  # as Ctrl-C: the completed periods stay on disk
        proc.wait(timeout=120)
    assert proc.returncode == 130, proc.stderr.read()
    assert not _up(url)  # the view ended with the run


def _up(url: str) -> bool:
    try:
        urllib.request.urlopen(url + "api/summary", timeout=1).read()
        return True
    except (urllib.error.URLError, ConnectionError, TimeoutError):
        return False


@pytest.mark.slow
def test_a_running_sweep_in_the_browser(page, tmp_path):
    """`philc watch` of a sweep being run by `philc sweep` (another process): the done count
    rises while it runs; once it has finished the same page shows every point done."""
    (tmp_path / "base.toml").write_text(BASE)
    (tmp_path / "sweep.toml").write_text(SWEEP)
    out = tmp_path / "sweep"
    port = free_port()
    args = ("sweep", str(tmp_path / "sweep.toml"), "--out", str(out), "--workers", "1")
    proc = _philc(*args, "--no-figures", delay=0.25)
    servers = []

    def serve() -> None:
        servers.append(WatchServer(out, port=port, wait_for=90))
        servers[0].run_forever()

    threading.Thread(target=serve, daemon=True).start()
    url = f"http://127.0.0.1:{port}/"
    try:
        _until(lambda: _up(url) or proc.poll() is not None, 90)
        page.get(url)
        done = []
        deadline = time.monotonic() + 300  # a guard: three points of 1.5 s and a cluster
        while proc.poll() is None:
            assert time.monotonic() < deadline, done
            text = _model(page, "sweep_counts")
            if text:
                done.append(int(re.match(r"(\d+) of 3 points done", text).group(1)))
            time.sleep(0.3)
        assert proc.wait(timeout=180) == 0, proc.stderr.read()
        assert len(set(done)) >= 2, done  # the done count rose while the sweep ran
        _until(lambda: (_model(page, "sweep_counts") or "").startswith("3 of 3 points done"), 10)
        assert _model(page, "sweep_points", "key") == 3
        assert _severe(page) == []
        _shot(page, tmp_path, "watch-sweep.png")
    finally:
        proc.kill()
        if servers:
            loop = servers[0].server.io_loop
            loop.add_callback(loop.stop)

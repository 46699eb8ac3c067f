"""``philc watch``: page load of a long run, update latency, idle CPU, and what watching costs.

Measured in one run, side by side (medians; the machine is shared):

* a 2000-period run (the paper's tracking problem, 10 ms grid) served by ``philc watch``: the
  server's start-up (reading 2000 trial files), the page's load in headless chromium (from
  navigation start to the document, with its "period N of M", in the browser; the per-joint
  panels follow 0.3 s later), and the server's CPU over 10 s idle with the page open (% of one
  core);
* a live run (0.5 s periods through the test plugin ``tests/plugins/slow_plant.py``) watched in
  the browser: latency from a trial file's commit (its mtime) to the page showing its period;
* the run's own pace (ms between committed periods) for a 2000-period run, unwatched and
  watched (server and page open), over the periods committed while the page was open, 3 runs.

Run: ``python benchmarks/bench_watch.py`` (about 2 minutes; needs chromium and chromedriver).
"""

from __future__ import annotations

import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil
from selenium import webdriver
from selenium.webdriver.chrome.service import Service

from philc.config import RunSpec
from philc.engine.runner import run_spec
from philc.experiments.reproduce import paper_config_path
from philc.watch.server import free_port

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "tests" / "plugins" / "slow_plant.py"


def _browser() -> webdriver.Chrome:
    opts = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        opts.add_argument(arg)
    opts.binary_location = "/usr/bin/chromium"
    drv = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
    drv.execute_cdp_cmd("Page.addScriptToEvaluateOnNewDocument", {"source": READY})
    return drv


JS = """const d = window.Bokeh && Bokeh.documents[0]; const m = d && d.get_model_by_name('progress');
return m ? m.text : null;"""


def _serve(path: Path, port: int) -> tuple[subprocess.Popen, float]:
    t = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", "philc", "watch", str(path), "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    import urllib.request

    while True:
        try:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/api/summary", timeout=1).read()
            return proc, time.perf_counter() - t
        except OSError:
            time.sleep(0.05)


def _up(port: int) -> bool:
    import urllib.request

    try:
        urllib.request.urlopen(f"http://127.0.0.1:{port}/api/summary", timeout=0.5).read()
        return True
    except OSError:
        return False


#: Run in every page before its own scripts: the time (from navigation start) at which the
#: "period N of M" model first exists in the browser's Bokeh document.
READY = """if (location.protocol.startsWith("http")) {
  const __t0 = performance.now();
  const __t = setInterval(() => {
    const d = window.Bokeh && Bokeh.documents[0];
    if (d && d.get_model_by_name("progress")) { window.__ready = performance.now(); }
    if (window.__ready || performance.now() - __t0 > 20000) clearInterval(__t);
  }, 5);
}"""


def _load(drv: webdriver.Chrome, url: str) -> float:
    """Seconds from navigation start to the page's first document in the browser."""
    drv.get(url)
    while not drv.execute_script("return window.__ready"):
        time.sleep(0.01)
    return drv.execute_script("return window.__ready") / 1e3


def _spec(periods: int, plugin: bool = False) -> RunSpec:
    d = RunSpec.from_toml(paper_config_path("tracking")).to_dict()
    d["grid"]["dt"] = 0.01
    d["scheduler"]["periods"] = periods
    if plugin:
        d["plugins"] = [str(PLUGIN)]
    return RunSpec.from_dict(d)


def main() -> int:
    tmp = Path(tempfile.mkdtemp())
    drv = _browser()
    print("| measurement | value |")
    print("| --- | --- |")
    run = tmp / "long"
    t = time.perf_counter()
    run_spec(_spec(2000), run, progress=False)
    print(f"| 2000-period run written in | {time.perf_counter() - t:.1f} s |")
    port = free_port()
    proc, startup = _serve(run, port)
    loads = [_load(drv, f"http://127.0.0.1:{port}/") for _ in range(6)]
    print(f"| server start-up (2000 trial files) | {startup:.2f} s |")
    print(
        f"| page load, 2000 periods: first, then median of 5 | {loads[0]:.2f} s, "
        f"{statistics.median(loads[1:]):.2f} s |"
    )
    ps = psutil.Process(proc.pid)
    ps.cpu_percent(None)
    time.sleep(10)
    print(f"| server CPU idle, page open (10 s) | {ps.cpu_percent(None):.1f} % of one core |")
    proc.terminate()
    proc.wait()

    # latency on a live run
    live = tmp / "live"
    port = free_port()
    env = {**os.environ, "PHILC_TEST_DELAY": "0.5"}
    cfg = tmp / "live.toml"
    cfg.write_text(_spec(30, plugin=True).to_toml())
    work = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "philc",
            "run",
            str(cfg),
            "--out",
            str(live),
            "--no-figures",
            "--watch",
            str(port),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
    )
    url = f"http://127.0.0.1:{port}/"
    while True:
        try:
            _load(drv, url)
            break
        except Exception:  # noqa: BLE001 - not up yet
            time.sleep(0.2)
    lags, last = [], None
    while work.poll() is None:
        text = drv.execute_script(JS)
        m = re.search(r"period (\d+) of", text or "")
        if m and m.group(1) != last:
            last = m.group(1)
            f = live / "trials" / f"{int(last):05d}.nc"
            if f.exists():
                lags.append(time.time() - f.stat().st_mtime)
        time.sleep(0.02)
    print(
        f"| update latency, commit → page (median, max of {len(lags)}) | "
        f"{statistics.median(lags):.2f} s, {max(lags):.2f} s |"
    )

    # the run's own pace, unwatched and watched: the median time between committed periods
    # (trial files' mtimes), over the periods committed while the watched run's page was open
    cfg = tmp / "own.toml"
    cfg.write_text(_spec(2000).to_toml())
    pace: dict[str, list[float]] = {"unwatched": [], "watched": []}
    for _ in range(3):
        opened = {}
        for mode in pace:
            out = tmp / f"own-{mode}"
            args = [
                sys.executable,
                "-m",
                "philc",
                "run",
                str(cfg),
                "--out",
                str(out),
                "--no-figures",
                "--no-gifs",
                "--force",
            ]
            if mode == "watched":
                port = free_port()
                args += ["--watch", str(port)]
            p = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            if mode == "watched":
                while p.poll() is None and not _up(port):
                    time.sleep(0.05)
                if p.poll() is None:
                    drv.get(f"http://127.0.0.1:{port}/")
                    opened[mode] = len(list((out / "trials").glob("*.nc")))
            p.wait()
            drv.get("about:blank")
        first = opened.get("watched", 0) + 1
        for mode in pace:
            files = sorted((tmp / f"own-{mode}" / "trials").glob("*.nc"))[first:]
            stamps = [f.stat().st_mtime for f in files]
            pace[mode].append(
                statistics.median(b - a for a, b in zip(stamps, stamps[1:], strict=False))
            )
    med = {k: 1e3 * statistics.median(v) for k, v in pace.items()}
    print(
        f"| run's pace, ms per period (median of 3 runs; periods {first}-2000): unwatched, "
        f"watched | {med['unwatched']:.2f}, {med['watched']:.2f} (ratio "
        f"{med['watched'] / med['unwatched']:.2f}) |"
    )
    drv.quit()
    return 0


if __name__ == "__main__":
    sys.exit(main())

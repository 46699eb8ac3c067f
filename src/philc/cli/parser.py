"""The ``philc`` command's arguments: the parser and the command-line reference generated from it."""

from __future__ import annotations

import argparse
from pathlib import Path

from .. import __version__

__all__ = ["build_parser", "cli_reference"]

_PROBLEMS = ("tracking", "optimal", "rest-to-rest", "all")


def _periods(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer; got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer; got {n}")
    return n


def _port(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a port number 0-65535; got {text!r}") from None
    if not 0 <= n <= 65535:
        raise argparse.ArgumentTypeError(f"must be a port number 0-65535; got {n}")
    return n


def build_parser() -> argparse.ArgumentParser:
    """The ``philc`` command's argument parser: every subcommand with its options."""
    ap = argparse.ArgumentParser(
        prog="philc",
        description="Learning control of port-Hamiltonian systems by variational symmetry.",
    )
    ap.add_argument("--version", action="version", version=f"philc {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    rp = sub.add_parser(
        "reproduce",
        help="run the paper's problems with the documented defaults",
        description="Run the paper's problems (shipped TOML configurations) into OUT/<problem>, "
        "then draw the figures and write report.md.",
    )
    rp.add_argument(
        "problem",
        choices=_PROBLEMS,
        help="which problem; 'all' runs tracking, optimal and rest-to-rest",
    )
    rp.add_argument(
        "--out",
        default="results",
        type=Path,
        help="parent directory of the run directories (default: results)",
    )
    rp.add_argument(
        "--periods", type=_periods, help="number of periods (default: the configuration's)"
    )
    rp.add_argument(
        "--workers",
        type=_periods,
        help="processes for 'all' (default: one per problem, at most the cores; 1: in this "
        "process)",
    )

    run = sub.add_parser(
        "run",
        help="run a TOML configuration",
        description="Run a configuration file into a run directory, then draw the figures and report.",
    )
    run.add_argument("config", type=Path, help="the TOML configuration (keys: docs/config.md)")
    run.add_argument("--out", type=Path, help="the run directory (default: results/<name>)")
    run.add_argument(
        "--periods", type=_periods, help="number of periods (default: the configuration's)"
    )

    ini = sub.add_parser(
        "init",
        help="write a first run configuration for a robot from its MJCF",
        description="Read an MJCF (a path, 'package:<pkg>/<path>' or 'paper-arm') and write a "
        "TOML that `philc run` learns with as it is: the actuated joints, KP/KD from the "
        "model's servos (else a stated rule), a setpoint inside every range, a waypoint "
        "reference, a grid the model is stable on, L-BFGS and a safety envelope; every number "
        "is commented with where it came from. Before writing, the file is checked on the "
        "model: the actuators' force for the reference, and the first three periods with their "
        "waits. `philc init --check FILE` checks an edited file the same way.",
    )
    ini.add_argument(
        "model",
        help="the MJCF: a path, package:<pkg>/<path>, or paper-arm (with --check: a run's TOML)",
    )
    ini.add_argument(
        "--check",
        action="store_true",
        help="check the run configuration MODEL (a TOML) on its MuJoCo model instead of writing one",
    )
    ini.add_argument("-o", "--output", type=Path, help="the TOML to write (default: <model>.toml)")
    ini.add_argument("--joints", help="comma-separated joint names (default: every actuated one)")
    ini.add_argument("--name", help="the run's name (default: the model file's stem)")
    ini.add_argument(
        "--model",
        action="store_true",
        dest="model_law",
        help="the MJCF is also a model of the plant: learn with the measured gradient and the "
        "model's curvature (law model-curvature, [law.model] the MJCF) instead of L-BFGS; a "
        "model with dry friction keeps L-BFGS (its derivative at stiction is not the plant's)",
    )
    ini.add_argument(
        "--stand-in",
        action="store_true",
        help="write the robot as a real-time device: the model run against the wall clock by "
        "philc.MujocoStandIn (a rehearsal of the rig before the hardware)",
    )

    ex = sub.add_parser(
        "examples",
        help="copy the examples the documentation runs into a directory",
        description="Copy the shipped examples (examples/*.toml and scripts, examples/robots) "
        "into DIR, so that the commands of the guides work from an installed wheel, e.g. "
        "`philc run DIR/robots/paper_arm.toml`.",
    )
    ex.add_argument("dir", type=Path, nargs="?", default=Path("examples"),
                    help="where to copy them (default: ./examples)")  # fmt: skip

    for p in (rp, run, ini, ex):
        p.add_argument(
            "--force",
            action="store_true",
            help="overwrite a run directory that already holds a run (init: the TOML file; examples: files of the same name)",
        )

    res = sub.add_parser(
        "resume",
        help="continue an interrupted run",
        description=(
            "Continue an interrupted run to its planned number of periods, bit-identical to an uninterrupted run."
        ),
    )
    res.add_argument("run_dir", type=Path)
    res.add_argument(
        "--periods",
        type=_periods,
        help="run to this many periods in all (default: the planned number)",
    )

    for p in (run, res):
        p.add_argument(
            "--confirm",
            action="store_true",
            help="before every trial show what will be sent and wait for y / a / n / q "
            "(needs a terminal)",
        )

    st = sub.add_parser(
        "status",
        help="where a run stands",
        description="Print periods done and planned, the last cost, the lock holder and integrity.",
    )
    st.add_argument("run_dir", type=Path)

    cp = sub.add_parser(
        "compare",
        help="every law against the optimum on one problem",
        description=(
            "Run the paper's law and the baselines (P-type, Huo model-free, model gradient, "
            "norm-optimal) on the same plant and schedule; write compare.md, compare.json and "
            "compare.png/pdf."
        ),
    )
    cp.add_argument(
        "problem", nargs="?", default="tracking", choices=("tracking", "optimal", "rest-to-rest")
    )
    cp.add_argument(
        "--config", type=Path, help="compare on this configuration instead of a shipped problem"
    )
    cp.add_argument(
        "--settle",
        type=float,
        default=0.05,
        help="threshold of the 'Δt ≤ ... from period' column [s]",
    )
    cp.add_argument(
        "--periods", type=_periods, default=200, help="periods (trials) per law (default 200)"
    )
    cp.add_argument(
        "--mismatch",
        metavar="SPEC",
        help="run on a plant whose parameters differ from the nominal model, e.g. "
        "'b1*1.2,b2*0.8,b3*1.2,friction*2,KD*0.75' ('default' is exactly that)",
    )
    cp.add_argument(
        "--out", type=Path, help="output directory (default: results/compare-<problem>[-mismatch])"
    )

    th = sub.add_parser(
        "theorem3",
        help="the settled excess time against the ball radius b",
        description="Theorem 3 study: Δt∞(b) for b = 0.2 ... 0.005 on rest-to-rest tracking, with "
        "the paper's law and with L-BFGS + observation tail; writes theorem3.md/.json/.png/.pdf.",
    )
    th.add_argument("--periods", type=_periods, default=200)
    th.add_argument(
        "--config", type=Path, help="study this configuration instead of rest-to-rest tracking"
    )
    th.add_argument("--out", type=Path, default=Path("results") / "theorem3")

    sw = sub.add_parser(
        "sweep",
        help="many runs of one configuration on Dask (axes, random plants, seeds)",
        description="Run every point of a sweep file (see docs/sweeps.md) as its own run "
        "directory under OUT/points, in parallel on a Dask LocalCluster or an existing "
        "scheduler; a rerun skips finished points and resumes interrupted ones. Writes "
        "OUT/results.nc (xarray) and OUT/figures.",
    )
    sw.add_argument("sweep_file", type=Path)
    sw.add_argument("--out", type=Path, help="sweep directory (default: results/sweep-<name>)")
    sw.add_argument("--no-figures", action="store_true", help="write only results.nc")

    for p in (cp, th, sw):  # the runs of a study, in parallel on Dask
        p.add_argument(
            "--workers",
            type=_periods,
            help="worker processes of a Dask LocalCluster (sweep: default the cores; "
            "compare, theorem3: in this process when neither this nor --scheduler is given)",
        )
        p.add_argument(
            "--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://host:8786"
        )

    wt = sub.add_parser(
        "watch",
        help="a live view of a run or sweep in the browser",
        description="Serve a live view of a run directory (cost per period, waits, the latest "
        "trial per joint, the input and its limits, the noise floor) or a sweep directory "
        "(points done, running, failed and left, the table and the map) while it is written; "
        "it only reads the directory. JSON for scripts at /api/summary. Needs "
        "`pip install 'philc[watch]'`.",
    )
    wt.add_argument("dir", type=Path, help="a run directory or a sweep directory")
    wt.add_argument("--port", type=_port, default=5006, help="port (default 5006; 0: a free one)")
    wt.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1: this machine only; another host is warned about)",
    )
    wt.add_argument(
        "--wait-for",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="wait this long for DIR to become a run or sweep (default: refuse at once)",
    )
    for p in (run, res, sw):
        p.add_argument(
            "--watch",
            nargs="?",
            const=5006,
            type=_port,
            metavar="PORT",
            help="serve the live view (`philc watch`) beside the work on 127.0.0.1:PORT "
            "(default 5006; 0: a free port) and print its URL",
        )

    pl = sub.add_parser(
        "plot",
        help="(re)draw the figures and report of a stored run",
        description="(Re)draw the figures (PNG, PDF, GIF) and report.md of a stored run.",
    )
    pl.add_argument("run_dir", type=Path)
    for p in (rp, run, res, pl):
        p.add_argument("--no-gifs", action="store_true", help="skip the animated GIFs of the arm")
    for p in (rp, run, res):
        p.add_argument(
            "--no-figures",
            action="store_true",
            help="write only the run and report.md (draw later with `philc plot`)",
        )
    for p in sub.choices.values():
        p.add_argument("--debug", action="store_true", help="show the Python traceback of an error")
    return ap


def cli_reference() -> str:
    """The command-line reference (docs/cli.md), generated from the parser: every command with
    its description and its options."""
    ap = build_parser()
    out = [
        "# Command-line reference",
        "",
        "Generated from `philc`'s argument parser (a test checks it is current; regenerate with",
        '`python -c "from philc.cli import cli_reference; print(cli_reference())" > docs/cli.md`).',
        "Every command also takes `--debug` (the Python traceback of an error) and `--help`.",
        "",
    ]
    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))  # noqa: SLF001
    helps = {a.dest: a.help for a in sub._choices_actions}  # noqa: SLF001
    for name, p in sub.choices.items():
        p.formatter_class = lambda prog: argparse.HelpFormatter(prog, width=100)
        out += [
            f"## `philc {name}`",
            "",
            helps.get(name) or "",
            "",
            "```",
            p.format_help().rstrip(),
            "```",
            "",
        ]
    return "\n".join(out)

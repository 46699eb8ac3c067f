"""The ``philc`` command: parses arguments and dispatches to :mod:`philc.engine.runner`."""

from __future__ import annotations

import argparse
import signal
import sys
import warnings
from pathlib import Path

from . import __version__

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


def _parser() -> argparse.ArgumentParser:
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
        "model's curvature (law model-curvature, [law.model] the MJCF) instead of L-BFGS",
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
    ap = _parser()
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


def _stop_signal(signum: int, frame: object) -> None:
    """SIGTERM and SIGHUP (systemd, Docker, Kubernetes, SLURM, a closed terminal) stop a run as
    Ctrl-C does: the period in progress is dropped, every completed one stays on disk (also
    recorded, so a run stops after its period should the exception land in a finalizer)."""
    from . import _interrupt

    name = signal.Signals(signum).name
    _interrupt.request(name)
    raise KeyboardInterrupt(name)


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    """Warnings as one ``philc: warning: ...`` line (Python users keep the usual format)."""
    print(f"philc: warning: {message}", file=sys.stderr if file is None else file)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    args = _parser().parse_args(argv)
    if not getattr(args, "debug", False):
        warnings.showwarning = _one_line_warning
    from . import _interrupt

    _interrupt.clear()
    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), _stop_signal)
    try:
        return _dispatch(args)
    except KeyboardInterrupt as exc:
        _interrupt.clear()
        by = f" by {exc.args[0]}" if exc.args else ""
        print(
            f"philc: interrupted{by}; every completed period is on disk (`philc resume` continues).",
            file=sys.stderr,
        )
        return 130
    except Exception as exc:  # noqa: BLE001 - one paragraph for the user, the traceback on --debug
        if getattr(args, "debug", False):
            raise
        return _report(exc)


def _report(exc: BaseException) -> int:
    from .errors import PhilcError, SimulationError

    if isinstance(exc, SimulationError):
        print(f"philc: the run stopped: {exc}\nEvery completed period is on disk.", file=sys.stderr)
        return 1
    notes = "".join(f" {n}" for n in getattr(exc, "__notes__", []))
    if isinstance(exc, PhilcError):
        print(f"philc: error: {exc}{notes}", file=sys.stderr)
        return 2
    if isinstance(exc, OSError):
        where = f" `{exc.filename}`" if exc.filename else ""
        hint = {
            "PermissionError": "check the permissions, or choose another --out",
            "NotADirectoryError": "a path component is a file; choose another --out",
            "FileNotFoundError": "check the path",
        }.get(type(exc).__name__, "check the disk and the path")
        print(f"philc: error:{where}: {exc.strerror or exc} ({hint}).", file=sys.stderr)
        return 2
    print(
        f"philc: internal error: {type(exc).__name__}: {exc}. Run again with --debug for the "
        f"traceback, and please report it.",
        file=sys.stderr,
    )
    return 3


def _timings(done: list) -> str:
    """Wall time of each part of each reproduced problem, as a small table."""
    parts = ["learning", "figures", "GIFs", "report"]
    width = max([len("wall time [s]")] + [len(r.name) for r in done])
    lines = [f"{'wall time [s]':<{width}}  " + "  ".join(f"{p:>8}" for p in parts)]
    for r in done:
        cells = [f"{r.seconds[p]:8.1f}" if p in r.seconds else f"{'-':>8}" for p in parts]
        lines.append(f"{r.name:<{width}}  " + "  ".join(cells))
    return "\n".join(lines)


def _check_confirm(args: argparse.Namespace) -> None:
    """--confirm without a terminal: refused before anything is built or written."""
    if getattr(args, "confirm", False) and not sys.stdin.isatty():
        from .errors import InvalidArgumentError

        raise InvalidArgumentError(
            "--confirm needs a terminal to answer on, and stdin is not one; run it from a "
            "terminal, or leave --confirm out"
        )


def _watch(args: argparse.Namespace) -> int:
    """``philc watch``: serve until Ctrl-C."""
    from .watch.server import WatchServer

    if args.host not in ("127.0.0.1", "localhost", "::1"):
        warnings.warn(
            f"serving on {args.host}: anyone who can reach this machine on the port can see "
            f"the run (read-only); the default 127.0.0.1 serves this machine only",
            stacklevel=1,
        )
    server = WatchServer(args.dir, port=args.port, host=args.host, wait_for=args.wait_for)
    print(f"philc: watching {args.dir} at {server.url} (Ctrl-C stops)", file=sys.stderr)
    try:
        server.run_forever()
    except KeyboardInterrupt:
        pass
    return 0


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "watch":
        return _watch(args)
    if getattr(args, "watch", None) is not None:
        from .watch.beside import watching

        target = _work_dir(args)
        with watching(target, args.watch):
            return _dispatch_work(args)
    return _dispatch_work(args)


def _work_dir(args: argparse.Namespace) -> Path:
    """The directory a run, resume or sweep writes (what ``--watch`` shows)."""
    if args.command == "resume":
        return args.run_dir
    if args.command == "run":
        from .config import RunSpec

        return args.out or Path("results") / RunSpec.from_toml(args.config).name
    return args.out or Path("results") / f"sweep-{args.sweep_file.stem}"


def _sweep(args: argparse.Namespace) -> int:
    """``philc sweep``: this process only validates, schedules and combines (no JAX: the
    workers run the points and draw the figures)."""
    from .engine.sweep import SweepSpec
    from .engine.sweep_run import run_sweep

    sweep = SweepSpec.from_toml(args.sweep_file)
    out = args.out or Path("results") / f"sweep-{args.sweep_file.stem}"
    folder = None if args.no_figures else out / "figures"
    swept = run_sweep(sweep, out, address=args.scheduler, workers=args.workers, figures=folder)
    failed = int((swept.dataset["error"] != "").sum())
    print(f"{len(sweep.points)} points, {failed} with errors: {swept.path}")
    return 0


def _dispatch_work(args: argparse.Namespace) -> int:
    from .compile_cache import enable_compilation_cache

    enable_compilation_cache()  # (before JAX loads: imports no JAX)
    if args.command == "sweep":
        return _sweep(args)
    from .engine import runner  # imported here so that --help stays fast

    gifs = not getattr(args, "no_gifs", False)
    figures = not getattr(args, "no_figures", False)
    if args.command == "reproduce":
        from .experiments.reproduce import reproduce

        done = reproduce(
            args.problem,
            args.out,
            periods=args.periods,
            force=args.force,
            gifs=gifs,
            figures=figures,
            workers=args.workers,
        )
        from .report import results_table

        for r in done:
            print(f"{r.name}: {r.path}/report.md")
        print(f"\n{results_table([r.path for r in done])}\n")
        print(_timings(done))
    elif args.command == "run":
        from .config import RunSpec

        _check_confirm(args)
        spec = RunSpec.from_toml(args.config)
        out = args.out or Path("results") / spec.name
        history = runner.run_spec(
            spec,
            out,
            periods=args.periods,
            force=args.force,
            confirm=args.confirm,
            report=True,
            figures=figures,
            gifs=gifs,
        )
        if history.stopped:
            print(f"philc: {history.stopped}", file=sys.stderr)
        print(f"{out}/report.md")
    elif args.command == "compare":
        from .experiments.compare import compare

        problem = args.config if args.config is not None else args.problem
        stem = args.problem if args.config is None else args.config.stem
        out = args.out or Path("results") / (
            f"compare-{stem}" + ("-mismatch" if args.mismatch else "")
        )
        result = compare(
            problem,
            periods=args.periods,
            mismatch=args.mismatch,
            out=out,
            settle=args.settle,
            workers=args.workers,
            address=args.scheduler,
        )
        print(result.table())
        print(f"\n{out}/compare.json")
    elif args.command == "theorem3":
        from .experiments.theorem3 import theorem3_study

        study = theorem3_study(
            periods=args.periods,
            out=args.out,
            config=args.config,
            workers=args.workers,
            address=args.scheduler,
        )
        print(study.table())
        print(f"\n{args.out}/theorem3.json")
    elif args.command == "resume":
        _check_confirm(args)
        hist = runner.resume_run(
            args.run_dir,
            periods=args.periods,
            confirm=args.confirm,
            report=True,
            figures=figures,
            gifs=gifs,
        )
        for note in hist.notes:
            print(f"philc: {note}", file=sys.stderr)
        print(f"{args.run_dir}/report.md")
    elif args.command == "init" and args.check:
        from .config import RunSpec
        from .errors import InvalidArgumentError
        from .experiments.init_check import check_spec

        check = check_spec(RunSpec.from_toml(args.model))
        if check.problems:
            raise InvalidArgumentError(f"{args.model}: {check.problems[0]}")
        print(f"philc: {args.model}: {check.summary()}", file=sys.stderr)
    elif args.command == "init":
        from .experiments.init_file import write_init

        path, summary = write_init(
            args.model,
            args.output,
            joints=None if args.joints is None else [j.strip() for j in args.joints.split(",")],
            name=args.name,
            force=args.force,
            standin=args.stand_in,
            model_law=args.model_law,
        )
        print(f"philc: {summary}", file=sys.stderr)
        print(path)
    elif args.command == "examples":
        from .experiments.examples import copy_examples

        files = copy_examples(args.dir, force=args.force)
        print(f"philc: {len(files)} example files in {args.dir}", file=sys.stderr)
        print(f"philc run {args.dir / 'robots' / 'paper_arm.toml'}")
    elif args.command == "status":
        from .experiments.status import status_text

        print(status_text(args.run_dir))
    else:
        files = runner.finish(args.run_dir, gifs=gifs)
        print(f"{len(files)} files written in {args.run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

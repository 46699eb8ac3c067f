"""The ``philc`` command: runs the parsed command and speaks to people (one line per error or
warning, a traceback only with ``--debug``)."""

from __future__ import annotations

import argparse
import signal
import sys
import warnings
from pathlib import Path

from .parser import build_parser

__all__ = ["main"]


def _stop_signal(signum: int, frame: object) -> None:
    """SIGTERM and SIGHUP (systemd, Docker, Kubernetes, SLURM, a closed terminal) stop a run as
    Ctrl-C does: the period in progress is dropped, every completed one stays on disk (also
    recorded, so a run stops after its period should the exception land in a finalizer)."""
    from .. import _interrupt

    name = signal.Signals(signum).name
    _interrupt.request(name)
    raise KeyboardInterrupt(name)


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    """Warnings as one ``philc: warning: ...`` line (Python users keep the usual format)."""
    print(f"philc: warning: {message}", file=sys.stderr if file is None else file)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    if not getattr(args, "debug", False):
        warnings.showwarning = _one_line_warning
    from .. import _interrupt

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
    from ..errors import PhilcError, SimulationError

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
        from ..errors import InvalidArgumentError

        raise InvalidArgumentError(
            "--confirm needs a terminal to answer on, and stdin is not one; run it from a "
            "terminal, or leave --confirm out"
        )


def _watch(args: argparse.Namespace) -> int:
    """``philc watch``: serve until Ctrl-C."""
    from ..watch.server import WatchServer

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
        from ..watch.beside import watching

        target = _work_dir(args)
        with watching(target, args.watch):
            return _dispatch_work(args)
    return _dispatch_work(args)


def _work_dir(args: argparse.Namespace) -> Path:
    """The directory a run, resume or sweep writes (what ``--watch`` shows)."""
    if args.command == "resume":
        return args.run_dir
    if args.command == "run":
        from ..config import RunSpec

        return args.out or Path("results") / RunSpec.from_toml(args.config).name
    return args.out or Path("results") / f"sweep-{args.sweep_file.stem}"


def _sweep(args: argparse.Namespace) -> int:
    """``philc sweep``: this process only validates, schedules and combines (no JAX: the
    workers run the points and draw the figures)."""
    from ..engine.sweep import SweepSpec
    from ..engine.sweep_run import run_sweep

    sweep = SweepSpec.from_toml(args.sweep_file)
    out = args.out or Path("results") / f"sweep-{args.sweep_file.stem}"
    folder = None if args.no_figures else out / "figures"
    swept = run_sweep(sweep, out, address=args.scheduler, workers=args.workers, figures=folder)
    failed = int((swept.dataset["error"] != "").sum())
    print(f"{len(sweep.points)} points, {failed} with errors: {swept.path}")
    return 0


def _dispatch_work(args: argparse.Namespace) -> int:
    from ..compile_cache import enable_compilation_cache

    enable_compilation_cache()  # (before JAX loads: imports no JAX)
    if args.command == "sweep":
        return _sweep(args)
    from ..engine import runner  # imported here so that --help stays fast

    gifs = not getattr(args, "no_gifs", False)
    figures = not getattr(args, "no_figures", False)
    if args.command == "reproduce":
        from ..experiments.reproduce import reproduce

        done = reproduce(
            args.problem,
            args.out,
            periods=args.periods,
            force=args.force,
            gifs=gifs,
            figures=figures,
            workers=args.workers,
        )
        from ..report import results_table

        for r in done:
            print(f"{r.name}: {r.path}/report.md")
        print(f"\n{results_table([r.path for r in done])}\n")
        print(_timings(done))
    elif args.command == "run":
        from ..config import RunSpec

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
        from ..experiments.compare import compare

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
        from ..experiments.theorem3 import theorem3_study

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
        from ..config import RunSpec
        from ..errors import InvalidArgumentError
        from ..experiments.init_check import check_spec

        check = check_spec(RunSpec.from_toml(args.model))
        if check.problems:
            raise InvalidArgumentError(f"{args.model}: {check.problems[0]}")
        print(f"philc: {args.model}: {check.summary()}", file=sys.stderr)
    elif args.command == "init":
        from ..experiments.init_file import write_init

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
        from ..experiments.examples import copy_examples

        files = copy_examples(args.dir, force=args.force)
        print(f"philc: {len(files)} example files in {args.dir}", file=sys.stderr)
        print(f"philc run {args.dir / 'robots' / 'paper_arm.toml'}")
    elif args.command == "status":
        from ..experiments.status import status_text

        print(status_text(args.run_dir))
    else:
        files = runner.finish(args.run_dir, gifs=gifs)
        print(f"{len(files)} files written in {args.run_dir}")
    return 0

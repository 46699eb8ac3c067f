"""The ``philc`` command: parses arguments and dispatches to :mod:`philc.experiments.runner`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import __version__
from .errors import PhilcError, SimulationError

_PROBLEMS = ("tracking", "optimal", "rest-to-rest", "all")


def _periods(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer; got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer; got {n}")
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

    run = sub.add_parser(
        "run",
        help="run a TOML configuration",
        description="Run a configuration file into a run directory, then draw the figures and report.",
    )
    run.add_argument("config", type=Path, help="the TOML configuration")
    run.add_argument("--out", type=Path, help="the run directory (default: results/<name>)")
    run.add_argument(
        "--periods", type=_periods, help="number of periods (default: the configuration's)"
    )

    for p in (rp, run):
        p.add_argument(
            "--force",
            action="store_true",
            help="overwrite a run directory that already holds a run",
        )

    res = sub.add_parser(
        "resume",
        help="continue an interrupted run",
        description=(
            "Continue an interrupted run to its planned number of periods, bit-identical to an uninterrupted run."
        ),
    )
    res.add_argument("run_dir", type=Path)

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
    th.add_argument("--out", type=Path, default=Path("results") / "theorem3")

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
    return ap


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    args = _parser().parse_args(argv)
    from .experiments import runner  # imported here so that --help stays fast

    gifs = not getattr(args, "no_gifs", False)
    figures = not getattr(args, "no_figures", False)
    try:
        if args.command == "reproduce":
            done = runner.reproduce(
                args.problem,
                args.out,
                periods=args.periods,
                force=args.force,
                gifs=gifs,
                figures=figures,
            )
            for name, path in done.items():
                print(f"{name}: {path}/report.md")
        elif args.command == "run":
            from .config import load

            cfg = load(args.config)
            out = args.out or Path("results") / cfg["name"]
            runner.run_config(cfg, out, periods=args.periods, force=args.force)
            runner.finish(out, gifs=gifs, figures=figures)
            print(f"{out}/report.md")
        elif args.command == "compare":
            from .experiments.compare import compare, table

            out = args.out or Path("results") / (
                f"compare-{args.problem}" + ("-mismatch" if args.mismatch else "")
            )
            data = compare(args.problem, periods=args.periods, mismatch=args.mismatch, out=out)
            print(table(data))
            print(f"\n{out}/compare.json")
        elif args.command == "theorem3":
            from .experiments.theorem3 import table as th_table
            from .experiments.theorem3 import theorem3_study

            data = theorem3_study(periods=args.periods, out=args.out)
            print(th_table(data))
            print(f"\n{args.out}/theorem3.json")
        elif args.command == "resume":
            runner.resume_run(args.run_dir)
            runner.finish(args.run_dir, gifs=gifs, figures=figures)
            print(f"{args.run_dir}/report.md")
        else:
            files = runner.finish(args.run_dir, gifs=gifs)
            print(f"{len(files)} files written in {args.run_dir}")
    except SimulationError as exc:
        print(f"philc: the run stopped: {exc}\nEvery completed period is on disk.", file=sys.stderr)
        return 1
    except PhilcError as exc:
        print(f"philc: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

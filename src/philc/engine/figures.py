"""Figures written into run and sweep directories: every figure of a stored run into
``<run>/figures`` (PNG and PDF) and the arm GIFs; a sweep's figures into its folder.

:mod:`philc.plotting` draws (it returns Figures and image bytes and knows no directory);
this module reads the store and writes the files.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import plotting  # its functions load matplotlib on first use, not when a run starts
from ..config import RunSpec
from ..report import is_paper_problem
from ..store import RunStore, atomic_write_bytes

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["draw_run", "finish", "sweep_figures", "write_figure"]


def _save(fig: Figure, folder: Path, stem: str, written: list[Path]) -> None:
    for ext in ("png", "pdf"):
        path = folder / f"{stem}.{ext}"
        fig.savefig(path, dpi=150)
        written.append(path)
        # the layout of the first save holds for the second (same size): not computed again
        fig.set_layout_engine("none")


def arm_link_lengths(spec: RunSpec) -> tuple[float, ...] | None:
    """Link lengths to draw a planar arm with (the paper's arm: schematic unit links), or None
    for plants that are not planar serial arms."""
    if spec.plant.kind == "planar-arm":
        return tuple(spec.plant["lengths"])
    if spec.plant.kind == "two-link-arm" or spec.plant.get("file") == "paper-arm":
        return (1.0, 1.0)
    return None


def draw_run(
    run_dir: str | Path,
    *,
    gifs: bool = True,
    figures: bool = True,
    seconds: dict[str, float] | None = None,
) -> list[Path]:
    """(Re)draw the figures of the run in ``run_dir``; return the files written.

    ``figures`` / ``gifs``: draw the static figures (PNG and PDF) / the arm's animated GIFs.
    ``seconds``, if given, receives the wall time of the figures and of the GIFs.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "run"
    >>> spec = {"name": "d", "grid": {"dt": 0.01}, "cost": {"tracking": {}}, "scheduler": {"periods": 2}}
    >>> _ = philc.engine.runner.run_spec(spec, out, progress=False)
    >>> sorted(p.name for p in draw_run(out, gifs=False) if p.suffix == ".png")[:3]
    ['arm_snapshots.png', 'end_state.png', 'fig04_reference.png']
    """
    start = time.perf_counter()
    store = RunStore(run_dir)
    spec = store.read_spec()
    setup = store.setup()
    hist = store.load_history(setup.run_grid).history
    if not len(hist):
        return []
    hist.channels = tuple(spec.channel_names)
    folder = store.path / "figures"
    folder.mkdir(exist_ok=True)
    out: list[Path] = []
    if figures:
        _static_figures(spec, setup, hist, folder, out)
    drawn = time.perf_counter()
    if gifs:
        _gifs(spec, setup, hist, folder, out)
    if seconds is not None:
        seconds["figures"] = drawn - start if figures else 0.0
        seconds["GIFs"] = time.perf_counter() - drawn
    return out


def _arm_motion(spec: RunSpec, setup, hist):  # noqa: ANN001, ANN202
    """(link lengths, reference, time, last nominal period) for drawing the arm, or None."""
    lengths = arm_link_lengths(spec)
    if lengths is None or not hist.nominal:
        return None
    terms = {t.name: t for t in setup.cost.terms}
    ref = np.asarray(terms["tracking"].reference) if "tracking" in terms else None
    return lengths, ref, setup.grid.t, hist.nominal[-1]


def _gifs(spec: RunSpec, setup, hist, folder: Path, out: list[Path]) -> None:  # noqa: ANN001
    arm = _arm_motion(spec, setup, hist)
    if arm is None:
        return
    lengths, ref, t_period, last = arm
    for label, rec in (("first", hist.nominal[0]), ("last", last)):
        out.append(
            plotting.animate_arm(
                t_period,
                rec.y[: setup.grid.n_nodes],
                folder / f"arm_{label}_nominal.gif",
                reference=ref,
                link_lengths=lengths,
                title=f"{spec.name}: period {rec.index}",
            )
        )


def _static_figures(spec: RunSpec, setup, hist, folder: Path, out: list[Path]) -> None:  # noqa: ANN001
    names = spec.channel_names
    name = spec.name
    terms = {t.name: t for t in setup.cost.terms}
    n = len(hist)
    paper = is_paper_problem(spec)

    def fig(number: int) -> str:  # the paper's figure numbers, only for the paper's problems
        return f" (Fig. {number})" if paper else ""

    if "tracking" in terms:
        yd = np.asarray(terms["tracking"].reference)
        _save(
            plotting.plot_reference(
                setup.grid, yd, f"{name}: desired trajectory{fig(4)}", channels=names
            ),
            folder,
            "fig04_reference",
            out,
        )
        _save(
            plotting.plot_periods(hist, range(1, 9), f"{name}: periods 1-8{fig(5)}"),
            folder,
            "fig05_periods_1_8",
            out,
        )
        p = min(55, n)
        _save(
            plotting.plot_against_reference(
                hist, p, yd, f"{name}: period {p} against the reference{fig(6)}"
            ),
            folder,
            "fig06_period_vs_reference",
            out,
        )
        _save(plotting.plot_cost(hist, f"{name}: tracking cost{fig(7)}"), folder, "fig07_cost", out)
        _save(
            plotting.plot_delta_t(hist, f"{name}: excess time{fig(8)}"),
            folder,
            "fig08_delta_t",
            out,
        )
    if "via_points" in terms:
        vp = terms["via_points"]
        vps = spec.term("via_points")
        assert vps is not None  # the cost has the term
        for j, joint in enumerate(names):
            _save(
                plotting.plot_joint_periods(
                    hist, j, (1, 2, 5, 10, 100), f"{name}: {joint}{fig(9) if j == 0 else ''}"
                ),
                folder,
                f"fig09_joint{j + 1}",
                out,
            )
        _save(
            plotting.plot_cost(hist, f"{name}: cost{' (10)' if paper else ''}{fig(10)}"),
            folder,
            "fig10_cost",
            out,
        )
        _save(
            plotting.plot_delta_t(hist, f"{name}: excess time{fig(11)}"),
            folder,
            "fig11_delta_t",
            out,
        )
        _save(
            plotting.plot_via_points(
                hist,
                np.asarray(vp.window),
                np.asarray(vp.reference),
                f"{name}: last nominal period and via-point windows",
                times=vps["times"],
                channels=names,
            ),
            folder,
            "via_points",
            out,
        )
    if hist.final_input is not None:
        _save(
            plotting.plot_input(setup.run_grid, hist.final_input, f"{name}: learned input"),
            folder,
            "learned_input",
            out,
        )
    if spec.scheduler.kind == "repetitive":
        _save(
            plotting.plot_end_state(
                hist, spec.scheduler["b"], f"{name}: state at the end of each period"
            ),
            folder,
            "end_state",
            out,
        )
    arm = _arm_motion(spec, setup, hist)
    if arm is not None:
        lengths, ref, t_period, last = arm
        _save(
            plotting.plot_arm_snapshots(
                t_period,
                last.y[: setup.grid.n_nodes],
                reference=ref,
                link_lengths=lengths,
                title=f"{name}: period {last.index} (last nominal)",
            ),
            folder,
            "arm_snapshots",
            out,
        )


def write_figure(folder: str | Path, stem: str, images: dict[str, bytes]) -> list[Path]:
    """Write what ``philc.plotting.sweep.render_figure`` returned as
    ``folder/<stem>.<ext>`` (each atomically).

    Examples
    --------
    >>> import tempfile
    >>> [p.name for p in write_figure(tempfile.mkdtemp(), "demo", {"png": b"x", "pdf": b"y"})]
    ['demo.png', 'demo.pdf']
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext, data in images.items():
        path = folder / f"{stem}.{ext}"
        atomic_write_bytes(path, data)
        paths.append(path)
    return paths


def sweep_figures(ds, folder: str | Path) -> list[Path]:  # noqa: ANN001
    """Draw every figure of ``philc.plotting.sweep.figure_stems`` for the sweep dataset
    ``ds`` into ``folder`` as PNG and PDF. Returns the files written.

    Examples
    --------
    >>> import tempfile, xarray as xr
    >>> ds = xr.Dataset(
    ...     {"final_cost": ("gain", [1.0, 0.1, 0.01]), "delta_t_final": ("gain", [0.3, 0.1, 0.0])},
    ...     coords={"gain": [1.0, 2.0, 4.0]},
    ... )
    >>> sorted(p.name for p in sweep_figures(ds, tempfile.mkdtemp()))
    ['sweep_delta_t_final.pdf', 'sweep_delta_t_final.png', 'sweep_final_cost.pdf', 'sweep_final_cost.png']
    """
    from ..plotting.sweep import figure_stems, render_figure

    return [
        p for stem in figure_stems(ds) for p in write_figure(folder, stem, render_figure(ds, stem))
    ]


def finish(
    run_dir: str | Path,
    *,
    gifs: bool = True,
    figures: bool = True,
    seconds: dict[str, float] | None = None,
) -> list[Path]:
    """Draw the figures (unless ``figures`` is False) and write ``report.md``; return the files.

    ``seconds``, if given, receives the wall time of the figures, the GIFs and the report.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "run"
    >>> spec = {"name": "f", "grid": {"dt": 0.01}, "cost": {"tracking": {}}, "scheduler": {"periods": 2}}
    >>> _ = philc.engine.runner.run_spec(spec, out, progress=False)
    >>> [p.name for p in finish(out, figures=False)]
    ['report.md']
    """
    from ..report import write_report

    files = []
    if figures:  # matplotlib only when drawing
        files = draw_run(run_dir, gifs=gifs, seconds=seconds)
    t = time.perf_counter()
    report = write_report(run_dir)
    if seconds is not None:
        seconds["report"] = time.perf_counter() - t
    return [*files, report]

"""Draw every figure of a stored run into ``<run>/figures`` (PNG and PDF) and the arm GIFs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..spec import build
from ..store import RunStore
from .animation import animate_arm
from .figures import (
    plot_against_reference,
    plot_cost,
    plot_delta_t,
    plot_end_state,
    plot_input,
    plot_joint_periods,
    plot_periods,
    plot_reference,
    plot_via_points,
)

__all__ = ["draw_run"]


def _save(fig: Figure, folder: Path, stem: str, written: list[Path]) -> None:
    for ext in ("png", "pdf"):
        path = folder / f"{stem}.{ext}"
        fig.savefig(path, dpi=150)
        written.append(path)


def draw_run(run_dir: str | Path, *, gifs: bool = True) -> list[Path]:
    """(Re)draw the figures of the run in ``run_dir``; return the files written."""
    store = RunStore(run_dir)
    spec = store.read_spec()
    setup = build(spec)
    hist = store.load_history(setup.run_grid).history
    if not len(hist):
        return []
    names = spec.channel_names
    hist.channels = tuple(names)
    folder = store.path / "figures"
    folder.mkdir(exist_ok=True)
    out: list[Path] = []
    name = spec.name
    terms = {t.name: t for t in setup.cost.terms}
    n = len(hist)
    if "tracking" in terms:
        yd = np.asarray(terms["tracking"].reference)
        _save(
            plot_reference(setup.grid, yd, f"{name}: desired trajectory (Fig. 4)", channels=names),
            folder,
            "fig04_reference",
            out,
        )
        _save(
            plot_periods(hist, range(1, 9), f"{name}: periods 1-8 (Fig. 5)"),
            folder,
            "fig05_periods_1_8",
            out,
        )
        p = min(55, n)
        _save(
            plot_against_reference(
                hist, p, yd, f"{name}: period {p} against the reference (Fig. 6)"
            ),
            folder,
            "fig06_period_vs_reference",
            out,
        )
        _save(plot_cost(hist, f"{name}: tracking cost (Fig. 7)"), folder, "fig07_cost", out)
        _save(plot_delta_t(hist, f"{name}: excess time (Fig. 8)"), folder, "fig08_delta_t", out)
    if "via_points" in terms:
        vp = terms["via_points"]
        for j, joint in enumerate(names):
            fig9 = " (Fig. 9)" if j == 0 else ""
            _save(
                plot_joint_periods(hist, j, (1, 2, 5, 10, 100), f"{name}: {joint}{fig9}"),
                folder,
                f"fig09_joint{j + 1}",
                out,
            )
        _save(plot_cost(hist, f"{name}: cost (10) (Fig. 10)"), folder, "fig10_cost", out)
        _save(plot_delta_t(hist, f"{name}: excess time (Fig. 11)"), folder, "fig11_delta_t", out)
        _save(
            plot_via_points(
                hist,
                np.asarray(vp.window),
                np.asarray(vp.reference),
                f"{name}: last nominal period and via-point windows",
                times=spec.term("via_points")["times"],
                channels=names,
            ),
            folder,
            "via_points",
            out,
        )
    if hist.final_input is not None:
        _save(
            plot_input(setup.run_grid, hist.final_input, f"{name}: learned input"),
            folder,
            "learned_input",
            out,
        )
    if spec.scheduler.kind == "repetitive":
        _save(
            plot_end_state(hist, spec.scheduler["b"], f"{name}: state at the end of each period"),
            folder,
            "end_state",
            out,
        )
    arm_like = spec.plant.kind == "two-link-arm" or spec.plant.get("file") == "paper-arm"
    if gifs and arm_like and hist.nominal:
        ref = np.asarray(terms["tracking"].reference) if "tracking" in terms else None
        for label, rec in (("first", hist.nominal[0]), ("last", hist.nominal[-1])):
            out.append(
                animate_arm(
                    setup.grid.t,
                    rec.y,
                    folder / f"arm_{label}_nominal.gif",
                    reference=ref,
                    title=f"{name}: period {rec.index}",
                )
            )
    return out

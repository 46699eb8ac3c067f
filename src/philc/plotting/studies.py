"""Figures of the ready-made studies: a comparison of laws (:func:`philc.compare`) and the
Theorem 3 study, drawn from their results' data."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .figures import _axes

__all__ = ["plot_compare", "plot_theorem3"]


def plot_compare(data: dict, *, ax=None) -> Figure:  # noqa: ANN001
    """Cost of the nominal trials of every law of a comparison against the period."""
    fig, ax = _axes(ax, (7.0, 4.5))
    for r in data["laws"]:
        kinds = np.array(r["kinds"])
        idx = np.arange(1, len(kinds) + 1)[kinds == "nominal"]
        c = np.array(r["costs"])[kinds == "nominal"]
        ax.semilogy(idx, c, label=r["name"])
    if np.isfinite(data["optimum"]):
        ax.axhline(max(data["optimum"], 1e-300), color="k", ls=":", label="optimum")
    title = f"{data['problem']}: cost of the nominal trials"
    if data["mismatch"]:
        title += " (plant " + ", ".join(f"{k}x{v:g}" for k, v in data["mismatch"].items()) + ")"
    ax.set(xlabel="period (trials run)", ylabel=r"cost $\Gamma$", title=title)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    return fig


def plot_theorem3(data: dict, *, ax=None) -> Figure:  # noqa: ANN001
    r"""The settled excess time :math:`\Delta t_\infty(b)` against b, for both laws."""
    fig, ax = _axes(ax)
    b = [r["b"] for r in data["rows"]]
    ax.semilogx(
        b, [r["plain"]["delta_t_inf"] for r in data["rows"]], "o-", label="paper's law, no tail"
    )
    ax.semilogx(
        b,
        [r["lbfgs_tail"]["delta_t_inf"] for r in data["rows"]],
        "s-",
        label="L-BFGS + tail (T = 2 s)",
    )
    ax.set(
        xlabel="ball radius b",
        ylabel=r"$\Delta t_\infty(b)$ [s] (median of the last 10 nominal periods)",
        title=f"Theorem 3 study, {data.get('problem', 'rest-to-rest')}, {data['periods']} periods",
    )
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    return fig

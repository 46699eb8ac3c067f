"""Figures of learning runs (matplotlib, backend-independent ``Figure`` objects).

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot, so it works
under any backend and never opens a window; save it with ``fig.savefig(path)``.
Numbers of figures refer to the paper (Figs. 4–11).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..schedulers.history import History
from ..signals import TimeGrid

__all__ = [
    "new_figure",
    "plot_reference",
    "plot_periods",
    "plot_against_reference",
    "plot_cost",
    "plot_delta_t",
    "plot_joint_periods",
    "plot_via_points",
    "plot_input",
    "plot_end_state",
]

JOINTS = (r"$\theta_1$", r"$\theta_2$")


def new_figure(  # noqa: ANN201
    rows: int = 1,
    cols: int = 1,
    size: tuple[float, float] = (6.4, 4.0),
    layout: str | None = "constrained",
):
    """A Figure with an Agg canvas and its axes (squeezed like ``plt.subplots``)."""
    fig = Figure(figsize=size, layout=layout)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=True)
    return fig, axes


def _label(i: int, m: int) -> str:
    return JOINTS[i] if m == 2 else f"$y_{{{i + 1}}}$"


def plot_reference(
    grid: TimeGrid, yd: np.ndarray, title: str = "Desired trajectory (Fig. 4)"
) -> Figure:
    """The desired output of every channel against time."""
    fig, ax = new_figure()
    for i in range(yd.shape[1]):
        ax.plot(grid.t, yd[:, i], label=f"desired {_label(i, yd.shape[1])}")
    ax.set(xlabel="time [s]", ylabel="angle [rad]", title=title)
    ax.legend()
    ax.grid(alpha=0.3)
    return fig


def plot_periods(history: History, periods: Sequence[int], title: str) -> Figure:
    """Each output channel in the given periods (1-based), one panel per channel (Fig. 5)."""
    m = history.records[0].y.shape[1]
    fig, axes = new_figure(m, 1, (6.4, 2.4 * m + 0.6))
    axes = np.atleast_1d(axes)
    t = history.grid.t
    chosen = [p for p in periods if 1 <= p <= len(history)]
    for i, ax in enumerate(axes):
        for k, p in enumerate(chosen):
            rec = history.records[p - 1]
            shade = 0.25 + 0.75 * k / max(1, len(chosen) - 1)
            ax.plot(
                t,
                rec.y[:, i],
                color=(0.1, 0.3 * shade, shade),
                lw=1.2,
                ls="-" if rec.kind == "nominal" else "--",
                label=f"period {p} ({rec.kind})",
            )
        ax.set(ylabel=f"{_label(i, m)} [rad]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time within the period [s]")
    axes[0].set_title(title)
    axes[0].legend(fontsize=7, ncol=2)
    return fig


def plot_against_reference(history: History, period: int, yd: np.ndarray, title: str) -> Figure:
    """Output against the reference in one period (Fig. 6)."""
    rec = history.records[period - 1]
    m = rec.y.shape[1]
    fig, ax = new_figure()
    t = history.grid.t
    for i in range(m):
        (line,) = ax.plot(t, rec.y[:, i], label=f"{_label(i, m)}, period {period}")
        ax.plot(
            t, yd[:, i], ls="--", color=line.get_color(), alpha=0.7, label=f"desired {_label(i, m)}"
        )
    ax.set(xlabel="time within the period [s]", ylabel="angle [rad]", title=title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def plot_cost(history: History, title: str, optimum: float | None = None) -> Figure:
    """Cost against period on a log scale, nominal and probe trials told apart (Figs. 7, 10)."""
    fig, ax = new_figure()
    idx = np.array([r.index for r in history.records])
    cost = history.costs
    kinds = np.array(history.kinds)
    for kind, style in (
        ("nominal", dict(marker="o", ms=3, ls="-")),
        ("probe", dict(marker="x", ms=3, ls="none")),
    ):
        sel = kinds == kind
        if sel.any():
            ax.semilogy(idx[sel], cost[sel], label=f"{kind} trials", **style)
    if optimum is not None:
        ax.axhline(optimum, color="k", ls=":", label="optimum")
    ax.set(xlabel="period i", ylabel=r"cost $\Gamma$", title=title)
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    return fig


def plot_delta_t(history: History, title: str) -> Figure:
    r"""The excess time :math:`\Delta t(i)` and the full period :math:`L + \Delta t(i)` (Figs. 8, 11)."""
    fig, (a1, a2) = new_figure(2, 1, (6.4, 5.0))
    idx = [r.index for r in history.records]
    dt = history.delta_t
    L = history.grid.L
    a1.plot(idx, dt, marker=".", ms=3)
    a1.set(ylabel=r"$\Delta t(i)$ [s]", title=title)
    a2.plot(idx, L + dt, marker=".", ms=3, color="C1")
    a2.axhline(L, color="k", ls=":", label=f"L = {L:g} s")
    a2.set(xlabel="period i", ylabel=r"$L + \Delta t(i)$ [s]")
    a2.legend()
    for a in (a1, a2):
        a.grid(alpha=0.3)
    return fig


def plot_joint_periods(history: History, joint: int, periods: Sequence[int], title: str) -> Figure:
    """One joint in the given periods (Fig. 9: theta1 in periods 1, 2, 5, 10, 100)."""
    fig, ax = new_figure()
    t = history.grid.t
    m = history.records[0].y.shape[1]
    for p in periods:
        if 1 <= p <= len(history):
            rec = history.records[p - 1]
            ax.plot(t, rec.y[:, joint], label=f"period {p} ({rec.kind})")
    ax.set(xlabel="time within the period [s]", ylabel=f"{_label(joint, m)} [rad]", title=title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def plot_via_points(
    history: History, window: np.ndarray, reference: np.ndarray, title: str
) -> Figure:
    """Both joints of the last nominal period with the via-point windows shaded."""
    rec = history.nominal[-1]
    t = history.grid.t
    m = rec.y.shape[1]
    fig, ax = new_figure()
    inside = window > 0
    ax.fill_between(
        t,
        0,
        1,
        where=inside,
        transform=ax.get_xaxis_transform(),
        color="0.85",
        label="via-point windows F(t) = 1",
    )
    for i in range(m):
        (line,) = ax.plot(t, rec.y[:, i], label=f"{_label(i, m)}, period {rec.index}")
        pts = np.where(inside, reference[:, i], np.nan)
        ax.plot(t, pts, color=line.get_color(), lw=3, alpha=0.5, label=f"via-point {_label(i, m)}")
    ax.set(xlabel="time within the period [s]", ylabel="angle [rad]", title=title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def plot_input(grid: TimeGrid, u: np.ndarray, title: str) -> Figure:
    r"""The learned input :math:`\bar u` of every channel."""
    fig, ax = new_figure()
    for i in range(u.shape[1]):
        ax.plot(grid.t, u[:, i], label=rf"$\bar u_{{{i + 1}}}$")
    ax.set(xlabel="time within the period [s]", ylabel="torque [N m]", title=title)
    ax.legend()
    ax.grid(alpha=0.3)
    return fig


def plot_end_state(history: History, b: float, title: str) -> Figure:
    r"""The state at the end of each period, :math:`\|x(t_L)\|`, against the ball radius b."""
    fig, (a1, a2) = new_figure(2, 1, (6.4, 5.0))
    idx = [r.index for r in history.records]
    xe = np.array([np.linalg.norm(r.x_end) for r in history.records])
    floor = 1e-3 * b
    a1.semilogy(
        idx, np.maximum(xe, floor), marker=".", ms=3, label=r"$\|x(t_L(i))\|$ (floored at b/1000)"
    )
    a1.axhline(b, color="k", ls=":", label=f"b = {b:g}")
    a1.set(ylabel="norm of the state", title=title)
    a1.legend()
    a2.plot(idx, history.delta_t, marker=".", ms=3, color="C1")
    a2.set(xlabel="period i", ylabel=r"$\Delta t(i)$ [s]")
    for a in (a1, a2):
        a.grid(alpha=0.3, which="both")
    return fig

"""Figures of learning runs (matplotlib, backend-independent ``Figure`` objects).

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot, so it works
under any backend and never opens a window; save it with ``fig.savefig(path)``. Functions that
draw one panel take ``ax=`` to draw into an existing Axes (then the Axes' figure is returned).
Channel names come from the data (``History.channels``) or ``channels=``; numbers of figures
refer to the paper (Figs. 4–11).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal, Protocol

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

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


class HistoryLike(Protocol):
    """What these figures read of a learning run; :class:`philc.History` is one.

    A protocol rather than the class itself, so that ``History.plot`` can hand off to this
    module without the two importing each other.
    """

    @property
    def grid(self) -> TimeGrid: ...  # noqa: D102
    @property
    def records(self) -> Sequence[Any]: ...  # noqa: D102
    @property
    def channels(self) -> Sequence[str] | None: ...  # noqa: D102
    @property
    def costs(self) -> np.ndarray: ...  # noqa: D102
    @property
    def kinds(self) -> list[str]: ...  # noqa: D102
    @property
    def delta_t(self) -> np.ndarray: ...  # noqa: D102
    @property
    def nominal(self) -> Sequence[Any]: ...  # noqa: D102


def new_figure(  # noqa: ANN201
    rows: int = 1,
    cols: int = 1,
    size: tuple[float, float] = (6.4, 4.0),
    layout: Literal["constrained", "compressed", "tight"] | None = "constrained",
):
    """A Figure with an Agg canvas and its axes (squeezed like ``plt.subplots``)."""
    fig = Figure(figsize=size, layout=layout)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=True)
    return fig, axes


def _axes(ax, size: tuple[float, float] = (6.4, 4.0)):  # noqa: ANN001, ANN202
    if ax is None:
        return new_figure(size=size)
    return ax.figure, ax


def channel_labels(m: int, channels: Sequence[str] | None = None) -> list[str]:
    """Display names of m channels: the given names, else y1 ... ym."""
    if channels is not None and len(channels) == m:
        return [str(c) for c in channels]
    return [f"$y_{{{i + 1}}}$" for i in range(m)]


def _names(history: HistoryLike, channels: Sequence[str] | None) -> list[str]:
    m = history.records[0].y.shape[1]
    return channel_labels(m, channels if channels is not None else history.channels)


def _nominal_at(history: HistoryLike, period: int):  # noqa: ANN202
    """The last nominal trial at or before ``period`` (the input the law stood at)."""
    recs = [r for r in history.records[:period] if r.kind == "nominal"]
    return recs[-1] if recs else history.records[period - 1]


def plot_reference(
    grid: TimeGrid,
    yd: np.ndarray,
    title: str = "Desired trajectory (Fig. 4)",
    *,
    channels: Sequence[str] | None = None,
    ax=None,  # noqa: ANN001
) -> Figure:
    """The desired output of every channel against time.

    Examples
    --------
    >>> grid = philc.TimeGrid(L=4.0, dt=0.01)
    >>> fig = plot_reference(grid, philc.experiments.tracking_reference(grid.t))
    >>> len(fig.axes[0].lines)
    2
    """
    fig, ax = _axes(ax)
    names = channel_labels(yd.shape[1], channels)
    for i in range(yd.shape[1]):
        ax.plot(grid.t, yd[:, i], label=f"desired {names[i]}")
    ax.set(xlabel="time [s]", ylabel="output", title=title)
    ax.legend()
    ax.grid(alpha=0.3)
    return fig


def plot_periods(
    history: HistoryLike,
    periods: Sequence[int],
    title: str,
    *,
    channels: Sequence[str] | None = None,
) -> Figure:
    """Each output channel in the given periods (1-based), one panel per channel (Fig. 5).

    Periods are coloured along a sequential colour map (early: dark, late: light); probe
    trials are dashed.

    Examples
    --------
    >>> problem = philc.experiments.tracking_problem(dt=0.01)
    >>> history = problem.run(6)
    >>> fig = plot_periods(history, [1, 3, 5], "periods 1, 3, 5")
    >>> len(fig.axes)
    2
    """
    names = _names(history, channels)
    m = len(names)
    fig, axes = new_figure(m, 1, (6.4, 2.2 * m + 0.8))
    axes = np.atleast_1d(axes)
    t = history.grid.t
    chosen = [p for p in periods if 1 <= p <= len(history.records)]
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    for i, ax in enumerate(axes):
        for k, p in enumerate(chosen):
            rec = history.records[p - 1]
            ax.plot(
                t,
                rec.y[:, i],
                color=cmap(0.9 * k / max(1, len(chosen) - 1)),
                lw=1.2,
                ls="-" if rec.kind == "nominal" else "--",
                label=f"period {p} ({rec.kind})",
            )
        ax.set(ylabel=names[i])
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time within the period [s]")
    axes[0].set_title(title)
    axes[0].legend(fontsize=7, ncol=2)
    return fig


def plot_against_reference(
    history: HistoryLike,
    period: int,
    yd: np.ndarray,
    title: str,
    *,
    channels: Sequence[str] | None = None,
    ax=None,  # noqa: ANN001
) -> Figure:
    """Output against the reference in one period (Fig. 6).

    Examples
    --------
    >>> problem = philc.experiments.tracking_problem(dt=0.01)
    >>> history = problem.run(6)
    >>> fig = plot_against_reference(history, 5, problem.cost.terms[0].reference, "period 5")
    >>> len(fig.axes)
    1
    """
    rec = history.records[period - 1]
    names = _names(history, channels)
    fig, ax = _axes(ax)
    t = history.grid.t
    n = min(t.size, yd.shape[0])
    for i, name in enumerate(names):
        (line,) = ax.plot(t, rec.y[:, i], label=f"{name}, period {period} ({rec.kind})")
        ax.plot(
            t[:n], yd[:n, i], ls="--", color=line.get_color(), alpha=0.7, label=f"desired {name}"
        )
    ax.set(xlabel="time within the period [s]", ylabel="output", title=title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def plot_cost(
    history: HistoryLike,
    title: str,
    optimum: float | None = None,
    *,
    ax=None,  # noqa: ANN001
) -> Figure:
    """Cost against period on a log scale, by trial kind (Figs. 7, 10).

    Examples
    --------
    >>> problem = philc.experiments.tracking_problem(dt=0.01)
    >>> history = problem.run(6)
    >>> fig = plot_cost(history, "tracking cost")
    >>> fig.axes[0].get_yscale()
    'log'
    """
    fig, ax = _axes(ax)
    idx = np.array([r.index for r in history.records])
    cost = history.costs
    kinds = np.array(history.kinds)
    for kind, style in (
        ("nominal", dict(marker="o", ms=3, ls="-")),
        ("probe", dict(marker="x", ms=3, ls="none")),
        ("rejected", dict(marker="v", ms=4, ls="none", color="C3")),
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


def plot_delta_t(history: HistoryLike, title: str) -> Figure:
    r"""The excess time :math:`\Delta t(i)` and the full period :math:`L + \Delta t(i)` (Figs. 8, 11).

    Examples
    --------
    >>> problem = philc.experiments.tracking_problem(dt=0.01)
    >>> history = problem.run(6)
    >>> fig = plot_delta_t(history, "excess time")
    >>> len(fig.axes[0].lines) >= 1
    True
    """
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


def plot_joint_periods(
    history: HistoryLike,
    joint: int,
    periods: Sequence[int],
    title: str,
    *,
    channels: Sequence[str] | None = None,
    ax=None,  # noqa: ANN001
) -> Figure:
    """One channel in the given periods (Fig. 9: θ1 in periods 1, 2, 5, 10, 100).

    For each period the nominal trial at or before it is drawn (the input the law stood at),
    so a probe period shows the output of the nominal input instead.

    Examples
    --------
    >>> problem = philc.experiments.tracking_problem(dt=0.01)
    >>> history = problem.run(6)
    >>> fig = plot_joint_periods(history, 0, [1, 3, 5], "joint 1")
    >>> len(fig.axes[0].lines)
    3
    """
    fig, ax = _axes(ax)
    t = history.grid.t
    names = _names(history, channels)
    for p in periods:
        if 1 <= p <= len(history.records):
            rec = _nominal_at(history, p)
            ax.plot(t, rec.y[:, joint], label=f"period {rec.index}")
    ax.set(xlabel="time within the period [s]", ylabel=names[joint], title=title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def plot_via_points(
    history: HistoryLike,
    window: np.ndarray,
    reference: np.ndarray,
    title: str,
    *,
    times: Sequence[float] | None = None,
    channels: Sequence[str] | None = None,
    ax=None,  # noqa: ANN001
) -> Figure:
    """Every channel of the last nominal period, the via-point windows shaded and the targets
    drawn on top (at ``times``; the windows' centres when not given).

    Examples
    --------
    >>> problem = philc.experiments.optimal_problem(dt=0.01)
    >>> history = problem.run(4)
    >>> vp = problem.cost.terms[0]
    >>> fig = plot_via_points(history, np.asarray(vp.window), np.asarray(vp.reference), "via points")
    >>> len(fig.axes)
    1
    """
    rec = history.nominal[-1]
    t = history.grid.t
    n = window.size
    names = _names(history, channels)
    fig, ax = _axes(ax)
    inside = window > 0
    ax.fill_between(
        t[:n],
        0,
        1,
        where=inside,
        transform=ax.get_xaxis_transform(),
        color="0.88",
        label="via-point windows F(t) = 1",
    )
    if times is not None:
        centres = [int(np.argmin(np.abs(t[:n] - ti))) for ti in times]
    else:
        idx = np.flatnonzero(inside)
        centres = [
            int(np.mean(g)) for g in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if g.size
        ]
    for i, name in enumerate(names):
        (line,) = ax.plot(t, rec.y[:, i], label=f"{name}, period {rec.index}")
        ax.plot(
            t[centres],
            reference[centres, i],
            ls="none",
            marker="D",
            ms=7,
            mfc="white",
            mec=line.get_color(),
            mew=2,
            zorder=5,
            label=f"target {name}",
        )
    ax.set(xlabel="time within the period [s]", ylabel="output", title=title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def plot_input(
    grid: TimeGrid,
    u: np.ndarray,
    title: str,
    *,
    ax=None,  # noqa: ANN001
) -> Figure:
    r"""The learned input :math:`\bar u` of every channel.

    Examples
    --------
    >>> grid = philc.TimeGrid(L=1.0, dt=0.01)
    >>> fig = plot_input(grid, np.stack([np.sin(grid.t), np.cos(grid.t)], 1), "u")
    >>> len(fig.axes[0].lines)
    2
    """
    fig, ax = _axes(ax)
    n = min(grid.n_nodes, u.shape[0])
    for i in range(u.shape[1]):
        ax.plot(grid.t[:n], u[:n, i], label=rf"$\bar u_{{{i + 1}}}$")
    ax.set(xlabel="time within the period [s]", ylabel="input", title=title)
    ax.legend()
    ax.grid(alpha=0.3)
    return fig


def plot_end_state(history: HistoryLike, b: float, title: str) -> Figure:
    r"""The state at the end of each period, :math:`\|x(t_L)\|`, against the ball radius b.

    Examples
    --------
    >>> problem = philc.experiments.tracking_problem(dt=0.01)
    >>> history = problem.run(6)
    >>> fig = plot_end_state(history, problem.b, "end of each period")
    >>> len(fig.axes)
    2
    """
    fig, (a1, a2) = new_figure(2, 1, (6.4, 5.0))
    idx = [r.index for r in history.records]
    xe = np.array([np.nan if r.x_end is None else np.linalg.norm(r.x_end) for r in history.records])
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

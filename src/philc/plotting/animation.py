"""An animated GIF of the two-link arm in the plane (matplotlib + Pillow)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter

from .figures import new_figure

__all__ = ["animate_arm"]


def animate_arm(
    t: np.ndarray,
    q: np.ndarray,
    path: str | Path,
    *,
    reference: np.ndarray | None = None,
    link_lengths: tuple[float, float] = (1.0, 1.0),
    fps: int = 15,
    title: str = "",
) -> Path:
    r"""Write a GIF of the arm with joint angles ``q`` (K, 2) at times ``t`` (K,).

    The links are drawn with ``link_lengths`` (schematic: the paper gives only the inertia
    parameters b1..b3). Elbow at :math:`l_1(\cos\theta_1, \sin\theta_1)`, tip at the elbow plus
    :math:`l_2(\cos(\theta_1+\theta_2), \sin(\theta_1+\theta_2))`. A reference, if given, is drawn
    as a faint arm.
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    step = max(1, int(round(1.0 / (fps * (t[1] - t[0])))))
    frames = np.arange(0, t.size, step)
    l1, l2 = link_lengths

    def points(qq: np.ndarray) -> tuple[list[float], list[float]]:
        e = (l1 * np.cos(qq[0]), l1 * np.sin(qq[0]))
        tip = (e[0] + l2 * np.cos(qq[0] + qq[1]), e[1] + l2 * np.sin(qq[0] + qq[1]))
        return [0.0, e[0], tip[0]], [0.0, e[1], tip[1]]

    # a fixed layout: a layout engine would re-measure every text on every frame
    fig, ax = new_figure(size=(4.0, 4.0), layout=None)
    fig.subplots_adjust(left=0.16, right=0.97, bottom=0.12, top=0.92)
    reach = l1 + l2
    ax.set(
        xlim=(-reach * 1.05, reach * 1.05),
        ylim=(-reach * 1.05, reach * 1.05),
        aspect="equal",
        xlabel="x [m]",
        ylabel="y [m]",
        title=title,
    )
    ax.grid(alpha=0.3)
    ref_line = (
        ax.plot([], [], "o-", color="0.75", lw=3, label="reference")[0]
        if reference is not None
        else None
    )
    arm_line = ax.plot([], [], "o-", color="C0", lw=3, label="arm")[0]
    text = ax.text(0.02, 0.95, "", transform=ax.transAxes)
    ax.legend(loc="lower left", fontsize=7)

    def draw(k: int):  # noqa: ANN202
        arm_line.set_data(*points(q[k]))
        if ref_line is not None:
            ref_line.set_data(*points(reference[k]))
        text.set_text(f"t = {t[k]:.2f} s")
        return (arm_line, text)

    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    out = Path(path)
    anim.save(out, writer=PillowWriter(fps=fps), dpi=80)
    return out

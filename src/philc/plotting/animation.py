r"""Planar arms in the plane: an animated GIF and a stick-figure snapshot (matplotlib + Pillow).

Joint angles are relative (as in :class:`~philc.systems.PlanarArm`): joint k of link i sits at
:math:`\sum_{a<i} l_a (\cos\varphi_a, \sin\varphi_a)` with :math:`\varphi = \text{cumsum}(q)`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .figures import new_figure

__all__ = ["animate_arm", "arm_points", "plot_arm_snapshots"]


def arm_points(q: np.ndarray, link_lengths: Sequence[float]) -> np.ndarray:
    """Base, joint and tip positions for angles ``q`` (..., n): shape (..., n + 1, 2).

    Examples
    --------
    >>> arm_points(np.array([[0.0, np.pi / 2]]), (1.0, 1.0)).round(12)   # base, elbow, tip
    array([[[0., 0.],
            [1., 0.],
            [1., 1.]]])
    """
    qa = np.asarray(q, dtype=float)
    lengths = np.asarray(link_lengths, dtype=float)
    if qa.shape[-1] != lengths.size:
        raise ValueError(
            f"`q` has {qa.shape[-1]} joints but {lengths.size} link lengths were given"
        )
    phi = np.cumsum(qa, axis=-1)
    steps = np.stack([np.cos(phi), np.sin(phi)], -1) * lengths[:, None]
    zero = np.zeros((*qa.shape[:-1], 1, 2))
    return np.concatenate([zero, np.cumsum(steps, axis=-2)], axis=-2)


def _frame(ax, reach: float, title: str) -> None:  # noqa: ANN001
    ax.set(
        xlim=(-reach * 1.05, reach * 1.05),
        ylim=(-reach * 1.05, reach * 1.05),
        aspect="equal",
        xlabel="x [m]",
        ylabel="y [m]",
        title=title,
    )
    ax.grid(alpha=0.3)


def animate_arm(
    t: np.ndarray,
    q: np.ndarray,
    path: str | Path,
    *,
    reference: np.ndarray | None = None,
    link_lengths: Sequence[float] = (1.0, 1.0),
    fps: int = 15,
    title: str = "",
) -> Path:
    r"""Write a GIF of the arm with joint angles ``q`` (K, n) at times ``t`` (K,).

    ``link_lengths`` (n,) draw the links (for the paper's arm, schematic unit lengths: the
    paper gives only the inertia parameters b1..b3). A reference, if given, is a faint arm.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> q = np.stack([t, -t], axis=1)
    >>> gif = animate_arm(t, q, pathlib.Path(tempfile.mkdtemp()) / "arm.gif", fps=5)
    >>> gif.suffix, gif.stat().st_size > 1000
    ('.gif', True)
    """
    from PIL import Image

    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    step = max(1, int(round(1.0 / (fps * (t[1] - t[0])))))
    frames = np.arange(0, t.size, step)
    pts = arm_points(q, link_lengths)
    ref = None if reference is None else arm_points(reference, link_lengths)
    # a fixed layout: a layout engine would re-measure every text on every frame
    fig, ax = new_figure(size=(4.0, 4.0), layout=None)
    fig.set_dpi(80)
    fig.subplots_adjust(left=0.16, right=0.97, bottom=0.12, top=0.92)
    _frame(ax, float(np.sum(link_lengths)), title)
    ref_line = (
        ax.plot([], [], "o-", color="0.75", lw=3, label="reference")[0] if ref is not None else None
    )
    arm_line = ax.plot([], [], "o-", color="C0", lw=3, label="arm")[0]
    text = ax.text(0.02, 0.95, "", transform=ax.transAxes)
    ax.legend(loc="lower left", fontsize=7)
    moving = [a for a in (ref_line, arm_line, text) if a is not None]
    for a in moving:
        a.set_animated(True)  # left out of the background
    # blitting: the axes, ticks, labels and legend are drawn once; each frame restores that
    # background and draws only the arms and the time (a full redraw per frame is 10x slower)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for k in frames:
        canvas.restore_region(background)
        arm_line.set_data(pts[k, :, 0], pts[k, :, 1])
        if ref_line is not None and ref is not None:
            ref_line.set_data(ref[k, :, 0], ref[k, :, 1])
        text.set_text(f"t = {t[k]:.2f} s")
        for a in moving:
            ax.draw_artist(a)
        rgb = np.asarray(canvas.buffer_rgba())[..., :3]
        # a palette per frame by fast octree: a median-cut palette per frame would take most
        # of a GIF's time
        images.append(Image.fromarray(rgb).quantize(256, method=Image.Quantize.FASTOCTREE))
    out = Path(path)
    images[0].save(out, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    return out


def plot_arm_snapshots(
    t: np.ndarray,
    q: np.ndarray,
    *,
    reference: np.ndarray | None = None,
    link_lengths: Sequence[float] = (1.0, 1.0),
    count: int = 9,
    title: str = "",
    ax=None,  # noqa: ANN001
) -> Figure:
    """The arm at ``count`` instants of a period, overlaid (dark: early, light: late), with
    the tip's path; the reference's tip path dashed (like the paper's arm drawings).

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> fig = plot_arm_snapshots(t, np.stack([t, -t], axis=1), count=4)
    >>> len(fig.axes)
    1
    """
    from matplotlib import colormaps

    from .figures import _axes

    fig, ax = _axes(ax, (4.8, 4.8))
    pts = arm_points(q, link_lengths)
    _frame(ax, float(np.sum(link_lengths)), title)
    cmap = colormaps["viridis"]
    picks = np.linspace(0, len(t) - 1, count).round().astype(int)
    for k, i in enumerate(picks):
        c = cmap(0.9 * k / max(1, count - 1))
        ax.plot(pts[i, :, 0], pts[i, :, 1], "o-", color=c, lw=2, ms=3, label=f"t = {t[i]:.2f} s")
    ax.plot(pts[:, -1, 0], pts[:, -1, 1], color="C3", lw=1, label="tip path")
    if reference is not None:
        ref = arm_points(reference, link_lengths)
        ax.plot(ref[:, -1, 0], ref[:, -1, 1], "--", color="0.4", lw=1, label="reference tip path")
    ax.plot([0], [0], "ks", ms=6)
    ax.legend(fontsize=6, loc="lower left", ncol=2)
    return fig

"""Figures of a sweep's dataset: lines over one axis, heat maps over two, robustness curves."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "plot_sweep",
    "plot_robustness",
    "figure_stems",
    "render_figure",
]

_LOG = {"final_cost", "best_cost", "first_cost", "ratio"}
_SWEEP_VARS = ("final_cost", "delta_t_final")
_FORMATS = ("png", "pdf")


def _reduce(da, keep: list[str]):  # noqa: ANN001, ANN202 - median over the other dimensions
    other = [d for d in da.dims if d not in keep]
    return da.median(other) if other else da


def plot_sweep(ds, var: str = "final_cost", *, ax=None) -> Figure:  # noqa: ANN001
    """``var`` against the sweep's axes: a line for one axis, a heat map for two (medians over
    samples and any further axes)."""
    from .figures import _axes

    axes = [d for d in ds[var].dims if d != "sample"]
    fig, ax = _axes(ax)
    da = ds[var]
    if len(axes) <= 1:
        dim = axes[0] if axes else None
        y = _reduce(da, [dim] if dim else [])
        x = np.arange(y.size) if dim is None else ds[dim].values
        numeric = np.issubdtype(np.asarray(x).dtype, np.number)
        xs = x if numeric else np.arange(len(x))
        ax.plot(xs, np.atleast_1d(y.values), "o-")
        if not numeric:
            ax.set_xticks(xs, [str(v) for v in x], rotation=20)
        ax.set(xlabel=dim or "", ylabel=var)
        if var in _LOG:
            ax.set_yscale("log")
    else:
        a, b = axes[:2]
        z = _reduce(da, [a, b]).transpose(a, b).values
        shown = np.log10(z) if var in _LOG else z
        im = ax.imshow(shown, origin="lower", aspect="auto", cmap="viridis")
        ax.set_yticks(range(len(ds[a])), [str(v) for v in ds[a].values])
        ax.set_xticks(range(len(ds[b])), [str(v) for v in ds[b].values], rotation=20)
        ax.set(ylabel=a, xlabel=b)
        for i in range(z.shape[0]):
            for j in range(z.shape[1]):
                ax.text(j, i, f"{z[i, j]:.3g}", ha="center", va="center", color="w", fontsize=7)
        fig.colorbar(im, ax=ax, label=f"log10 {var}" if var in _LOG else var)
    ax.set_title(f"{var} ({'median over samples' if 'sample' in da.dims else 'per point'})")
    return fig


def plot_robustness(
    ds, *, by: str = "law.kind", size: str = "mismatch", threshold: float = 1e-2
) -> Figure:  # noqa: ANN001
    """Per ``by`` value, against the mismatch size: the fraction of random plants whose cost
    fell below ``threshold`` × the first, the fraction of runs that ended early (a rising-cost
    stop, a refused configuration or a failed simulation), and the median final cost with the
    10-90 % range of the plants."""
    from .figures import new_figure

    fig, (top, middle, bottom) = new_figure(3, 1, (6.4, 8.4))
    ratio = ds["final_cost"] / ds["first_cost"]
    x = ds[size].values
    for value in ds[by].values:
        r = ratio.sel({by: value})
        top.plot(x, (r <= threshold).mean("sample").values, "o-", label=str(value))
        stopped = (ds["error"].sel({by: value}) != "").mean("sample")
        middle.plot(x, stopped.values, "o-", label=str(value))
        final = ds["final_cost"].sel({by: value})
        (line,) = bottom.plot(x, final.median("sample").values, "o-", label=str(value))
        lo, hi = (final.quantile(q, "sample", skipna=True).values for q in (0.1, 0.9))
        bottom.fill_between(x, lo, hi, color=line.get_color(), alpha=0.15, linewidth=0)
    top.set(ylabel=f"fraction with cost ≤ {threshold:g} × first", ylim=(-0.05, 1.05))
    middle.set(ylabel="fraction ended early", ylim=(-0.02, None))
    bottom.set(
        xlabel=f"{size} (relative half-width of the parameter errors)",
        ylabel="final cost: median, 10-90 %",
        yscale="log",
    )
    top.legend(fontsize=7)
    for a in (top, middle, bottom):
        a.grid(alpha=0.3)
    return fig


def figure_stems(ds) -> list[str]:  # noqa: ANN001
    """The figures of a sweep dataset ``ds`` (:func:`philc.engine.figures.sweep_figures` writes them): final cost and Δt∞ against the
    axes, and robustness curves when the sweep has a mismatch axis, samples and one more axis."""
    stems = [f"sweep_{v}" for v in _SWEEP_VARS]
    axes = [d for d in ds.dims if d != "sample"]
    if "mismatch" in ds.dims and "sample" in ds.dims and len(axes) == 2:
        stems.append("robustness")
    return stems


def render_figure(ds, stem: str) -> dict[str, bytes]:  # noqa: ANN001
    """One figure of :func:`figure_stems` as ``{"png": …, "pdf": …}`` (150 dpi)."""
    import io

    if stem == "robustness":
        by = next(d for d in ds.dims if d not in ("sample", "mismatch"))
        fig = plot_robustness(ds, by=by)
    elif stem.startswith("sweep_") and stem[len("sweep_") :] in _SWEEP_VARS:
        fig = plot_sweep(ds, stem[len("sweep_") :])
    else:
        raise ValueError(f"stem: expected one of {figure_stems(ds)}; got {stem!r}")
    out = {}
    for ext in _FORMATS:
        buf = io.BytesIO()
        fig.savefig(buf, format=ext, dpi=150)
        out[ext] = buf.getvalue()
    return out

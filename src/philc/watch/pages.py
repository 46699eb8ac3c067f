"""The Bokeh documents of ``philc watch``: one page for a run, one for a sweep.

Each browser session gets its own document; every ``REFRESH_MS`` it compares the feed's
``version`` with what it has shown and streams only what is new (a committed period adds one
point to the cost plot). The models the tests read have names: ``progress`` (the Div with
"period N of M"), ``cost_<kind>`` (the cost sources per trial kind), ``sweep_counts``.
"""

from __future__ import annotations

import html
import json
from typing import Any

import numpy as np
from bokeh.document import Document
from bokeh.layouts import column, row
from bokeh.models import (
    ColumnDataSource,
    DataTable,
    Div,
    HTMLTemplateFormatter,
    Legend,
    ScientificFormatter,
    Span,
    TableColumn,
)
from bokeh.palettes import Category10_10
from bokeh.plotting import figure

from .feed import RunFeed, SweepFeed

__all__ = ["run_page", "sweep_page", "REFRESH_MS"]

#: How often a page looks for news (ms); the server polls the directory at the same pace.
REFRESH_MS = 250

#: The per-joint panels join the page this long after it is served (ms): the header and the
#: cost plot render first.
PANELS_MS = 300

#: Marker and colour of each trial kind on the cost plot.
KINDS = {
    "nominal": ("circle", "#1f77b4"),
    "probe": ("triangle", "#7f7f7f"),
    "rejected": ("x", "#d62728"),
    "unsafe": ("square", "#000000"),
}


def _finite(x: Any) -> float:
    return float(x) if x is not None and np.isfinite(x) else float("nan")


def _header(feed: RunFeed) -> str:
    noise = feed.history.noise
    parts = [
        f"<b>{html.escape(feed.spec.name)}</b> · {html.escape(feed.status)} · "
        f"{html.escape(feed.progress_text())}"
    ]
    if noise is not None:
        std = ", ".join(f"{s:.3g}" for s in np.atleast_1d(noise.std))
        parts.append(f"noise σ = [{std}] ({noise.source}), floor {noise.floor:.3g}")
    learned = feed.history.learned
    if learned is not None:
        text = f"learned input: cost {learned.cost:.4g} (period {learned.index})"
        if learned.true_cost is not None:
            text += f", noise-free {learned.true_cost:.4g}"
        parts.append(text)
    if feed.binding_floor:
        parts.append(html.escape(feed.binding_floor))
    return "<br>".join(parts)


def _signal_figure(title: str, x_label: str, height: int = 180):  # noqa: ANN202 - a figure
    fig = figure(
        title=title,
        height=height,
        sizing_mode="stretch_width",
        x_axis_label=x_label,
        tools="box_zoom,reset",
    )
    fig.toolbar.logo = None
    return fig


def _joint_panels(feed: RunFeed, out_src, ref_src, in_src) -> tuple[list, list]:  # noqa: ANN001
    """One output panel (latest nominal trial and reference) and one input panel (with its
    limits) per channel."""
    outputs, inputs = [], []
    tail = feed.grid.t[-1] > feed.L * (1 + 1e-9)
    for c, name in enumerate(feed.channels):
        colour = Category10_10[c % 10]
        f = _signal_figure(
            f"output {name}: latest nominal trial (solid), reference (dashed)", "t [s]"
        )
        f.line("t", f"y{c}", source=out_src, color=colour, line_width=1.5)
        f.line("t", f"r{c}", source=ref_src, color="black", line_dash="dashed")
        if tail:  # where the period ends and the observation tail begins
            f.add_layout(Span(location=feed.L, dimension="height", line_color="#bbbbbb"))
        outputs.append(f)
        limit = "" if feed.limits is None else f" (limits ±{float(feed.limits[c]):.4g}, dotted)"
        g = _signal_figure(f"input {name}{limit}", "t [s]")
        g.line("t", f"u{c}", source=in_src, color=colour, line_width=1.5)
        if feed.limits is not None:
            for sign in (1, -1):
                g.add_layout(
                    Span(
                        location=sign * float(feed.limits[c]),
                        dimension="width",
                        line_color="#d62728",
                        line_dash="dotted",
                    )
                )
        inputs.append(g)
    return outputs, inputs


def run_page(feed: RunFeed, doc: Document) -> None:
    """Fill ``doc`` with the live view of a run (module docstring)."""
    progress = Div(text=_header(feed), name="progress", sizing_mode="stretch_width")
    cost = figure(
        title="cost per period",
        y_axis_type="log",
        height=320,
        sizing_mode="stretch_width",
        x_axis_label="period i",
        y_axis_label="Γ",
        tools="pan,box_zoom,wheel_zoom,reset,save",
    )
    cost.toolbar.logo = None
    sources = {k: ColumnDataSource({"i": [], "cost": []}, name=f"cost_{k}") for k in KINDS}
    legend = []
    for kind, (marker, colour) in KINDS.items():
        glyph = cost.scatter("i", "cost", source=sources[kind], marker=marker, color=colour, size=6)
        legend.append((kind, [glyph]))
    true_src = ColumnDataSource({"i": [], "cost": []}, name="cost_true")
    legend.append(
        ("noise-free", [cost.line("i", "cost", source=true_src, color="#2ca02c", line_width=1.5)])
    )
    cost.add_layout(Legend(items=legend, click_policy="hide"), "right")
    floor = Span(dimension="width", line_dash="dashed", line_color="#9467bd", visible=False)
    cost.add_layout(floor)

    wait = _signal_figure("waiting time Δt(i) after each period", "period i", 200)
    wait_src = ColumnDataSource({"i": [], "dt": []}, name="delta_t")
    wait.scatter("i", "dt", source=wait_src, size=5, color="#ff7f0e")
    wait.yaxis.axis_label = "Δt [s]"

    t = feed.grid.t
    m = len(feed.channels)
    out_src = ColumnDataSource({"t": t, **{f"y{c}": np.full(t.size, np.nan) for c in range(m)}})
    ref = feed.reference
    ref_src = ColumnDataSource(
        {
            "t": t,
            **{
                f"r{c}": (ref[:, c] if ref is not None else np.full(t.size, np.nan))
                for c in range(m)
            },
        }
    )
    in_src = ColumnDataSource({"t": t, **{f"u{c}": np.full(t.size, np.nan) for c in range(m)}})
    saturation = Div(text="", name="saturation")

    shown: dict[str, Any] = {"n": 0, "version": -1, "latest": None}

    def refresh() -> None:
        if feed.version == shown["version"]:
            return
        with feed.lock:  # the poller appends from its own thread: show one consistent state
            _refresh()

    def _refresh() -> None:
        shown["version"] = feed.version
        records = feed.history.records
        new = records[shown["n"] :]
        shown["n"] = len(records)
        for kind in KINDS:
            batch = [r for r in new if r.kind == kind]
            if batch:
                sources[kind].stream(
                    {"i": [r.index for r in batch], "cost": [r.cost for r in batch]}
                )
        true = [r for r in new if r.kind == "nominal" and r.true_cost is not None]
        if true:
            true_src.stream({"i": [r.index for r in true], "cost": [r.true_cost for r in true]})
        if new:
            wait_src.stream({"i": [r.index for r in new], "dt": [_finite(r.delta_t) for r in new]})
        noise = feed.history.noise
        costs = [r.cost for r in records if r.cost > 0]
        if noise is not None and costs and noise.floor >= 1e-3 * min(costs):
            floor.location, floor.visible = float(noise.floor), True
        learned = feed.history.learned
        if learned is not None and learned is not shown["latest"] and learned.y is not None:
            shown["latest"] = learned
            out_src.data = {"t": t, **{f"y{c}": learned.y[:, c] for c in range(m)}}
            in_src.data = {"t": t, **{f"u{c}": learned.u[:, c] for c in range(m)}}
            sat = learned.saturated
            clipped = 0 if sat is None else int(np.sum(sat))
            saturation.text = f"period {learned.index}: {clipped} saturated input samples" + (
                f" ({', '.join(f'{n}: {int(k)}' for n, k in zip(feed.channels, sat, strict=False))})"
                if sat is not None
                else ""
            )
        progress.text = _header(feed)

    refresh()
    page = column(progress, cost, wait, sizing_mode="stretch_width")
    doc.add_root(page)
    doc.title = f"philc watch · {feed.spec.name}"
    doc.add_periodic_callback(refresh, REFRESH_MS)

    def panels() -> None:  # after the first render: the per-joint panels are most of the page
        outputs, inputs = _joint_panels(feed, out_src, ref_src, in_src)
        page.children = [
            *page.children,
            saturation,
            row(
                column(*outputs, sizing_mode="stretch_width"),
                column(*inputs, sizing_mode="stretch_width"),
                sizing_mode="stretch_width",
            ),
        ]

    doc.add_timeout_callback(panels, PANELS_MS)


def _label(value: Any) -> str:
    if isinstance(value, dict) and "name" in value:
        return str(value["name"])
    return value if isinstance(value, str) else json.dumps(value)


def _map_lines(feed: SweepFeed) -> tuple[str | None, dict[str, tuple[list, list]]]:
    """Median final cost against the first numeric axis, one line per value of the others
    (``sample`` pooled)."""
    rows = [r for r in feed.rows.values() if r["state"] == "done" and r.get("final_cost")]
    dims = [d for d in feed.dims if d != "sample"]
    x_dim = next(
        (
            d
            for d in dims
            if all(isinstance(r["coords"].get(d), (int, float)) for r in rows) and rows
        ),
        None,
    )
    groups: dict[str, dict[float, list[float]]] = {}
    for r in rows:
        name = " · ".join(_label(r["coords"].get(d)) for d in dims if d != x_dim) or "all"
        x = float(r["coords"][x_dim]) if x_dim else 0.0
        groups.setdefault(name, {}).setdefault(x, []).append(float(r["final_cost"]))
    lines = {
        name: (sorted(pts), [float(np.median(pts[x])) for x in sorted(pts)])
        for name, pts in groups.items()
    }
    return x_dim, lines


def sweep_page(feed: SweepFeed, doc: Document) -> None:
    """Fill ``doc`` with the live view of a sweep: counts, the table of points and the map."""
    counts = Div(text=feed.progress_text(), name="sweep_counts", sizing_mode="stretch_width")
    dims = [d for d in feed.dims if any(d in p.get("coords", {}) for p in feed.points)]

    def table_data() -> dict[str, list]:
        rows = [feed.rows[k] for k in feed.keys]
        data: dict[str, list] = {
            "key": [r["key"] for r in rows],
            "state": [r["state"] for r in rows],
            "periods": [f"{r.get('done', 0)} / {r.get('planned', '?')}" for r in rows],
            "final_cost": [_finite(r.get("final_cost")) for r in rows],
        }
        for d in dims:
            data[d] = [_label(r["coords"].get(d, "")) for r in rows]
        return data

    source = ColumnDataSource(table_data(), name="sweep_points")
    link = HTMLTemplateFormatter(template='<a href="?point=<%- value %>"><%- value %></a>')
    columns = [TableColumn(field="key", title="point", formatter=link)]
    columns += [TableColumn(field=d, title=d) for d in dims]
    columns += [
        TableColumn(field="state", title="state"),
        TableColumn(field="periods", title="periods"),
        TableColumn(
            field="final_cost", title="final cost", formatter=ScientificFormatter(precision=4)
        ),
    ]
    table = DataTable(
        source=source,
        columns=columns,
        height=360,
        sizing_mode="stretch_width",
        index_position=None,
        reorderable=False,
    )
    x_dim, _ = _map_lines(feed)
    robustness = figure(
        title="final cost (median over samples) by point",
        y_axis_type="log",
        height=320,
        sizing_mode="stretch_width",
        x_axis_label=x_dim or "",
        tools="pan,box_zoom,reset,save",
    )
    robustness.toolbar.logo = None
    line_sources: dict[str, ColumnDataSource] = {}
    shown = {"version": -1}

    def refresh() -> None:
        if feed.version == shown["version"]:
            return
        with feed.lock:
            _refresh()

    def _refresh() -> None:
        shown["version"] = feed.version
        counts.text = feed.progress_text()
        source.data = table_data()
        _, lines = _map_lines(feed)
        for k, (name, (xs, ys)) in enumerate(sorted(lines.items())):
            if name not in line_sources:
                line_sources[name] = ColumnDataSource({"x": [], "y": []})
                colour = Category10_10[k % 10]
                robustness.line(
                    "x", "y", source=line_sources[name], color=colour, legend_label=name
                )
                robustness.scatter("x", "y", source=line_sources[name], color=colour, size=6)
            line_sources[name].data = {"x": xs, "y": ys}

    refresh()
    doc.add_root(column(counts, robustness, table, sizing_mode="stretch_width"))
    doc.title = "philc watch · sweep"
    doc.add_periodic_callback(refresh, max(REFRESH_MS, 1000))

"""``report.md`` for a stored run: parameters, the cost table, Δt, and where it differs from the paper."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .config import RunSpec, build
from .config.tables import TOP_KEYS
from .schedulers.history import History
from .store import RunStore

__all__ = ["write_report", "run_metrics", "is_paper_problem", "results_table"]

_PAPER_CLAIMS = {
    "tracking": "cost decreasing monotonically (Fig. 7) and L + Δt(i) converging to 4 s after period 58 (Fig. 8)",
    "via_points": "cost decreasing monotonically (Fig. 10) and Δt(i) becoming quite small (Fig. 11)",
}

#: What the paper shows for each shipped problem: (its figures, what they show).
_PAPER_FIGURES = {
    "tracking": ("Fig. 7, 8", "cost monotone; L + Δt(i) → 4 s after period 58"),
    "tracking-mujoco": ("Fig. 7, 8", "cost monotone; L + Δt(i) → 4 s after period 58"),
    "optimal": ("Fig. 10, 11", "cost monotone; Δt(i) quite small"),
    "optimal-mujoco": ("Fig. 10, 11", "cost monotone; Δt(i) quite small"),
    "rest-to-rest": ("-", "not in the paper: Theorem 3's fair test (docs/paper.md)"),
}


def results_table(run_dirs: list[str | Path]) -> str:
    """Each run's first and learned cost, monotonicity and waits beside what the paper's
    figure shows: the table ``philc reproduce`` ends with, read from each summary.json.

    Examples
    --------
    >>> import json, tempfile
    >>> run = Path(tempfile.mkdtemp()) / "tracking"
    >>> run.mkdir()
    >>> periods = [{"cost": 1.35, "delta_t": 3.0}, {"cost": 0.5, "delta_t": 2.9}]
    >>> summary = {"periods": periods, "final_cost": 0.5, "monotone": True,
    ...            "parameters": {"name": "tracking"}}
    >>> _ = (run / "summary.json").write_text(json.dumps(summary))
    >>> print(results_table([run]))  # doctest: +NORMALIZE_WHITESPACE
    problem   periods  first cost  learned cost  reduction  monotone  last Δt(i) [s]  paper      the paper shows
    tracking        2        1.35           0.5        2.7  yes                   2.9  Fig. 7, 8  cost monotone; L + Δt(i) → 4 s after period 58
    """
    import json

    rows = []
    for d in run_dirs:
        summary = json.loads((Path(d) / "summary.json").read_text())
        periods = summary["periods"]
        name = str(summary.get("parameters", {}).get("name", Path(d).name))
        first, learned = float(periods[0]["cost"]), summary.get("final_cost")
        figure, shows = _PAPER_FIGURES.get(name, ("-", "-"))
        rows.append(
            [
                name,
                str(len(periods)),
                f"{first:.3g}",
                "-" if learned is None else f"{learned:.3g}",
                "-" if not learned else f"{first / learned:.2g}",
                "yes" if summary.get("monotone") else "NO",
                f"{periods[-1]['delta_t']:.3g}",
                figure,
                shows,
            ]
        )
    head = ["problem", "periods", "first cost", "learned cost", "reduction", "monotone"]
    head += ["last Δt(i) [s]", "paper", "the paper shows"]
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    right = {1, 2, 3, 4, 6}

    def line(cells: list[str]) -> str:
        return "  ".join(
            c.rjust(w) if i in right else c.ljust(w)
            for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        ).rstrip()

    return "\n".join(line(r) for r in [head, *rows])


def _safety_lines(history: History, spec: RunSpec) -> list[str]:
    """The envelope's and the device's part of the report (nothing without either)."""
    recs = history.records
    timed = [r.timing for r in recs if r.timing]
    if spec.safety is None and not timed and not any(r.kind == "unsafe" for r in recs):
        return []
    out = ["", "## Safety and timing", ""]
    unsafe = [r for r in recs if r.kind == "unsafe"]
    clipped = sum(int(np.sum(r.clipped)) for r in recs if r.clipped is not None)
    out.append(
        f"- Unsafe trials (output left the envelope): {len(unsafe)}"
        + (f", first in period {unsafe[0].index}: {unsafe[0].unsafe}." if unsafe else ".")
    )
    out.append(f"- Input samples clipped by the envelope before sending: {clipped}.")
    if timed:
        late = sum(int(t.get("late", 0)) for t in timed)
        jitter = max(float(t.get("max_jitter", 0.0)) for t in timed)
        missed = sum(int(t.get("missed", 0)) for t in timed)
        out.append(
            f"- Device timing over {len(timed)} trials: {late} late ticks, {missed} missed "
            f"samples, largest jitter {jitter * 1e3:.3g} ms."
        )
    return out


def run_metrics(history: History, spec: RunSpec, setup=None) -> dict:  # noqa: ANN001
    """The numbers the report states, as a dict (also for tests and notes)."""
    setup = setup or build(spec)
    c = history.nominal_costs
    dt = history.delta_t
    out: dict = {
        "periods": len(history),
        "first_cost": float(history.costs[0]),
        "final_cost": float(c[-1]) if c.size else float("nan"),
        "monotone": history.monotone,
        "delta_t_first": float(dt[0]),
        "delta_t_second": float(dt[1]) if dt.size > 1 else float("nan"),
        "delta_t_last": float(dt[-1]),
        "delta_t_median_last20": float(np.median(dt[-20:])),
        "reached_all": bool(all(r.reached for r in history.records)),
        "waits_not_reached": int(sum(not r.reached for r in history.records)),
        "saturated": history.saturated_samples,
    }
    nominal = history.nominal
    rises = [
        (nominal[k + 1].index, (c[k + 1] - c[k]) / c[k])
        for k in range(c.size - 1)
        if c[k + 1] > c[k]
    ]
    out["cost_rises"] = len(rises)
    if rises:
        out["first_rise_period"], out["first_rise_relative"] = rises[0]
        out["largest_rise_relative"] = max(r for _, r in rises)
    terms = {t.name: t for t in setup.cost.terms}
    last = history.nominal[-1] if history.nominal else None
    if last is not None and "via_points" in terms:
        vp = terms["via_points"]
        y, F, ref = last.y, np.asarray(vp.window) > 0, np.asarray(vp.reference)
        vps = spec.term("via_points")
        assert vps is not None  # the cost has the term
        times = vps["times"]
        t = history.grid.t[: F.size]
        y = y[: F.size]
        errs = []
        for ti in times:
            sel = F & (np.abs(t - ti) <= vps["half_width"] + 1e-12)
            errs.append(float(np.min(np.max(np.abs(y[sel] - ref[sel]), axis=1))))
        out["via_point_errors"] = dict(zip([f"{t:g}" for t in times], errs, strict=True))
        out["max_asymmetry"] = float(np.max(np.abs(y - y[::-1])))
    if last is not None and last.x_end is not None:
        n_period = setup.grid.n_nodes  # with a tail the trial ends at L + T, the period at L
        xe = np.asarray(last.x_end)
        n = xe.size // 2
        out["end_state_norm"] = float(np.linalg.norm(xe))
        out["end_q"] = xe[:n].tolist()
        out["end_p"] = xe[n:].tolist()
        if "tracking" in terms:
            out["end_tracking_error"] = float(
                np.max(np.abs(last.y[n_period - 1] - np.asarray(terms["tracking"].reference)[-1]))
            )
    return out


def _cost_at(history: History, p: int) -> str:
    if p > len(history):
        return "– | –"
    r = history.records[p - 1]
    nominal = [q for q in history.records[:p] if q.kind == "nominal"]
    learned = f"{nominal[-1].cost:.4g} (period {nominal[-1].index})" if nominal else "–"
    return f"{learned} | {r.cost:.4g} ({r.kind})"


def write_report(run_dir: str | Path) -> Path:
    """Write ``report.md`` into the run directory from its stored trials; return its path."""
    store = RunStore(run_dir)
    spec = store.read_spec()
    setup = store.setup()
    hist = store.load_history(setup.run_grid).history
    hist.cost = setup.run_cost
    meta = store.read_meta()
    path = store.path / "report.md"
    if not len(hist):
        path.write_text(
            f"# philc run `{spec.name}`\n\nstatus **{meta.get('status')}**: no period has finished yet.\n"
        )
        return path
    m = run_metrics(hist, spec, setup)
    b = spec.scheduler.get("b")
    lines = [
        f"# philc run `{spec.name}`",
        "",
        f"philc {meta.get('philc_version')}, status **{meta.get('status')}**, "
        f"{m['periods']} of {meta.get('planned_periods')} periods"
        + (f"; trials computed as {meta['trials']}." if meta.get("trials") else "."),
        "",
        "## Parameters",
        "",
    ]
    cfg = spec.to_dict()
    if spec.device is not None:  # the device's PD is its own: [feedback] is not used
        cfg.pop("feedback", None)
    for table in (t for t in TOP_KEYS if t not in ("name", "plugins", "cost")):
        if table in cfg:
            items = ", ".join(f"{k} = {v}" for k, v in cfg[table].items())
            lines.append(f"- **{table}**: {items}")
    for term, vals in cfg["cost"].items():
        lines.append(f"- **cost.{term}**: " + ", ".join(f"{k} = {v}" for k, v in vals.items()))
    lines += [
        "",
        "## Cost",
        "",
        "| period | learned input's cost (measured in) | this trial's cost (kind) |",
        "| --- | --- | --- |",
    ]
    for p in sorted({1, 10, 50, 100, len(hist)}):
        if p <= len(hist):
            lines.append(f"| {p} | {_cost_at(hist, p)} |")
    lines += [
        "",
        f"- Final nominal cost: **{m['final_cost']:.4g}** (first trial {m['first_cost']:.4g}).",
        f"- Nominal cost monotonically non-increasing: **{'yes' if m['monotone'] else 'no'}**."
        + _rises(m),
        "",
    ]
    lines += _noise_lines(hist, meta)
    lines += model_lines(hist)
    lines += floor_lines(hist, b)
    lines += [
        "## Waiting time Δt(i)",
        "",
        f"- Δt at the start: {m['delta_t_first']:.3f} s (period 1), {m['delta_t_second']:.3f} s (period 2); "
        f"at the end: {m['delta_t_last']:.3f} s (median of the last 20 periods "
        f"{m['delta_t_median_last20']:.3f} s). Resolution: dt = {setup.grid.dt:g} s.",
    ]
    if b is not None:
        lines.append(
            f"- Every wait reached the ball ‖x − x*‖ ≤ b = {b:g}: {'yes' if m['reached_all'] else 'no'}"
            + ("." if m["reached_all"] else f" ({m['waits_not_reached']} waits ended at max_wait).")
        )
    lines.append(f"- Saturated input samples (actuator limits): {m['saturated']}.")
    if "end_state_norm" in m:
        lines.append(
            f"- State at the end of the last nominal trial: ‖x‖ = {m['end_state_norm']:.4g} "
            f"(b = {b}); q = {np.round(m['end_q'], 4).tolist()}, p = {np.round(m['end_p'], 4).tolist()}."
        )
    lines += _safety_lines(hist, spec)
    if "via_point_errors" in m:
        lines += [
            "",
            "## Trajectory generation",
            "",
            "- Via-point error (max over joints, best instant in each window): "
            + ", ".join(f"t = {k} s: {v:.4f} rad" for k, v in m["via_point_errors"].items())
            + ".",
            f"- Time symmetry: max |y − 𝓡(y)| = {m['max_asymmetry']:.4f} rad.",
        ]
    if is_paper_problem(spec):
        lines += ["", "## Against the paper", ""] + _differences(spec, m, b)
    lines += ["", "## Figures", ""]
    figs = sorted((store.path / "figures").glob("*.png")) + sorted(
        (store.path / "figures").glob("*.gif")
    )
    for f in figs:
        lines.append(f"![{f.stem}](figures/{f.name})")
    path.write_text("\n".join(lines) + "\n")
    return path


def floor_lines(hist: History, b: float | None) -> list[str]:
    """What limits learning (:mod:`philc.schedulers.floors`): every floor estimated, the one
    that binds."""
    from .schedulers.floors import binding_floor, floors

    found = floors(hist, b)
    if not found:
        return []
    learned = hist.learned
    out = ["## What limits learning", ""]
    for f in found:
        size = "" if f.value is None else f" (floor {f.value:.3g})"
        out.append(f"- {f.name}{size}: {f.detail}.")
    bound = binding_floor(hist, b)
    if learned is None:
        return out + [""]
    if bound is not None:
        out.append(f"- **The learned cost {learned.cost:.3g} is {bound.sentence()}.**")
    else:
        out.append(
            f"- No floor binds: the learned cost {learned.cost:.3g} is more than 3x above each."
        )
    return out + [""]


def _pct(x: float) -> str:
    return f"{100.0 * x:.2g} %"


def model_lines(hist: History) -> list[str]:
    r"""What a model-based law measured of its model: at each probe the distance of the
    model's gradient from the measured one, :math:`\|g - g_m\|_W / \|g\|_W` (0 for an exact
    model, up to the probe's own error). Below 1 the model's gradient still points downhill
    (:math:`\langle g, g_m\rangle > 0`); at 1 or more it may point uphill."""
    values = [
        (r.index, float(r.info["disagreement"]))
        for r in hist.records
        if r.info and r.info.get("disagreement") is not None
    ]
    if not values:
        return []
    first, last = values[0], values[-1]
    median = float(np.median([v for _, v in values]))
    verdict = (
        "the model's own gradient may point uphill: a law of the model alone (norm-optimal, "
        "model-gradient) can stall or diverge here; the measured gradient keeps this law descending"
        if first[1] >= 1.0
        else "the model's own gradient still points downhill"
    )
    return [
        "## The model against the plant",
        "",
        f"- The model's gradient differs from the measured one by {_pct(first[1])} at the first "
        f"probe (period {first[0]}), {_pct(median)} in the median over {len(values)} probes, "
        f"{_pct(last[1])} at the last (period {last[0]}); summary.json has every probe's "
        "(`model_disagreement`).",
        f"- At the first probe {verdict}. Later probes measure smaller gradients, where the "
        "probe's own error (noise, the start state) weighs more.",
        "",
    ]


def _noise_lines(hist: History, meta: dict) -> list[str]:
    """The measurement-noise section: σ, its source, the floor and where learning ended."""
    est = hist.noise
    lines = ["## Measurement noise", ""]
    learned = hist.learned
    if est is None or (learned is not None and est.negligible(learned.cost)):
        seen = "" if est is None else f" (σ̂ ≤ {np.max(est.std):.2g}, floor {est.floor:.2g})"
        return lines + [f"- No measurement noise above the signal's own residue{seen}.", ""]
    sd = ", ".join(f"{s:.3g}" for s in est.std)
    lines.append(
        f"- Estimated σ per channel: {sd} (from the {est.source}, {est.samples} pseudo-residuals "
        f"per channel); cost floor (what a perfect input measures): **{est.floor:.4g}**."
    )
    if learned is not None:
        lines.append(
            f"- Learned input (last accepted, period {learned.index}): measured "
            f"{learned.cost:.4g} = {learned.cost / est.floor:.3g} × the floor"
            + (
                ""
                if learned.true_cost is None
                else f"; without noise {learned.true_cost:.4g} = "
                f"{learned.true_cost / est.floor:.3g} × the floor"
            )
            + "."
        )
    if meta.get("stopped"):
        lines.append(f"- The run stopped early: {meta['stopped']}.")
    return lines + [""]


def is_paper_problem(spec: RunSpec) -> bool:
    """Whether the run is one of the paper's problems (only those are compared with the paper)."""
    paper_plant = spec.plant.kind == "two-link-arm" or spec.plant.get("file") == "paper-arm"
    return paper_plant and spec.name in (
        "tracking",
        "optimal",
        "rest-to-rest",
        "tracking-mujoco",
        "optimal-mujoco",
    )


def _rises(m: dict) -> str:
    if m["monotone"]:
        return ""
    return (
        f" It rose at {m['cost_rises']} updates, first at period {m['first_rise_period']} "
        f"(by {m['first_rise_relative']:.2g} relative; largest rise {m['largest_rise_relative']:.2g}): "
        "the measured gradient no longer gives descent there. Likely causes (docs/paper.md; not isolated "
        "by this run): the probe's nonlinearity and the two trials of a pair starting from different "
        "points of the b-ball."
    )


def _differences(spec: RunSpec, m: dict, b: float) -> list[str]:
    out = []
    settled = m["delta_t_median_last20"]
    tol = 5.0 * float(spec.grid["dt"])
    tracking = spec.term("tracking")
    if tracking is not None:
        ref = tracking["reference"]
        out.append(f"The paper reports a {_PAPER_CLAIMS['tracking']}.")
        if ref == "continuous":
            out.append(
                "Our continuous reading of the garbled θ2_d (docs/paper.md) does not end at rest "
                "(θ2_d(L) ≈ 0.854 rad, still moving), so the state at t_L cannot be inside the ball and "
                f"Δt(i) settles at {settled:.3f} s — the free settling time of the PD loop — instead of 0. "
                "This is a property of the reference, not of the learning law."
            )
        elif ref == "rest-to-rest":
            verdict = "goes to 0" if settled <= tol else "does not go to 0"
            out.append(
                f"On the rest-to-rest reference (both joints at rest at t = 0 and t = L) Δt(i) {verdict}: "
                f"median {settled:.3f} s over the last 20 periods."
            )
            if settled > tol and "end_state_norm" in m:
                out.append(
                    f"Measured why: at the end of the last nominal period ‖x(t_L)‖ = {m['end_state_norm']:.3g} > "
                    f"b = {b:g}, and it is the momentum that is large (p = {np.round(m['end_p'], 3).tolist()}) while "
                    f"the angles are close to the reference (max |q(L) − q_d(L)| = {m.get('end_tracking_error', float('nan')):.3g} rad). "
                    "The tracking cost sees only q on [0, L]: an input change near t = L barely moves q before "
                    "L but sets the momentum at L, so the plain law has no gradient that brings the arm to rest "
                    "at the end of the period (docs/paper.md). Theorem 3 assumes that learning achieves the tracking, "
                    "including rest at t_L; the plain law does not learn that part within these periods."
                )
    if spec.term("via_points") is not None:
        out.append(f"The paper reports a {_PAPER_CLAIMS['via_points']}.")
        out.append(
            f"Measured: Δt(i) falls from {m['delta_t_second']:.3f} s (period 2) to {m['delta_t_last']:.3f} s; "
            f"the cost is {'monotone' if m['monotone'] else 'NOT monotone'}. The paper's ε = 1 probe is replaced by "
            f"ε = {spec.law.get('eps', float('nan')):g} (docs/paper.md: the ε = 1 probe is strongly nonlinear for this problem)."
        )
    return out

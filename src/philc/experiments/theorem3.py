r"""Theorem 3 study: the settled excess time :math:`\Delta t_\infty(b)` against the ball radius b.

For each b, the rest-to-rest tracking problem runs in the repetitive scheme with the paper's
plain law (no tail) and with L-BFGS + the observation tail; :math:`\Delta t_\infty` is the median
:math:`\Delta t` of the last ten nominal periods. Theorem 3 says :math:`\Delta t_\infty(b) \to 0`
as :math:`b \to 0` when learning achieves the tracking *including rest at* :math:`t_L`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..config import build, load
from ..laws import LBFGSLaw
from ..plants.simulated import SimulatedPlant
from ..schedulers import run_repetitive
from ..tail import ObservationTail, extend
from .runner import paper_config_path

__all__ = ["theorem3_study", "B_VALUES"]

B_VALUES = (0.2, 0.1, 0.05, 0.02, 0.01, 0.005)


def theorem3_study(b_values=B_VALUES, periods: int = 200, out: str | Path | None = None) -> dict:  # noqa: ANN001
    """Run the study; write theorem3.json, theorem3.md and theorem3.png/pdf into ``out``."""
    cfg = load(paper_config_path("rest-to-rest"))
    setup = build(cfg)
    law_cfg = cfg["law"]
    ext, ext_cost, support = extend(setup.cost, setup.grid, ObservationTail(2.0, 1.0))
    rows = []
    for b in b_values:
        plain = run_repetitive(
            setup.plant(), setup.law(), setup.cost, periods, b, cfg["scheduler"]["max_wait"]
        )
        law = LBFGSLaw(
            ext_cost, ext, ext.zeros(2), law_cfg["gain"], law_cfg["eps"], support=support
        )
        plant = SimulatedPlant(setup.system, ext, setup.x0)
        tailed = run_repetitive(plant, law, ext_cost, periods, b, cfg["scheduler"]["max_wait"])
        row = {"b": b}
        for name, h in (("plain", plain), ("lbfgs_tail", tailed)):
            dts = np.array([r.delta_t for r in h.nominal])
            base = [r.cost - r.parts.get("tail", 0.0) for r in h.nominal]
            row[name] = {
                "delta_t_inf": float(np.median(dts[-10:])),
                "final_cost": float(base[-1]),
                "delta_t": dts.tolist(),
            }
        rows.append(row)
    data = {"periods": periods, "rows": rows}
    if out is not None:
        _write(Path(out), data)
    return data


def table(data: dict) -> str:
    """The study as a Markdown table."""
    lines = [
        "| b | Δt∞ plain law [s] | final cost plain | Δt∞ L-BFGS + tail [s] | final cost L-BFGS + tail |",
        "| --- | --- | --- | --- | --- |",
    ]
    for r in data["rows"]:
        p, t = r["plain"], r["lbfgs_tail"]
        lines.append(
            f"| {r['b']:g} | {p['delta_t_inf']:.3f} | {p['final_cost']:.3g} | "
            f"{t['delta_t_inf']:.3f} | {t['final_cost']:.3g} |"
        )
    return "\n".join(lines)


def _write(out: Path, data: dict) -> None:
    from ..plotting.figures import new_figure

    out.mkdir(parents=True, exist_ok=True)
    (out / "theorem3.json").write_text(json.dumps(data, indent=1))
    (out / "theorem3.md").write_text(table(data) + "\n")
    fig, ax = new_figure()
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
        title=f"Theorem 3 study, rest-to-rest tracking, {data['periods']} periods",
    )
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    for ext in ("png", "pdf"):
        fig.savefig(out / f"theorem3.{ext}", dpi=150)

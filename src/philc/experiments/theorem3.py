r"""Theorem 3 study: the settled excess time :math:`\Delta t_\infty(b)` against the ball radius b.

For each b, the rest-to-rest tracking problem runs in the repetitive scheme with the paper's
plain law (no tail) and with L-BFGS + the observation tail; :math:`\Delta t_\infty` is the median
:math:`\Delta t` of the last ten nominal periods. Theorem 3 says :math:`\Delta t_\infty(b) \to 0`
as :math:`b \to 0` when learning achieves the tracking *including rest at* :math:`t_L`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..config import RunSpec, load_spec
from ..engine.runner import run_spec
from .reproduce import paper_spec
from .study import StudyResult

__all__ = ["theorem3_study", "Theorem3Result", "B_VALUES", "table"]

B_VALUES = (0.2, 0.1, 0.05, 0.02, 0.01, 0.005)
#: The tail of the L-BFGS arm of the study.
TAIL = {"T": 2.0, "w": 1.0}


def _variants(base: RunSpec) -> dict[str, RunSpec]:
    own = base.law.to_dict()
    lbfgs = {
        "kind": "lbfgs",
        "gain": float(np.max(own.get("gain", 120.0))),
        "eps": float(own.get("eps", 1.0)),
    }
    return {"plain": base.with_(tail=None), "lbfgs_tail": base.with_(law=lbfgs, tail=TAIL)}


def theorem3_study(
    b_values: Sequence[float] = B_VALUES,
    periods: int = 200,
    out: str | Path | None = None,
    config: RunSpec | str | Path | None = None,
    workers: int | None = None,
    address: str | None = None,
) -> Theorem3Result:
    """Run the study on ``config`` (the shipped rest-to-rest problem by default); write it into
    ``out`` if given. With ``workers`` or ``address`` the runs (b values × laws, the axes of
    the sweep) are parallel Dask tasks (see :func:`philc.experiments.compare.compare`)."""
    base = paper_spec("rest-to-rest") if config is None else load_spec(config)
    base = base.with_({"scheduler.periods": periods})
    jobs = [
        (b, name, spec.with_({"scheduler.b": b}))
        for b in b_values
        for name, spec in _variants(base).items()
    ]
    if workers is None and address is None:
        done = [_one(spec.to_dict(), spec.base_dir) for _, _, spec in jobs]
    else:
        from ..engine.cluster import dask_client

        with dask_client(address, workers or 2) as client:
            futures = [
                client.submit(_one, spec.to_dict(), spec.base_dir, pure=False)
                for _, _, spec in jobs
            ]
            done = [f.result() for f in futures]
    rows = []
    for b in b_values:
        row: dict[str, Any] = {"b": b}
        for (jb, name, _), piece in zip(jobs, done, strict=True):
            if jb == b:
                row[name] = piece
        rows.append(row)
    result = Theorem3Result({"problem": base.name, "periods": periods, "rows": rows})
    if out is not None:
        result.save(out)
    return result


def _one(raw: dict, base_dir: str | None) -> dict:
    """One run of the study (a Dask task when parallel): Δt∞, final cost, Δt per update."""
    h = run_spec(RunSpec.from_dict(raw, "<theorem3>", None, base_dir), progress=False)
    dts = np.array([r.delta_t for r in h.nominal])
    costs = [r.cost - r.parts.get("tail", 0.0) for r in h.nominal]
    return {
        "delta_t_inf": float(np.median(dts[-10:])),
        "final_cost": float(costs[-1]),
        "delta_t": dts.tolist(),
    }


class Theorem3Result(StudyResult):
    """The outcome of :func:`theorem3_study`: ``data`` is the content of theorem3.json."""

    stem = "theorem3"

    def table(self) -> str:
        return table(self.data)

    def plot(self, ax=None):  # noqa: ANN001, ANN201
        """Δt∞ against b for both laws; returns the Figure."""
        from ..plotting.studies import plot_theorem3

        return plot_theorem3(self.data, ax=ax)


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

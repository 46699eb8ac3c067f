"""`philc compare`: every law on the same plant and schedule, against the true optimum.

A comparison is data: a base :class:`~philc.config.RunSpec` (a shipped problem or any
configuration) and a list of :class:`LawEntry` (a ``[law]`` table and an optional ``[tail]``
table each). The plant can be given a parameter mismatch against the nominal model that the
model-based laws keep (:func:`parse_mismatch`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import LAWS, RunSpec, build, load_spec
from ..engine.runner import run_spec
from ..errors import DivergenceError, InvalidArgumentError, SimulationError
from ..schedulers import History
from ..simulation import simulate
from .reproduce import paper_spec
from .study import StudyResult

__all__ = [
    "LawEntry",
    "CompareResult",
    "default_laws",
    "parse_mismatch",
    "apply_mismatch",
    "compare",
    "table",
    "MISMATCH_PRESET",
    "PROBLEMS",
    "TAIL",
]

#: The problems `philc compare` knows (shipped configurations).
PROBLEMS = ("tracking", "optimal", "rest-to-rest")
#: The observation tail of the tail laws: T = 2 s, weight 1.
TAIL = {"T": 2.0, "w": 1.0}
#: The mismatch of ``--mismatch default``: inertia +-20 %, friction x2, KD x0.75 on the plant.
MISMATCH_PRESET = "b1*1.2,b2*0.8,b3*1.2,friction*2,KD*0.75"


@dataclass(frozen=True)
class LawEntry:
    """One law of a comparison: its display name, its ``[law]`` table, its ``[tail]`` table."""

    name: str
    law: dict[str, Any]
    tail: dict[str, Any] | None = None

    @property
    def model_based(self) -> bool:
        return LAWS[self.law["kind"]].model_based


def default_laws(problem: str | RunSpec) -> list[LawEntry]:
    """The laws compared on a problem, with documented gains.

    The paper's law is the base configuration's own ``[law]``. The model-gradient law and
    Huo's law use its K (and its eps as Huo's perturbation size). P-type uses gamma = 2 on
    tracking (5 and 20 reach a worse best cost or diverge within 100 trials), 0.02 on optimal
    control (0.1 and 0.5 diverge) and 1 elsewhere (not tuned), with and without a 2 Hz
    zero-phase Q-filter. NOILC uses r = 1e-4 and at most 10 CG iterations per update (each
    costs one model JVP and one VJP). The tail laws (the paper's law, L-BFGS and BB on measured
    gradients) learn on [0, L + T] with :data:`TAIL` and use the base K (K0) and eps; their
    table costs leave out the tail term, so that every row is the problem's own cost.
    """
    name = problem if isinstance(problem, str) else problem.name
    base = paper_spec(problem) if isinstance(problem, str) else problem
    if isinstance(problem, str) and problem not in PROBLEMS:
        raise InvalidArgumentError(f"`problem` must be one of {PROBLEMS}; got {problem!r}")
    gamma = {"tracking": 2.0, "optimal": 0.02}.get(name, 1.0)
    own = base.law.to_dict()
    k = float(np.max(own.get("gain", 120.0)))
    decay = float(own.get("gain_decay", 0.0))
    eps = float(own.get("eps", 1.0))
    paper = {"kind": "variational-symmetry", "gain": k, "eps": eps}
    return [
        LawEntry("variational symmetry (paper)", own),
        LawEntry(f"P-type (gamma {gamma:g})", {"kind": "ptype", "gain": gamma}),
        LawEntry("P-type + Q-filter 2 Hz", {"kind": "ptype", "gain": gamma, "cutoff": 2.0}),
        LawEntry("Huo model-free", {"kind": "huo", "gain": k, "gain_decay": decay, "alpha": eps}),
        LawEntry("model gradient", {"kind": "model-gradient", "gain": k, "gain_decay": decay}),
        LawEntry(
            "norm-optimal (r 1e-4)",
            {
                "kind": "norm-optimal",
                "input_weight": 1e-4,
                "solver": "cg",
                "rtol": 1e-6,
                "maxiter": 10,
            },
        ),
        LawEntry("paper + tail", paper, TAIL),
        LawEntry("L-BFGS + tail", {**paper, "kind": "lbfgs"}, TAIL),
        LawEntry("BB + tail", {**paper, "kind": "bb"}, TAIL),
    ]


def parse_mismatch(spec: str | None) -> dict[str, float]:
    """Parse ``"b1*1.2,friction*2,KD*0.75"`` (factors on [plant]/[feedback] keys); "default" is
    the preset."""
    if spec is None or spec == "":
        return {}
    if spec == "default":
        spec = MISMATCH_PRESET
    out: dict[str, float] = {}
    for item in spec.split(","):
        key, sep, val = item.partition("*")
        key = key.strip()
        if not sep or not key:
            raise InvalidArgumentError(f"`--mismatch` items must be NAME*FACTOR; got {item!r}")
        try:
            factor = float(val)
        except ValueError:
            raise InvalidArgumentError(
                f"`--mismatch` factor of {key} must be a number; got {val!r}"
            ) from None
        if not math.isfinite(factor) or factor <= 0:
            raise InvalidArgumentError(
                f"`--mismatch` factor of {key} must be positive; got {factor}"
            )
        out[key] = factor
    return out


def apply_mismatch(spec: RunSpec, factors: dict[str, float]) -> RunSpec:
    """The spec with numeric [plant] or [feedback] keys multiplied by ``factors``."""
    changes: dict[str, Any] = {}
    plant, fb = spec.plant.to_dict(), spec.feedback.to_dict()
    for key, f in factors.items():
        section = "plant" if key in plant else "feedback" if key in fb else None
        value = plant.get(key, fb.get(key))
        numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
        if section is None or value is None or not (numeric or isinstance(value, list)):
            keys = [
                k
                for k, v in {**plant, **fb}.items()
                if isinstance(v, (int, float, list)) and k != "x0"
            ]
            raise InvalidArgumentError(
                f"`--mismatch`: {key!r} is not a numeric key of [plant] or [feedback]; expected one of {keys}"
            )
        changes[f"{section}.{key}"] = (
            [x * f for x in value] if isinstance(value, list) else value * f
        )
    return spec.with_(changes) if changes else spec


def _nominal_model(base: RunSpec) -> dict[str, Any]:
    return {**base.plant.to_dict(), **base.feedback.to_dict()}


def _optimum(actual: RunSpec) -> tuple[float, dict, str]:
    """The optimum with the true (actual) plant: IPOPT on the arm (warm-started for tracking
    from inverse dynamics), else L-BFGS on the JAX model; nan for a black-box plant."""
    setup = build(actual)
    cost, grid, x0 = setup.cost, setup.grid, setup.x0
    arm = setup.arm
    if setup.system is None:
        return float("nan"), {}, "none (black-box plant)"
    u0 = None
    ref = cost.tracking_reference
    if ref is not None and arm is not None:
        qd = np.gradient(ref, grid.dt, axis=0, edge_order=2)
        u0 = arm.inverse_dynamics(ref, qd, np.gradient(qd, grid.dt, axis=0, edge_order=2))
    reason = "no two-link arm"
    if arm is not None:
        try:
            from ..optimum_casadi import solve_optimum_casadi

            u, _, value = solve_optimum_casadi(arm, grid, cost, x0, u0)
            y = simulate(setup.system, grid, u, x0).y  # parts from philc's model
            return value, dict(cost.value(grid, u, y).parts), "CasADi/IPOPT"
        except (ImportError, RuntimeError) as exc:
            reason = f"{type(exc).__name__} from IPOPT"
    from ..optimum import solve_optimum

    opt = solve_optimum(setup.system, grid, cost, x0, u0, cost_target=1e-12)
    return opt.cost.total, dict(opt.cost.parts), f"L-BFGS ({reason})"


def _cost_at(nominal_index: np.ndarray, nominal_cost: np.ndarray, p: int) -> float:
    sel = nominal_index <= p
    return float(nominal_cost[sel][-1]) if sel.any() else float("nan")


def _first_period(nominal_index: np.ndarray, nominal_cost: np.ndarray, level: float) -> int | None:
    hit = np.flatnonzero(nominal_cost <= level)
    return int(nominal_index[hit[0]]) if hit.size else None


def summarise(
    entry: LawEntry,
    trials_per_update: int,
    hist: History,
    optimum: float,
    error: str | None,
    settle: float,
) -> dict:
    """One row of the comparison (also the content of compare.json)."""
    base = np.array([r.cost - r.parts.get("tail", 0.0) for r in hist.records])
    kinds = np.array(hist.kinds)
    nominal = kinds == "nominal"
    idx = np.array([r.index for r in hist.records], dtype=int)[nominal]
    nc = base[nominal] if base.size else base
    dts = hist.delta_t[nominal] if base.size else base
    row: dict = {
        "name": entry.name,
        "law": entry.law,
        "tail": entry.tail is not None,
        "trials_per_update": trials_per_update,
        "model_based": entry.model_based,
        "error": error,
        "costs": base.tolist(),
        "costs_with_tail": hist.costs.tolist(),
        "kinds": hist.kinds,
        "delta_t": hist.delta_t.tolist(),
    }
    row["cost_at"] = (
        {str(p): _cost_at(idx, nc, p) for p in (10, 50, 100, 200, len(hist))} if nc.size else {}
    )
    row["best"] = float(nc.min()) if nc.size else float("nan")
    row["ratio_to_optimum"] = row["best"] / optimum if optimum > 0 else float("inf")
    row["periods_to_10x"] = _first_period(idx, nc, 10 * optimum) if nc.size else None
    row["periods_to_1.01x"] = _first_period(idx, nc, 1.01 * optimum) if nc.size else None
    row["periods_to_1e-4"] = _first_period(idx, nc, 1e-4) if nc.size else None
    row["periods_to_1e-6"] = _first_period(idx, nc, 1e-6) if nc.size else None
    settled = [int(i) for k, i in enumerate(idx) if np.all(dts[k:] <= settle)]
    row["settled_period"] = settled[0] if settled else None
    return row


def run_entry(
    base: RunSpec, entry: LawEntry, periods: int, nominal: dict | None
) -> tuple[int, History, str | None]:
    """Run one law of a comparison in memory: (trials per update, history, error or None)."""
    law = dict(entry.law)
    if entry.model_based and nominal is not None:
        law["model"] = nominal
    # baselines may rise before they recover (or diverge, which is reported): no rising stop
    spec = base.with_(
        {"scheduler.periods": periods, "scheduler.rise_factor": 0.0}, law=law, tail=entry.tail
    )
    tpu = build(spec).law().trials_per_update
    try:
        hist = run_spec(spec, progress=False)
        error = None
    except SimulationError as exc:
        hist = exc.history if isinstance(exc.history, History) else History(build(spec).run_grid)
        kind = "diverged" if isinstance(exc, DivergenceError) else "simulation failed"
        error = f"{kind}: {exc}"
    return tpu, hist, error


def _entry_task(raw: dict, base_dir: str | None, entry: LawEntry, periods: int, nominal):  # noqa: ANN001, ANN202
    """A Dask task: one law of a comparison, its history without the law states (which
    summarise does not read and which would be megabytes per period to send back)."""
    import dataclasses

    actual = RunSpec.from_dict(raw, "<compare>", None, base_dir)
    tpu, hist, error = run_entry(actual, entry, periods, nominal)
    hist.records = [dataclasses.replace(r, law_state=None) for r in hist.records]
    hist.final_state = None
    return tpu, hist, error


def _optimum_task(raw: dict, base_dir: str | None):  # noqa: ANN202
    return _optimum(RunSpec.from_dict(raw, "<compare>", None, base_dir))


def _in_parallel(actual: RunSpec, entries: list, periods: int, nominal, workers, address):  # noqa: ANN001, ANN202
    from ..engine.cluster import dask_client

    raw, bdir = actual.to_dict(), actual.base_dir
    with dask_client(address, workers or 2) as client:
        opt = client.submit(_optimum_task, raw, bdir, pure=False)
        futures = [
            client.submit(_entry_task, raw, bdir, e, periods, nominal, pure=False) for e in entries
        ]
        return opt.result(), [f.result() for f in futures]


class CompareResult(StudyResult):
    """The outcome of :func:`compare`: ``data`` is the content of compare.json."""

    stem = "compare"

    def table(self) -> str:
        """The comparison as a Markdown table."""
        return table(self.data)

    def plot(self, ax=None):  # noqa: ANN001, ANN201
        """Cost of the nominal trials of every law against the period; returns the Figure."""
        from ..plotting.studies import plot_compare

        return plot_compare(self.data, ax=ax)


def compare(
    problem: str | RunSpec | Path = "tracking",
    *,
    periods: int = 200,
    mismatch: str | None = None,
    out: str | Path | None = None,
    laws: Sequence[LawEntry] | None = None,
    settle: float = 0.05,
    workers: int | None = None,
    address: str | None = None,
) -> CompareResult:
    """Run every law on the (possibly mismatched) plant; write into ``out`` if given.

    Parameters
    ----------
    problem : str, RunSpec or path
        A shipped problem ("tracking", "optimal", "rest-to-rest"), a spec, or a TOML file.
    periods : int
        Periods (trials) per law.
    mismatch : str, optional
        Factors on the plant's keys, e.g. "b1*1.2,KD*0.75" ("default": :data:`MISMATCH_PRESET`);
        the model-based laws keep the nominal model.
    laws : list of LawEntry, optional
        :func:`default_laws` by default.
    settle : float
        The "Δt ≤ settle from period" column's threshold [s].
    workers, address : optional
        Run the laws (and the optimum) as parallel tasks on Dask: a ``LocalCluster`` of
        ``workers`` processes, or the scheduler at ``address`` (the laws are the sweep's
        axis; the results are the same as in sequence). None, None: in this process.
    """
    if isinstance(problem, str) and problem in PROBLEMS:
        base, name = paper_spec(problem), problem
    else:
        base = load_spec(problem)
        name = base.name
    factors = parse_mismatch(mismatch)
    actual = apply_mismatch(base, factors)
    nominal = _nominal_model(base)
    entries = list(laws or default_laws(base))
    if workers is None and address is None:
        optimum, optimum_parts, solver = _optimum(actual)
        runs = [run_entry(actual, entry, periods, nominal) for entry in entries]
    else:
        (optimum, optimum_parts, solver), runs = _in_parallel(
            actual, entries, periods, nominal, workers, address
        )
    results = [
        summarise(entry, tpu, hist, optimum, error, settle)
        for entry, (tpu, hist, error) in zip(entries, runs, strict=True)
    ]
    data = {
        "problem": name,
        "periods": periods,
        "mismatch": factors,
        "optimum": optimum,
        "optimum_parts": optimum_parts,
        "optimum_solver": solver,
        "settle_threshold": settle,
        "laws": results,
    }
    result = CompareResult(data)
    if out is not None:
        result.save(out)
    return result


def _fmt(x: float | None, digits: int = 3) -> str:
    if x is None:
        return "not reached"
    if isinstance(x, int):
        return str(x)
    return "–" if not np.isfinite(x) else f"{x:.{digits}g}"


def table(data: dict) -> str:
    """A comparison's data as a Markdown table."""
    n = data["periods"]
    cols = [p for p in ("10", "50", "100", "200") if int(p) <= n] + (
        [str(n)] if n not in (10, 50, 100, 200) else []
    )
    settle = data.get("settle_threshold", 0.05)
    head = [
        "law",
        "trials/update",
        *[f"cost @ {c}" for c in cols],
        "best",
        "best / optimum",
        "period to 10x opt.",
        "period to 1.01x opt.",
        "period to 1e-4 / 1e-6",
        f"Δt ≤ {settle:g} s from period",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for r in data["laws"]:
        stop = ""
        if r["error"]:
            stop = " (stopped: " + r["error"].split(":")[0] + ")"
        cells = [
            r["name"] + stop,
            str(r["trials_per_update"]),
            *[_fmt(r["cost_at"].get(c, float("nan"))) for c in cols],
            _fmt(r["best"]),
            _fmt(r["ratio_to_optimum"], 4),
            _fmt(r["periods_to_10x"]),
            _fmt(r["periods_to_1.01x"]),
            f"{_fmt(r.get('periods_to_1e-4'))} / {_fmt(r.get('periods_to_1e-6'))}",
            _fmt(r.get("settled_period")),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    parts = data.get("optimum_parts", {})
    lines.append(
        f"Optimum (true model, {data['optimum_solver']}): {data['optimum']:.6g}"
        + (" (" + ", ".join(f"{k} {v:.4g}" for k, v in parts.items()) + ")" if parts else "")
        + ". Costs are those of the latest nominal trial at or before the period. The optimum "
        "starts at x0; in the repetitive scheme each trial starts inside the b-ball, so a law's "
        "cost can end slightly below it."
    )
    return "\n".join(lines)

"""`philc compare`: every law on the same plant and schedule, against the true optimum.

The laws and their gains are data (:func:`default_laws`); the plant can be given a parameter
mismatch against the nominal model that the model-based laws use (:func:`parse_mismatch`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..config import Setup, build, load
from ..costs import Cost
from ..errors import InvalidArgumentError, SimulationError
from ..laws import (
    HuoModelFreeLaw,
    LBFGSLaw,
    ModelGradientLaw,
    NormOptimalLaw,
    PTypeLaw,
    VariationalSymmetryLaw,
)
from ..optimum import solve_optimum
from ..plants.simulated import SimulatedPlant
from ..schedulers import History, run_repetitive
from ..simulation import simulate
from ..systems.arm import TwoLinkArm
from ..tail import ObservationTail, extend
from .runner import paper_config_path

__all__ = [
    "LawSpec",
    "default_laws",
    "parse_mismatch",
    "compare",
    "MISMATCH_PRESET",
    "PROBLEMS",
    "TAIL",
]

#: The problems `philc compare` knows (shipped configurations).
PROBLEMS = ("tracking", "optimal", "rest-to-rest")
#: The observation tail of the tail laws: T = 2 s, weight 1.
TAIL = ObservationTail(duration=2.0, weight=1.0)

#: The mismatch of ``--mismatch default``: inertia +-20 %, friction x2, KD x0.75 on the plant.
MISMATCH_PRESET = "b1*1.2,b2*0.8,b3*1.2,friction*2,KD*0.75"


@dataclass(frozen=True)
class LawSpec:
    """A law of the comparison: its name, how to build it, and what it needs."""

    name: str
    build: Callable[[Setup, object], object]  # (setup, nominal model) -> law
    trials_per_update: int
    model_based: bool
    tail: bool = False  # learns on [0, L + T] with the observation tail (philc.tail)


def default_laws(problem: str) -> list[LawSpec]:
    """The laws compared on ``problem`` ("tracking" or "optimal"), with documented gains.

    The paper's law, the model-gradient law and Huo's law use the configuration's K (and its
    eps as the probe size). P-type uses gamma = 2 on tracking (5 and 20 reach a worse best cost
    or diverge within 100 trials), 0.02 on optimal control (0.1 and 0.5 diverge) and 1 on
    rest-to-rest (not tuned), with and without a 2 Hz zero-phase Q-filter. NOILC uses r = 1e-4
    and at most 10 CG iterations per update (each costs one model JVP and one VJP). The tail
    laws (the paper's law, L-BFGS and BB on measured gradients) learn on [0, L + T] with
    :data:`TAIL` and use the configuration's K (K0) and eps; their table costs leave out the
    tail term, so that every row is the problem's own cost.
    """
    gamma = {"tracking": 2.0, "optimal": 0.02}.get(problem, 1.0)

    def paper(s: Setup, _m: object) -> object:
        return s.law()

    def ptype(cutoff: float | None) -> Callable[[Setup, object], object]:
        return lambda s, _m: PTypeLaw(s.cost, s.grid, s.grid.zeros(2), gamma, cutoff=cutoff)

    def model_grad(s: Setup, m: object) -> object:
        return ModelGradientLaw(s.cost, s.grid, s.grid.zeros(2), m, s.config["law"]["gain"])

    def noilc(s: Setup, m: object) -> object:
        return NormOptimalLaw(s.cost, s.grid, s.grid.zeros(2), m, 1e-4, rtol=1e-6, maxiter=10)

    def huo(s: Setup, _m: object) -> object:
        law = s.config["law"]
        return HuoModelFreeLaw(s.cost, s.grid, s.grid.zeros(2), law["gain"], alpha=law["eps"])

    def tailed(kind: str) -> Callable[[Setup, object], object]:
        def make(s: Setup, _m: object) -> object:
            law, support = s.config["law"], s.support
            if kind == "paper":
                return VariationalSymmetryLaw(
                    s.cost, s.grid, s.grid.zeros(2), law["gain"], law["eps"], support=support
                )
            return LBFGSLaw(
                s.cost,
                s.grid,
                s.grid.zeros(2),
                law["gain"],
                law["eps"],
                method=kind,
                support=support,
            )

        return make

    if problem not in PROBLEMS:
        raise InvalidArgumentError(f"`problem` must be one of {PROBLEMS}; got {problem!r}")
    return [
        LawSpec("variational symmetry (paper)", paper, 2, False),
        LawSpec(f"P-type (gamma {gamma:g})", ptype(None), 1, False),
        LawSpec("P-type + Q-filter 2 Hz", ptype(2.0), 1, False),
        LawSpec("Huo model-free", huo, 3, False),
        LawSpec("model gradient", model_grad, 1, True),
        LawSpec("norm-optimal (r 1e-4)", noilc, 1, True),
        LawSpec("paper + tail", tailed("paper"), 2, False, tail=True),
        LawSpec("L-BFGS + tail", tailed("lbfgs"), 2, False, tail=True),
        LawSpec("BB + tail", tailed("bb"), 2, False, tail=True),
    ]


def parse_mismatch(spec: str | None) -> dict[str, float]:
    """Parse ``"b1*1.2,friction*2,KD*0.75"`` (factors on arm parameters); "default" is the preset."""
    if spec is None or spec == "":
        return {}
    if spec == "default":
        spec = MISMATCH_PRESET
    out: dict[str, float] = {}
    for item in spec.split(","):
        key, sep, val = item.partition("*")
        key = key.strip()
        if not sep or key not in ("b1", "b2", "b3", "friction", "KP", "KD"):
            raise InvalidArgumentError(
                f"`--mismatch` items must be NAME*FACTOR with NAME in b1, b2, b3, friction, KP, KD; got {item!r}"
            )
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


def _actual_arm(arm: TwoLinkArm, factors: dict[str, float]) -> TwoLinkArm:
    changes: dict[str, object] = {}
    for key, f in factors.items():
        val = getattr(arm, key)
        changes[key] = tuple(x * f for x in val) if isinstance(val, tuple) else val * f
    return replace(arm, **changes)


def _cost_at(nominal_index: np.ndarray, nominal_cost: np.ndarray, p: int) -> float:
    sel = nominal_index <= p
    return float(nominal_cost[sel][-1]) if sel.any() else float("nan")


def _first_period(nominal_index: np.ndarray, nominal_cost: np.ndarray, level: float) -> int | None:
    hit = np.flatnonzero(nominal_cost <= level)
    return int(nominal_index[hit[0]]) if hit.size else None


def _optimum(setup: Setup, arm: TwoLinkArm, cost: Cost) -> tuple[float, dict, str]:
    """The optimum with the true (actual) arm: IPOPT, warm-started for tracking from inverse
    dynamics of the reference; L-BFGS if CasADi is missing or IPOPT fails."""
    u0 = None
    ref = cost.tracking_reference
    if ref is not None:
        g = setup.grid
        qd = np.gradient(ref, g.dt, axis=0, edge_order=2)
        u0 = arm.inverse_dynamics(ref, qd, np.gradient(qd, g.dt, axis=0, edge_order=2))
    try:
        from ..optimum_casadi import solve_optimum_casadi

        u, _, value = solve_optimum_casadi(arm, setup.grid, cost, setup.x0, u0)
        y = simulate(arm.closed_loop(), setup.grid, u, setup.x0).y  # parts from philc's model
        return value, dict(cost.value(setup.grid, u, y).parts), "CasADi/IPOPT"
    except (ImportError, RuntimeError) as exc:
        opt = solve_optimum(arm.closed_loop(), setup.grid, cost, setup.x0, u0, cost_target=1e-12)
        return opt.cost.total, dict(opt.cost.parts), f"L-BFGS ({type(exc).__name__} from IPOPT)"


def compare(
    problem: str,
    *,
    periods: int = 200,
    mismatch: str | None = None,
    out: str | Path | None = None,
    laws: list[LawSpec] | None = None,
    config: dict | None = None,
) -> dict:
    """Run every law on the (possibly mismatched) plant; write compare.json/.md/.png into ``out``.

    Returns the content of compare.json.
    """
    cfg = config or load(paper_config_path(problem))
    setup = build(cfg)
    if setup.arm is None:
        raise InvalidArgumentError("`compare` needs the two-link arm plant")
    factors = parse_mismatch(mismatch)
    actual = _actual_arm(setup.arm, factors)
    nominal_model = setup.arm.closed_loop()
    s = cfg["scheduler"]
    optimum, optimum_parts, solver = _optimum(setup, actual, setup.cost)
    results = []
    ext, ext_cost, support = extend(setup.cost, setup.grid, TAIL)
    tailed_setup = replace(setup, grid=ext, cost=ext_cost, support=support)
    for spec in laws or default_laws(problem):
        use = tailed_setup if spec.tail else setup
        law = spec.build(use, nominal_model)
        plant = SimulatedPlant(actual.closed_loop(), use.grid, setup.x0)
        error = None
        try:
            hist = run_repetitive(plant, law, use.cost, periods, s["b"], s["max_wait"])
        except SimulationError as exc:
            hist = exc.history if isinstance(exc.history, History) else History(setup.grid)
            error = str(exc)
        results.append(_summarise(spec, hist, optimum, error))
    data = {
        "problem": problem,
        "periods": periods,
        "mismatch": factors,
        "optimum": optimum,
        "optimum_parts": optimum_parts,
        "optimum_solver": solver,
        "laws": results,
    }
    if out is not None:
        _write(Path(out), data)
    return data


def _summarise(spec: LawSpec, hist: History, optimum: float, error: str | None) -> dict:
    # a tail law's cost includes its tail term: compare on the problem's own cost
    base = np.array([r.cost - r.parts.get("tail", 0.0) for r in hist.records])
    kinds = np.array(hist.kinds)
    nominal = kinds == "nominal"
    idx = np.array([r.index for r in hist.records], dtype=int)[nominal]
    nc = base[nominal]
    dts = hist.delta_t[nominal]
    row: dict = {
        "name": spec.name,
        "trials_per_update": spec.trials_per_update,
        "model_based": spec.model_based,
        "tail": spec.tail,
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
    settled = [int(i) for k, i in enumerate(idx) if np.all(dts[k:] <= 0.05)]
    row["settled_period"] = settled[0] if settled else None
    return row


def _fmt(x: float | None, digits: int = 3) -> str:
    if x is None:
        return "not reached"
    if isinstance(x, int):
        return str(x)
    return "–" if not np.isfinite(x) else f"{x:.{digits}g}"


def table(data: dict) -> str:
    """The comparison as a Markdown table."""
    n = data["periods"]
    cols = [p for p in ("10", "50", "100", "200") if int(p) <= n] + (
        [str(n)] if n not in (10, 50, 100, 200) else []
    )
    head = [
        "law",
        "trials/update",
        *[f"cost @ {c}" for c in cols],
        "best",
        "best / optimum",
        "period to 10x opt.",
        "period to 1.01x opt.",
        "period to 1e-4 / 1e-6",
        "Δt ≤ 0.05 s from period",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for r in data["laws"]:
        cells = [
            r["name"] + (" (stopped: diverged)" if r["error"] else ""),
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
    lines.append(
        f"Optimum (true model, {data['optimum_solver']}): {data['optimum']:.6g}"
        + (" (" + ", ".join(f"{k} {v:.4g}" for k, v in data.get("optimum_parts", {}).items()) + ")")
        + ". Costs are those of the latest nominal trial at or before the period. The optimum "
        "starts at x0; in the repetitive scheme each trial starts inside the b-ball, so a law's "
        "cost can end slightly below it."
    )
    return "\n".join(lines)


def _write(out: Path, data: dict) -> None:
    from ..plotting.figures import new_figure

    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.json").write_text(json.dumps(data, indent=1))
    (out / "compare.md").write_text(table(data) + "\n")
    fig, ax = new_figure(size=(7.0, 4.5))
    for r in data["laws"]:
        kinds = np.array(r["kinds"])
        idx = np.arange(1, len(kinds) + 1)[kinds == "nominal"]
        c = np.array(r["costs"])[kinds == "nominal"]
        ax.semilogy(idx, c, label=r["name"])
    ax.axhline(max(data["optimum"], 1e-300), color="k", ls=":", label="optimum")
    title = f"{data['problem']}: cost of the nominal trials"
    if data["mismatch"]:
        title += " (plant " + ", ".join(f"{k}x{v:g}" for k, v in data["mismatch"].items()) + ")"
    ax.set(xlabel="period (trials run)", ylabel=r"cost $\Gamma$", title=title)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    for ext in ("png", "pdf"):
        fig.savefig(out / f"compare.{ext}", dpi=150)

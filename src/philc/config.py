"""Run configurations: TOML in, validated and fully resolved, built into plant, cost and law.

A configuration has the tables ``[plant]``, ``[feedback]``, ``[grid]``, ``[cost.<term>]``
(one or more of ``tracking``, ``via_points``, ``time_symmetry``, ``input_energy``), ``[law]``
and ``[scheduler]``; every key has a default (see :data:`DEFAULTS`) except the cost terms, and
unknown keys are errors. :func:`resolve` writes every default out, so a stored configuration
reproduces its run exactly. Errors name the file, the key, its line and the value at fault.
"""

from __future__ import annotations

import copy
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .costs import Cost, InputEnergy, TimeSymmetry, Tracking, ViaPoints
from .errors import InvalidArgumentError
from .experiments.references import TRACKING_VARIANTS, tracking_reference
from .laws.base import GainSchedule
from .laws.gradient import VariationalSymmetryLaw
from .plants.simulated import SimulatedPlant
from .signals import TimeGrid
from .systems import TwoLinkArm, mass_spring_damper_chain, pd_feedback
from .systems.porthamiltonian import PortHamiltonianSystem

__all__ = ["ConfigError", "DEFAULTS", "load", "resolve", "build", "Setup"]

REQUIRED = object()

DEFAULTS: dict[str, Any] = {
    "name": "run",
    "plant": {"model": "two-link-arm", "x0": None},  # x0 = None: zeros; see PLANT_DEFAULTS
    "feedback": {"KP": [20.0, 10.0], "KD": [12.0, 3.5]},
    "grid": {"L": 4.0, "dt": 1e-3},
    "cost": {},
    "law": {"kind": "variational-symmetry", "gain": 120.0, "gain_decay": 0.0, "eps": 1.0},
    "scheduler": {"kind": "repetitive", "b": 0.05, "max_wait": 20.0, "periods": 200},
}

#: The keys of [plant] by model, besides "model" and "x0".
PLANT_DEFAULTS: dict[str, dict[str, Any]] = {
    "two-link-arm": {"b1": 2.292, "b2": 0.600, "b3": 0.750, "friction": [0.5, 0.5]},
    # a chain of masses: wall -k1- m1 -k2- m2 ..., each damped to ground; one mass = single msd
    "mass-spring-damper": {"masses": [1.0], "stiffnesses": [1.0], "dampings": [0.1]},
    # an MJCF model run by MuJoCo; file = "paper-arm" is the shipped MJCF of the paper's arm,
    # another path is relative to the configuration file; substeps = 0 keeps the model's timestep
    "mujoco": {
        "file": "paper-arm",
        "actuators": ["tau1", "tau2"],
        "joints": ["theta1", "theta2"],
        "substeps": 0,
        "state": "qp",
    },
}

COST_DEFAULTS: dict[str, dict[str, Any]] = {
    "tracking": {"reference": "continuous", "weight": 1.0},
    "via_points": {"times": REQUIRED, "values": REQUIRED, "half_width": 0.1, "weight": 1.0},
    "time_symmetry": {"weight": 1.0},
    "input_energy": {"weight": 1.0},
}


class ConfigError(InvalidArgumentError):
    """A configuration file or value is malformed; the message names file, key and line."""


def _line_of(text: str | None, table: str, key: str | None) -> int | None:
    """The line of ``key`` in ``[table]`` (or of the table header), 1-based, if found."""
    if text is None:
        return None
    lines = text.splitlines()
    header = re.compile(r"^\s*\[\s*" + re.escape(table) + r"\s*\]\s*(#.*)?$") if table else None
    start = 0
    if header is not None:
        for i, line in enumerate(lines):
            if header.match(line):
                start = i
                break
        else:
            return None
        if key is None:
            return start + 1
    pat = re.compile(r"^\s*" + re.escape(key or "") + r"\s*=")
    for i in range(start, len(lines)):
        if i > start and lines[i].lstrip().startswith("[") and header is not None:
            break
        if pat.match(lines[i]):
            return i + 1
    return None


class _Ctx:
    def __init__(self, source: str, text: str | None) -> None:
        self.source, self.text = source, text

    def error(self, table: str, key: str | None, msg: str) -> ConfigError:
        where = f"[{table}]" if table else "top level"
        what = f"{where} {key}" if key else where
        line = _line_of(self.text, table, key)
        at = f" (line {line})" if line else ""
        return ConfigError(f"{self.source}: {what}{at}: {msg}")


def _merge(ctx: _Ctx, table: str, given: dict, defaults: dict) -> dict:
    out = copy.deepcopy(defaults)
    for key, value in given.items():
        if key not in defaults:
            raise ctx.error(table, key, f"unknown key; expected one of {sorted(defaults)}")
        out[key] = value
    for key, value in out.items():
        if value is REQUIRED:
            raise ctx.error(table, None, f"missing required key `{key}`")
    return out


def resolve(raw: dict[str, Any], source: str = "<config>", text: str | None = None) -> dict:
    """Validate ``raw`` and return the configuration with every default written out."""
    ctx = _Ctx(source, text)
    if not isinstance(raw, dict):
        raise ConfigError(f"{source}: the configuration must be a table")
    for key in raw:
        if key not in DEFAULTS:
            raise ctx.error("", key, f"unknown key; expected one of {sorted(DEFAULTS)}")
    cfg: dict[str, Any] = {"name": str(raw.get("name", DEFAULTS["name"]))}
    for table in ("plant", "feedback", "grid", "law", "scheduler"):
        given = raw.get(table, {})
        if not isinstance(given, dict):
            raise ctx.error("", table, "must be a table")
        defaults = DEFAULTS[table]
        if table == "plant":
            model = given.get("model", defaults["model"])
            if model not in PLANT_DEFAULTS:
                raise ctx.error(
                    "plant", "model", f"must be one of {sorted(PLANT_DEFAULTS)}; got {model!r}"
                )
            defaults = {**defaults, **PLANT_DEFAULTS[model]}
        cfg[table] = _merge(ctx, table, given, defaults)
    costs = raw.get("cost", {})
    if not isinstance(costs, dict) or not costs:
        raise ctx.error(
            "", "cost", f"needs at least one [cost.<term>] table, of {sorted(COST_DEFAULTS)}"
        )
    cfg["cost"] = {}
    for term, given in costs.items():
        if term not in COST_DEFAULTS:
            raise ctx.error(
                f"cost.{term}", None, f"unknown cost term; expected one of {sorted(COST_DEFAULTS)}"
            )
        if not isinstance(given, dict):
            raise ctx.error("cost", term, "must be a table")
        cfg["cost"][term] = _merge(ctx, f"cost.{term}", given, COST_DEFAULTS[term])
    _check_values(ctx, cfg, text)
    return cfg


def _number(
    ctx: _Ctx,
    table: str,
    key: str,
    value: Any,
    *,
    positive: bool = False,
    nonnegative: bool = False,
) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ctx.error(table, key, f"must be a finite number; got {value!r}")
    if positive and value <= 0:
        raise ctx.error(table, key, f"must be positive; got {value!r}")
    if nonnegative and value < 0:
        raise ctx.error(table, key, f"must be non-negative; got {value!r}")
    return float(value)


def _vector(
    ctx: _Ctx, table: str, key: str, value: Any, n: int | None = None, nonnegative: bool = False
) -> list[float]:
    vals = value if isinstance(value, list) else [value]
    out = [_number(ctx, table, key, x, nonnegative=nonnegative) for x in vals]
    if n is not None and len(out) != n:
        raise ctx.error(table, key, f"must have {n} entries; got {len(out)}")
    return out


def _check_values(ctx: _Ctx, cfg: dict, text: str | None = None) -> None:
    p = cfg["plant"]
    if p["model"] == "two-link-arm":
        for k in ("b1", "b2"):
            _number(ctx, "plant", k, p[k], positive=True)
        _number(ctx, "plant", "b3", p["b3"])
        _vector(ctx, "plant", "friction", p["friction"], 2, nonnegative=True)
        n_dof = 2
    elif p["model"] == "mujoco":
        for k in ("actuators", "joints"):
            if (
                not isinstance(p[k], list)
                or not p[k]
                or not all(isinstance(x, (str, int)) for x in p[k])
            ):
                raise ctx.error(
                    "plant", k, f"must be a non-empty list of names or indices; got {p[k]!r}"
                )
        n_dof = len(p["joints"])
        if len(p["actuators"]) != n_dof:
            raise ctx.error("plant", "actuators", f"must name one actuator per joint ({n_dof})")
        if (
            isinstance(p["substeps"], bool)
            or not isinstance(p["substeps"], int)
            or p["substeps"] < 0
        ):
            raise ctx.error(
                "plant", "substeps", f"must be a whole number >= 0; got {p['substeps']!r}"
            )
        if p["state"] not in ("qp", "qv"):
            raise ctx.error("plant", "state", f"must be 'qp' or 'qv'; got {p['state']!r}")
        if not isinstance(p["file"], str):
            raise ctx.error("plant", "file", f"must be a path or 'paper-arm'; got {p['file']!r}")
        if p["file"] != "paper-arm" and text is not None:
            path = Path(p["file"])
            if not path.is_absolute() and ctx.source and ctx.source != "<config>":
                path = Path(ctx.source).parent / path
            if not path.is_file():
                raise ctx.error("plant", "file", f"no such MJCF file: {path}")
            p["file"] = str(path.resolve())
    else:
        n_dof = len(_vector(ctx, "plant", "masses", p["masses"]))
        for k in ("stiffnesses", "dampings"):
            _vector(ctx, "plant", k, p[k], n_dof, nonnegative=True)
    if p["x0"] is not None:
        _vector(ctx, "plant", "x0", p["x0"], 2 * n_dof)
    for k in ("KP", "KD"):
        _vector(ctx, "feedback", k, cfg["feedback"][k], n_dof, nonnegative=True)
    g = cfg["grid"]
    L = _number(ctx, "grid", "L", g["L"], positive=True)
    dt = _number(ctx, "grid", "dt", g["dt"], positive=True)
    if abs(L / dt - round(L / dt)) > 1e-9 * max(1.0, L / dt):
        raise ctx.error("grid", "dt", f"must divide L = {L} into whole steps; got {dt}")
    law = cfg["law"]
    if law["kind"] != "variational-symmetry":
        raise ctx.error("law", "kind", f"must be 'variational-symmetry'; got {law['kind']!r}")
    gains = _vector(ctx, "law", "gain", law["gain"], nonnegative=True)
    if len(gains) not in (1, n_dof):
        raise ctx.error(
            "law", "gain", f"must be a number or {n_dof} per-channel values; got {len(gains)}"
        )
    _number(ctx, "law", "gain_decay", law["gain_decay"], nonnegative=True)
    _number(ctx, "law", "eps", law["eps"], positive=True)
    s = cfg["scheduler"]
    if s["kind"] not in ("repetitive", "ilc"):
        raise ctx.error("scheduler", "kind", f"must be 'repetitive' or 'ilc'; got {s['kind']!r}")
    _number(ctx, "scheduler", "b", s["b"], positive=True)
    _number(ctx, "scheduler", "max_wait", s["max_wait"], positive=True)
    if isinstance(s["periods"], bool) or not isinstance(s["periods"], int) or s["periods"] < 1:
        raise ctx.error("scheduler", "periods", f"must be a positive integer; got {s['periods']!r}")
    for term, t in cfg["cost"].items():
        _number(ctx, f"cost.{term}", "weight", t["weight"], nonnegative=True)
    if "tracking" in cfg["cost"]:
        ref = cfg["cost"]["tracking"]["reference"]
        if isinstance(ref, str):
            if ref not in TRACKING_VARIANTS:
                raise ctx.error(
                    "cost.tracking",
                    "reference",
                    f"must be one of {TRACKING_VARIANTS} or a table; got {ref!r}",
                )
        elif isinstance(ref, dict):
            if set(ref) != {"t", "values"}:
                raise ctx.error(
                    "cost.tracking", "reference", "a table reference needs exactly `t` and `values`"
                )
        else:
            raise ctx.error("cost.tracking", "reference", f"must be a name or a table; got {ref!r}")
    if "via_points" in cfg["cost"]:
        vp = cfg["cost"]["via_points"]
        times = _vector(ctx, "cost.via_points", "times", vp["times"])
        if any(t < 0 or t > L for t in times):
            raise ctx.error(
                "cost.via_points", "times", f"must lie in [0, L] = [0, {L}]; got {times}"
            )
        vals = vp["values"]
        if not isinstance(vals, list) or len(vals) != len(times):
            raise ctx.error(
                "cost.via_points", "values", f"must have one row per time ({len(times)})"
            )
        for row in vals:
            _vector(ctx, "cost.via_points", "values", row, n_dof)
        _number(ctx, "cost.via_points", "half_width", vp["half_width"], positive=True)


def load(path: str | Path) -> dict:
    """Read and resolve a TOML configuration file."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no such configuration file")
    text = p.read_text()
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    return resolve(raw, str(p), text)


@dataclass(frozen=True)
class Setup:
    """What a resolved configuration builds: everything a scheduler needs."""

    config: dict
    system: PortHamiltonianSystem | None
    grid: TimeGrid
    cost: Cost
    x0: np.ndarray
    arm: TwoLinkArm | None
    support: int | None = None  # with an observation tail: nodes of [0, L] (philc.tail)

    def plant(self):  # noqa: ANN201 - a SimulatedPlant or a MujocoPlant
        """A fresh plant at x0: simulated from the system, or the MuJoCo model."""
        p = self.config["plant"]
        if p["model"] == "mujoco":
            from .plants.mujoco_plant import MujocoPlant, paper_arm_mjcf

            fb = self.config["feedback"]
            path = paper_arm_mjcf() if p["file"] == "paper-arm" else p["file"]
            return MujocoPlant(
                path,
                self.grid,
                p["actuators"],
                p["joints"],
                fb["KP"],
                fb["KD"],
                substeps=p["substeps"] or None,
                state=p["state"],
                x0=self.x0,
            )
        return SimulatedPlant(self.system, self.grid, self.x0)

    @property
    def cost_channels(self) -> int:
        """Number of input channels m."""
        return self.x0.size // 2

    def law(self) -> VariationalSymmetryLaw:
        """A fresh law from u = 0."""
        law = self.config["law"]
        gain = np.asarray(law["gain"], dtype=float)
        decay = float(law["gain_decay"])
        sched = gain if decay == 0.0 else (lambda i: gain / (1.0 + i) ** decay)
        m = self.cost_channels
        return VariationalSymmetryLaw(
            self.cost, self.grid, self.grid.zeros(m), GainSchedule(sched, m), float(law["eps"])
        )


def _reference(grid: TimeGrid, ref: Any, m: int) -> np.ndarray:
    if isinstance(ref, str):
        return tracking_reference(grid.t, grid.L, ref)
    t = np.asarray(ref["t"], dtype=float)
    vals = np.asarray(ref["values"], dtype=float).reshape(t.size, -1)
    if vals.shape[1] != m:
        raise ConfigError(f"[cost.tracking] reference: values must have {m} columns")
    return np.stack([np.interp(grid.t, t, vals[:, j]) for j in range(m)], axis=1)


def build(cfg: dict) -> Setup:
    """Build the system, grid, cost and initial state of a resolved configuration."""
    p, fb = cfg["plant"], cfg["feedback"]
    arm = None
    if p["model"] == "two-link-arm":
        arm = TwoLinkArm(
            p["b1"], p["b2"], p["b3"], tuple(p["friction"]), tuple(fb["KP"]), tuple(fb["KD"])
        )
        system = arm.closed_loop()
    elif p["model"] == "mujoco":
        system = None
    else:
        open_ = mass_spring_damper_chain(p["masses"], p["stiffnesses"], p["dampings"])
        system = pd_feedback(open_, fb["KP"], fb["KD"])
    grid = TimeGrid(cfg["grid"]["L"], cfg["grid"]["dt"])
    m = len(p["joints"]) if system is None else system.n_inputs
    terms = []
    for name, t in cfg["cost"].items():
        if name == "tracking":
            terms.append(Tracking(_reference(grid, t["reference"], m), t["weight"]))
        elif name == "via_points":
            terms.append(
                ViaPoints.from_points(grid, t["times"], t["values"], t["half_width"], t["weight"])
            )
        elif name == "time_symmetry":
            terms.append(TimeSymmetry(t["weight"]))
        else:
            terms.append(InputEnergy(t["weight"]))
    x0 = np.zeros(2 * m) if p["x0"] is None else np.asarray(p["x0"], dtype=float)
    return Setup(cfg, system, grid, Cost(*terms), x0, arm)

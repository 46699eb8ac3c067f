r"""The run description: one frozen, validated spec of a learning run, from TOML or Python.

A run configuration has the tables ``[plant]``, ``[feedback]``, ``[grid]``, ``[cost.<term>]``
(one or more), ``[tail]`` (optional), ``[law]`` (with ``[law.model]`` for model-based laws),
``[scheduler]`` and ``[noise]`` (optional), and the top-level keys ``name`` and ``plugins``.
Every key is listed with its default and meaning in ``docs/config.md``. Unknown keys are
errors; an error names the file, the table, the key, its line and the value at fault::

    spec = RunSpec.from_toml("tracking.toml")
    spec.law.kind, spec.law["gain"]                  # "variational-symmetry", 120.0
    other = spec.with_({"law.gain": 60.0, "scheduler.b": 0.02})   # validated again
    spec.fingerprint()                               # SHA-256 of what determines the results

After validation nothing reads the raw dict: builders, runners, reports and plots take the spec.
"""

from __future__ import annotations

import copy
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..params import Context
from .kinds import COSTS, LAWS, PLANTS, SCHEDULERS
from .reading import (
    Where,
    check_time_scale,
    load_plugins,
    model_table,
    pick_kind,
    read_params,
    validate_kind,
)
from .schema import ConfigError
from .tables import (
    GRID_PARAMS,
    LATER_KEYS,
    NOISE_PARAMS,
    NOT_FINGERPRINTED,
    SAFETY_PARAMS,
    TAIL_PARAMS,
    TOP_KEYS,
    Section,
    _feedback_params,
    read_toml,
)

__all__ = [
    "RunSpec",
    "Section",
    "ConfigError",
    "load_spec",
    "read_toml",
    "TAIL_PARAMS",
    "NOISE_PARAMS",
    "GRID_PARAMS",
]


@dataclass(frozen=True)
class RunSpec:
    """A validated, fully resolved description of one learning run (see the module docstring).

    Build it with :meth:`from_toml`, :meth:`from_dict` or :meth:`with_`; every default is
    written out, so :meth:`to_toml` reproduces the run exactly.

    Examples
    --------
    >>> spec = RunSpec.from_dict({"name": "demo", "grid": {"dt": 0.01}, "cost": {"tracking": {}}})
    >>> spec.name, spec.grid["L"], spec.grid["dt"], spec.law["kind"]
    ('demo', 4.0, 0.01, 'variational-symmetry')
    >>> print(spec.with_({"law.gain": 60.0}).to_toml().split("[law]")[1].split("[")[0].strip())
    kind = "variational-symmetry"
    gain = 60.0
    gain_decay = 0.0
    eps = 1.0
    repeats = 1
    anneal = false
    """

    name: str
    plant: Section
    feedback: Section
    grid: Section
    cost: tuple[Section, ...]
    law: Section
    scheduler: Section
    tail: Section | None = None
    noise: Section | None = None
    safety: Section | None = None
    device: Section | None = None
    plugins: tuple[str, ...] = ()
    base_dir: str | None = field(default=None, compare=False)

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_dict(
        cls,
        raw: Mapping[str, Any],
        source: str = "<config>",
        text: str | None = None,
        base_dir: str | Path | None = None,
    ) -> RunSpec:
        """Validate a configuration dict (as ``tomllib`` gives it) and resolve every default."""
        w = Where(source, text)
        if not isinstance(raw, Mapping):
            raise ConfigError(
                f"{source}: the configuration must be a table; got {type(raw).__name__}"
            )
        raw = copy.deepcopy(dict(raw))
        for key in raw:
            if key not in TOP_KEYS:
                raise w.error("", key, f"unknown key; expected one of {sorted(TOP_KEYS)}")
        bdir = Path(base_dir) if base_dir is not None else None
        plugins = load_plugins(w, raw.get("plugins"), bdir)
        name = raw.get("name", "run")
        if not isinstance(name, str) or not name or "/" in name:
            raise w.error("", "name", f"must be a non-empty string without '/'; got {name!r}")
        ctx = Context(base_dir=bdir)
        # plant
        given = raw.get("plant", {})
        if not isinstance(given, dict):
            raise w.error("", "plant", "must be a table")
        pk = pick_kind(w, PLANTS, "plant", given, "two-link-arm")
        pp = read_params(w, "plant", given, pk.params, ctx, skip=("model",))
        validate_kind(w, pk, "plant", pp)
        m = pk.n_channels(pp)
        ctx.n_channels = m
        if pp.get("x0") is not None and len(pp["x0"]) != 2 * m:
            raise w.error(
                "plant",
                "x0",
                f"must have {2 * m} entries (q and p of {m} joints); got {len(pp['x0'])}",
            )
        plant = Section(pk.name, {"model": pk.name, **pp})
        # feedback
        fdef = pk.feedback_default(pp)
        feedback = Section(
            None, read_params(w, "feedback", raw.get("feedback"), _feedback_params(fdef), ctx)
        )
        if feedback["gravity_compensation"] and not pk.gravity:
            raise w.error(
                "feedback",
                "gravity_compensation",
                f"plant model {pk.name!r} has no gravity to compensate; models with gravity: "
                f"{[k.name for k in PLANTS.kinds() if k.gravity]}",
            )
        # grid
        g = read_params(w, "grid", raw.get("grid"), GRID_PARAMS, ctx)
        steps = g["L"] / g["dt"]
        if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
            raise w.error("grid", "dt", f"must divide L = {g['L']} into whole steps; got {g['dt']}")
        ctx.L, ctx.dt = g["L"], g["dt"]
        grid = Section(None, g)
        if pp.get("input_delay", 0.0) >= g["L"]:
            raise w.error(
                "plant",
                "input_delay",
                f"must be shorter than the period L = {g['L']} s; got {pp['input_delay']}",
            )
        # cost
        costs = raw.get("cost", {})
        if not isinstance(costs, dict) or not costs:
            raise w.error("", "cost", f"needs at least one [cost.<term>] table, of {COSTS.names()}")
        terms = []
        for term, tgiven in costs.items():
            if term not in COSTS:
                raise w.error(
                    f"cost.{term}", None, f"unknown cost term; expected one of {COSTS.names()}"
                )
            if not isinstance(tgiven, dict):
                raise w.error("cost", term, "must be a table")
            tk = COSTS[term]
            tp = read_params(w, f"cost.{term}", tgiven, tk.params, ctx)
            validate_kind(w, tk, f"cost.{term}", tp)
            terms.append(Section(term, tp))
        # tail, noise
        tail = (
            None
            if raw.get("tail") is None
            else Section(None, read_params(w, "tail", raw["tail"], TAIL_PARAMS, ctx))
        )
        noise = (
            None
            if raw.get("noise") is None
            else Section(None, read_params(w, "noise", raw["noise"], NOISE_PARAMS, ctx))
        )
        safety = (
            None
            if raw.get("safety") is None
            else Section(None, read_params(w, "safety", raw["safety"], SAFETY_PARAMS, ctx))
        )
        if safety is not None:
            lo, hi = safety.get("y_lower"), safety.get("y_upper")
            if lo is not None and hi is not None and np.any(np.asarray(lo) >= np.asarray(hi)):
                raise w.error("safety", "y_upper", f"must be above y_lower {lo}; got {hi}")
        from .device_kind import DEVICE_PARAMS

        is_device = PLANTS[plant.kind].device
        if raw.get("device") is not None and not is_device:
            raise w.error("device", None, 'is for [plant] model = "device" only')
        device = (
            Section(None, read_params(w, "device", raw.get("device") or {}, DEVICE_PARAMS, ctx))
            if is_device
            else None
        )
        if is_device and (noise is not None or plant.get("input_delay")):
            raise w.error(
                "noise", None, "a device measures its own noise: [noise] is for simulated plants"
            )
        # law
        lgiven = raw.get("law", {})
        if not isinstance(lgiven, dict):
            raise w.error("", "law", "must be a table")
        lk = pick_kind(w, LAWS, "law", lgiven, "variational-symmetry")
        lp = read_params(
            w,
            "law",
            {k: v for k, v in lgiven.items() if k != "model"},
            {k: p for k, p in lk.params.items() if k != "model"},
            ctx,
            skip=("kind", "model"),
        )
        if "model" in lk.params:
            lp["model"] = model_table(w, lgiven.get("model"), plant, feedback, ctx)
        elif "model" in lgiven:
            raise w.error("law", "model", f"law {lk.name!r} is model-free: it takes no [law.model]")
        if tail is not None and not lk.tail:
            tailed = [k.name for k in LAWS.kinds() if k.tail]
            raise w.error(
                "tail",
                None,
                f"law {lk.name!r} cannot learn with the observation tail; use one of {tailed}",
            )
        law = Section(lk.name, {"kind": lk.name, **lp})
        # scheduler
        sgiven = raw.get("scheduler", {})
        if not isinstance(sgiven, dict):
            raise w.error("", "scheduler", "must be a table")
        sk = pick_kind(w, SCHEDULERS, "scheduler", sgiven, "repetitive")
        sp = read_params(w, "scheduler", sgiven, sk.params, ctx, skip=("kind",))
        validate_kind(w, sk, "scheduler", sp)
        if sp.get("rest_point") is not None and len(sp["rest_point"]) != 2 * m:
            raise w.error(
                "scheduler",
                "rest_point",
                f"must have {2 * m} entries (the state); got {len(sp['rest_point'])}",
            )
        check_time_scale(w, g, sp)
        scheduler = Section(sk.name, {"kind": sk.name, **sp})
        return cls(
            name,
            plant,
            feedback,
            grid,
            tuple(terms),
            law,
            scheduler,
            tail,
            noise,
            safety,
            device,
            tuple(plugins),
            None if bdir is None else str(bdir),
        )

    @classmethod
    def from_toml(cls, path: str | Path) -> RunSpec:
        """Read and validate a TOML configuration file."""
        p = Path(path)
        raw, text = read_toml(p, "configuration")
        return cls.from_dict(raw, str(p), text, p.parent.resolve())

    # -- views ----------------------------------------------------------------------------
    @property
    def n_channels(self) -> int:
        """Number of input (and output) channels m."""
        return PLANTS[self.plant.kind].n_channels(self.plant.to_dict())

    @property
    def channel_names(self) -> list[str]:
        """Names of the output channels (the plant's joints)."""
        fn = PLANTS[self.plant.kind].channel_names
        names = fn(self.plant.to_dict()) if fn else None
        return list(names) if names else [f"y{i + 1}" for i in range(self.n_channels)]

    @property
    def periods(self) -> int:
        """The planned number of periods."""
        return int(self.scheduler["periods"])

    def term(self, name: str) -> Section | None:
        """The cost term ``name``'s table, or None."""
        return next((t for t in self.cost if t.kind == name), None)

    def to_dict(self) -> dict[str, Any]:
        """The resolved configuration (every default written out, None entries left out)."""
        out: dict[str, Any] = {"name": self.name}
        if self.plugins:
            out["plugins"] = list(self.plugins)
        out["plant"] = self.plant.to_dict()
        out["feedback"] = self.feedback.to_dict()
        out["grid"] = self.grid.to_dict()
        out["cost"] = {t.kind: t.to_dict() for t in self.cost}
        if self.tail is not None:
            out["tail"] = self.tail.to_dict()
        out["law"] = self.law.to_dict()
        out["scheduler"] = self.scheduler.to_dict()
        if self.noise is not None:
            out["noise"] = self.noise.to_dict()
        if self.safety is not None:
            out["safety"] = self.safety.to_dict()
        if self.device is not None:
            out["device"] = self.device.to_dict()
        return out

    def to_toml(self) -> str:
        """The resolved configuration as TOML text."""
        import tomli_w

        return tomli_w.dumps(self.to_dict())

    def with_(self, changes: Mapping[str, Any] | None = None, **sections: Any) -> RunSpec:
        """A new spec with dotted keys changed (``{"law.gain": 60}``), validated again.

        A value of None removes the key (its default then applies); ``law.kind`` or
        ``plant.model`` changes drop the old kind's keys that the new kind does not take.
        Whole sections may be given as keywords (``law={"kind": "lbfgs"}``, ``tail=None``).
        """
        raw = self.to_dict()
        for key, value in sections.items():
            if value is None:
                raw.pop(key, None)
            else:
                raw[key] = copy.deepcopy(value)
        ordered = sorted(
            (changes or {}).items(), key=lambda kv: not kv[0].endswith((".kind", ".model"))
        )
        for dotted, value in ordered:
            parts = dotted.split(".")
            node = raw
            for p in parts[:-1]:
                if not isinstance(node.get(p, {}), dict):
                    raise ConfigError(f"`{dotted}`: {p} is not a table")
                node = node.setdefault(p, {})
            last = parts[-1]
            if value is None:
                node.pop(last, None)
                continue
            if last in ("kind", "model") and node.get(last) != value and len(parts) == 2:
                node.clear()
            node[last] = copy.deepcopy(value)
        return RunSpec.from_dict(raw, f"<{self.name} with changes>", None, self.base_dir)

    # -- identity -------------------------------------------------------------------------
    def flat(self) -> dict[str, Any]:
        """The resolved configuration as ``{"dotted.key": value}``."""
        out: dict[str, Any] = {}

        def walk(prefix: str, node: Any) -> None:
            if isinstance(node, dict):
                for k, v in node.items():
                    walk(f"{prefix}.{k}" if prefix else k, v)
            else:
                out[prefix] = node

        walk("", self.to_dict())
        return out

    def fingerprint(self) -> str:
        """SHA-256 of every key that determines the run's numbers (not ``name`` or
        ``scheduler.periods``)."""
        flat = {
            k: v
            for k, v in self.flat().items()
            if k not in NOT_FINGERPRINTED and not (k in LATER_KEYS and v == LATER_KEYS[k])
        }
        return hashlib.sha256(json.dumps(flat, sort_keys=True).encode()).hexdigest()

    def diff(self, other: RunSpec) -> list[tuple[str, Any, Any]]:
        """``(key, value here, value there)`` for every key that differs (``None``: absent)."""
        a, b = self.flat(), other.flat()
        return [(k, a.get(k), b.get(k)) for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]


def load_spec(config: RunSpec | Mapping[str, Any] | str | Path) -> RunSpec:
    """A spec from a spec, a configuration dict or a TOML path.

    Examples
    --------
    >>> load_spec({"name": "s", "cost": {"tracking": {}}}).name     # a dict, a TOML path or a RunSpec
    's'
    """
    if isinstance(config, RunSpec):
        return config
    if isinstance(config, (str, Path)):
        return RunSpec.from_toml(config)
    return RunSpec.from_dict(config)

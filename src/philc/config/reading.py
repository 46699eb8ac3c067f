"""Reading a run description's tables: where a value came from (for errors naming file,
table, key and line), a table's keys checked against its parameters, the kind a table names,
plugins, ``[law.model]`` and the run's length in grid steps."""

from __future__ import annotations

import copy
import hashlib
import importlib
import importlib.util
import re
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..params import REQUIRED, Context, Param
from .kinds import PLANTS
from .schema import ConfigError, K, Kind, Registry
from .tables import FEEDBACK_KEYS, MAX_STEPS, Section, _feedback_params

__all__ = [
    "Where",
    "check_time_scale",
    "load_plugins",
    "model_table",
    "pick_kind",
    "read_params",
    "validate_kind",
]


class Where:
    """Where a value came from, for error messages: file, table, key, line."""

    def __init__(self, source: str, text: str | None) -> None:
        self.source, self.text = source, text

    def line(self, table: str, key: str | None) -> int | None:
        if self.text is None:
            return None
        lines = self.text.splitlines()
        start = 0
        if table:
            header = re.compile(r"^\s*\[\s*" + re.escape(table) + r"\s*\]\s*(#.*)?$")
            found = [i for i, ln in enumerate(lines) if header.match(ln)]
            if not found:
                return None
            start = found[0]
            if key is None:
                return start + 1
        pat = re.compile(r"^\s*\"?" + re.escape(key or "") + r"\"?\s*=")
        for i in range(start, len(lines)):
            if i > start and table and lines[i].lstrip().startswith("["):
                break
            if pat.match(lines[i]):
                return i + 1
        return None

    def error(self, table: str, key: str | None, msg: str) -> ConfigError:
        where = f"[{table}]" if table else "top level"
        what = f"{where} {key}" if key else where
        line = self.line(table, key)
        at = f" (line {line})" if line else ""
        return ConfigError(f"{self.source}: {what}{at}: {msg}")


def read_params(
    w: Where, table: str, given: Any, params: Mapping[str, Param], ctx: Context, skip: tuple = ()
) -> dict[str, Any]:
    if given is None:
        given = {}
    if not isinstance(given, dict):
        raise w.error("", table, f"must be a table; got {given!r}")
    known = sorted([*params, *skip])
    for key in given:
        if key not in params and key not in skip:
            raise w.error(table, key, f"unknown key; expected one of {known}")
    out: dict[str, Any] = {}
    for key, p in params.items():
        value = given.get(key, copy.deepcopy(p.default))
        if value is REQUIRED:
            raise w.error(table, None, f"missing required key `{key}` ({p.doc})")
        try:
            out[key] = p.check(value, ctx)
        except ValueError as exc:
            raise w.error(table, key, str(exc)) from None
    return out


def pick_kind(w: Where, registry: Registry[K], table: str, given: dict, default: str) -> K:
    name = given.get(registry.key, default)
    if name not in registry:
        raise w.error(table, registry.key, f"must be one of {registry.names()}; got {name!r}")
    return registry[name]


def validate_kind(w: Where, kind: Kind, table: str, params: dict) -> None:
    try:
        kind.validate(params)
    except ValueError as exc:
        raise w.error(table, None, str(exc)) from None


def load_plugins(w: Where, plugins: Any, base_dir: Path | None) -> list[str]:
    if plugins is None:
        return []
    if not isinstance(plugins, list) or not all(isinstance(p, str) for p in plugins):
        raise w.error(
            "", "plugins", f"must be a list of module names or .py paths; got {plugins!r}"
        )
    resolved = []
    for item in plugins:
        try:
            if item.endswith(".py"):
                path = Context(base_dir=base_dir).resolve(item)
                if not path.is_file():
                    raise FileNotFoundError(f"no such file: {path}")
                item = str(path.resolve())
                name = f"philc_plugin_{hashlib.sha1(str(path.resolve()).encode()).hexdigest()[:12]}"
                if name not in sys.modules:
                    spec = importlib.util.spec_from_file_location(name, path)
                    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
                    sys.modules[name] = module
                    spec.loader.exec_module(module)  # type: ignore[union-attr]
            else:
                importlib.import_module(item)
        except Exception as exc:  # noqa: BLE001 - the user's plugin: report what it raised
            raise w.error(
                "", "plugins", f"importing {item!r} failed: {type(exc).__name__}: {exc}"
            ) from None
        resolved.append(item)
    return resolved


def model_table(w: Where, given: Any, plant: Section, feedback: Section, ctx: Context) -> dict:
    """``[law.model]``: the keys of [plant] (and KP, KD), defaulting to the plant's own."""
    given = {} if given is None else given
    if not isinstance(given, dict):
        raise w.error("law", "model", f"must be a table with the keys of [plant]; got {given!r}")
    name = given.get("model", plant.kind)
    if name not in PLANTS:
        raise w.error("law.model", "model", f"must be one of {PLANTS.names()}; got {name!r}")
    kind = PLANTS[name]
    base = plant.to_dict() if name == plant.kind else {}
    base.pop("model", None)
    merged = {**base, **{k: v for k, v in given.items() if k not in ("model", *FEEDBACK_KEYS)}}
    params = read_params(w, "law.model", merged, kind.params, ctx)
    validate_kind(w, kind, "law.model", params)
    if not kind.linearisable:
        usable = [k.name for k in PLANTS.kinds() if k.linearisable]
        raise w.error(
            "law.model",
            "model",
            f"a model-based law needs a model it can linearise (one of {usable}); "
            f"{name!r} is not one",
        )
    if kind.n_channels(params) != ctx.n_channels:
        raise w.error(
            "law.model", None, f"the model must have {ctx.n_channels} inputs like the plant"
        )
    fb = {k: given.get(k, feedback[k]) for k in FEEDBACK_KEYS}
    fb = read_params(w, "law.model", fb, _feedback_params(None), ctx)
    return {"model": name, **params, **fb}


def check_time_scale(w: Where, grid: dict, sched: dict) -> None:
    """max_wait and the whole run, counted in grid steps, must stay below MAX_STEPS."""
    dt = grid["dt"]
    wait = sched.get("max_wait")
    if wait is not None and wait / dt > MAX_STEPS:
        raise w.error(
            "scheduler",
            "max_wait",
            f"is {wait / dt:.3g} grid steps of dt = {dt:g} s; at most {MAX_STEPS:.0e} "
            f"(a wait of {MAX_STEPS * dt:.3g} s); got {wait!r}",
        )
    total = sched.get("periods", 1) * (grid["L"] + (wait or 0.0))
    if total / dt > MAX_STEPS:
        raise w.error(
            "scheduler",
            "periods",
            f"× (L + max_wait) is {total:.3g} s = {total / dt:.3g} grid steps; at most "
            f"{MAX_STEPS:.0e}; got {sched.get('periods')!r}",
        )

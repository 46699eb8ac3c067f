r"""Sweeps: many runs of one base configuration, as data.

A sweep file names a base run configuration and how the runs differ from it::

    [sweep]
    base = "tracking.toml"        # a run configuration, relative to this file
    combine = "cross"             # every combination of the axes; "zip": the i-th values together
    [sweep.set]                   # fixed overrides of the base
    "grid.dt" = 0.01
    [sweep.axes]                  # any configuration key, dotted, with its values
    "law.gain" = [60.0, 120.0]
    "scheduler.b" = [0.05, 0.1]
    [sweep.random]                # optional: n random plants per point of the axes
    n = 50
    seed = 1
    [sweep.random.factors]        # key = relative half-width h: value × U(1 − h s, 1 + h s)
    "plant.b1" = 1.0              # s = the value of the axis "mismatch" (1 without that axis)
    [sweep.scaled]                # optional, with the axis "mismatch": key = value × s
    "plant.input_delay" = 0.02    # e.g. an input delay growing with the mismatch: 10 ms at s = 0.5

An axis whose name is not a configuration key takes *variants*: tables with a ``name`` and the
overrides that make it (dotted keys or whole sections), e.g. laws with their tails::

    method = [{ name = "paper law", law = { kind = "variational-symmetry", gain = 120.0 } },
              { name = "L-BFGS + tail", law = { kind = "lbfgs" }, tail = { T = 2.0 } }]

Repeats over noise seeds are an axis like any other (``"noise.seed" = [0, 1, 2]``). The special
axis ``mismatch`` (sizes s ≥ 0) scales every random factor; it is no configuration key. Every
point is validated as a run configuration before any work starts.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..config import ConfigError, RunSpec
from ..config.tables import read_toml
from ..store import SYNC_MODES

__all__ = ["SweepSpec", "SweepPoint", "MISMATCH_AXIS"]

#: The axis that scales random factors (not a configuration key).
MISMATCH_AXIS = "mismatch"
_SWEEP_KEYS = {"base", "combine", "set", "axes", "random", "scaled", "batch", "sync"}
_RANDOM_KEYS = {"n", "seed", "factors"}


@dataclass(frozen=True)
class SweepPoint:
    """One run of a sweep: its coordinates on the axes and the overrides of the base."""

    index: int
    coords: dict[str, Any]
    changes: dict[str, Any]
    spec: RunSpec = field(compare=False, repr=False)

    @property
    def key(self) -> str:
        """A stable name: the index and a hash of the resolved configuration."""
        return f"{self.index:05d}-{self.spec.fingerprint()[:10]}"


def _label(value: Any) -> Any:
    """A coordinate value for xarray: scalars as they are, variants by name, lists as JSON."""
    if isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, dict) and "name" in value:
        return str(value["name"])
    return json.dumps(value)


def _variant_changes(axis: str, value: Any) -> dict[str, Any]:
    """The overrides of one axis value: ``{axis: value}``, or a variant's own keys."""
    if isinstance(value, dict) and "name" in value:
        return {k: v for k, v in value.items() if k != "name"}
    return {axis: value}


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: the base spec, the axes and every point."""

    source: str
    base: RunSpec
    combine: str
    fixed: dict[str, Any]
    axes: dict[str, list]
    random_n: int
    random_seed: int
    factors: dict[str, float]
    scaled: dict[str, Any]
    batch: int
    points: tuple[SweepPoint, ...]
    #: How each point's periods reach the disk ("end" or "period", :class:`philc.store.RunStore`).
    sync: str = "end"

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_toml(cls, path: str | Path) -> SweepSpec:
        p = Path(path)
        raw, _ = read_toml(p, "sweep")
        return cls.from_dict(raw, str(p), p.parent.resolve())

    @classmethod
    def from_dict(
        cls, raw: dict, source: str = "<sweep>", base_dir: Path | None = None
    ) -> SweepSpec:
        def err(key: str, msg: str) -> ConfigError:
            return ConfigError(f"{source}: [sweep] {key}: {msg}")

        sweep = raw.get("sweep")
        if not isinstance(sweep, dict):
            raise ConfigError(f"{source}: needs a [sweep] table with `base` and `axes`")
        unknown = set(raw) - {"sweep"} | set(sweep) - _SWEEP_KEYS
        if unknown:
            raise err(sorted(unknown)[0], f"unknown key; [sweep] takes {sorted(_SWEEP_KEYS)}")
        base_ref = sweep.get("base")
        if not isinstance(base_ref, str):
            raise err("base", f"must be the path of a run configuration; got {base_ref!r}")
        if base_ref.startswith("package:"):  # a configuration shipped inside a package
            from ..config.plant_kinds import package_file

            try:
                bpath = package_file(base_ref)
            except ValueError as exc:
                raise err("base", str(exc)) from None
        else:
            bpath = Path(base_ref)
            if not bpath.is_absolute() and base_dir is not None:
                bpath = base_dir / bpath
        base = RunSpec.from_toml(bpath)
        combine = sweep.get("combine", "cross")
        if combine not in ("cross", "zip"):
            raise err("combine", f"must be 'cross' or 'zip'; got {combine!r}")
        fixed = sweep.get("set", {})
        axes = sweep.get("axes", {})
        for name, table in (("set", fixed), ("axes", axes)):
            if not isinstance(table, dict):
                raise err(name, "must be a table of dotted keys")
        for key, values in axes.items():
            if not isinstance(values, list) or not values:
                raise err(f'axes."{key}"', f"must be a non-empty list of values; got {values!r}")
            names = [v.get("name") for v in values if isinstance(v, dict)]
            if any(isinstance(v, dict) for v in values) and (
                len(names) != len(values)
                or not all(isinstance(n, str) for n in names)
                or len(set(names)) != len(names)
            ):
                raise err(f'axes."{key}"', "variants must all be tables with distinct `name`s")
        if combine == "zip" and len({len(v) for v in axes.values()}) > 1:
            raise err("axes", "with combine = 'zip' every axis needs the same number of values")
        if MISMATCH_AXIS in axes and any(
            not isinstance(s, (int, float)) or isinstance(s, bool) or s < 0
            for s in axes[MISMATCH_AXIS]
        ):
            raise err(f'axes."{MISMATCH_AXIS}"', "sizes must be numbers >= 0")
        rnd = sweep.get("random", {})
        if not isinstance(rnd, dict) or set(rnd) - _RANDOM_KEYS:
            raise err("random", f"must be a table with {sorted(_RANDOM_KEYS)}")
        n = rnd.get("n", 0)
        seed = rnd.get("seed", 0)
        factors = rnd.get("factors", {})
        if not isinstance(n, int) or n < 0 or (rnd and n < 1):
            raise err("random.n", f"must be a positive integer; got {n!r}")
        if not isinstance(seed, int):
            raise err("random.seed", f"must be an integer; got {seed!r}")
        if not isinstance(factors, dict) or not all(
            isinstance(h, (int, float)) and not isinstance(h, bool) and h >= 0
            for h in factors.values()
        ):
            raise err("random.factors", "must map dotted keys to half-widths >= 0")
        if n and not factors:
            raise err("random.factors", "needs at least one key to perturb")
        scaled = sweep.get("scaled", {})
        if not isinstance(scaled, dict) or not all(
            _is_number(x) or (isinstance(x, list) and x and all(_is_number(y) for y in x))
            for x in scaled.values()
        ):
            raise err("scaled", "must map dotted keys to numbers or lists of numbers")
        if scaled and MISMATCH_AXIS not in axes:
            raise err("scaled", f"scales with the axis {MISMATCH_AXIS!r}, which the sweep lacks")
        batch = sweep.get("batch", 1)
        if not isinstance(batch, int) or batch < 1:
            raise err("batch", f"must be a positive integer (runs per task); got {batch!r}")
        sync = sweep.get("sync", "end")
        if sync not in SYNC_MODES:
            raise err(
                "sync",
                f'must be "end" (each point synced when it ends: a power cut reruns the points '
                f'that were running) or "period" (every period synced); got {sync!r}',
            )
        points = _points(base, fixed, axes, combine, n, seed, factors, scaled, source)
        if not points:
            raise err("axes", "the sweep has no points")
        return cls(
            source,
            base,
            combine,
            dict(fixed),
            {k: list(v) for k, v in axes.items()},
            n,
            seed,
            dict(factors),
            dict(scaled),
            batch,
            tuple(points),
            sync,
        )

    # -- shape ----------------------------------------------------------------------------
    @property
    def dims(self) -> list[str]:
        """Dimensions of the results: the axes (cross) or "point" (zip), then "sample"."""
        dims = list(self.axes) if self.combine == "cross" else (["point"] if self.axes else [])
        return dims + (["sample"] if self.random_n else [])

    @property
    def shape(self) -> tuple[int, ...]:
        if self.combine == "cross":
            sizes = [len(v) for v in self.axes.values()]
        else:
            sizes = [len(next(iter(self.axes.values())))] if self.axes else []
        return tuple(sizes + ([self.random_n] if self.random_n else []))

    def coords(self) -> dict[str, Any]:
        if self.combine == "cross":
            out: dict[str, Any] = {k: [_label(x) for x in v] for k, v in self.axes.items()}
        else:
            out = {k: ("point", [_label(x) for x in v]) for k, v in self.axes.items()}
        if self.random_n:
            out["sample"] = list(range(self.random_n))
        return out

    def digest(self) -> str:
        """Identity of the sweep's points (a rerun must match it)."""
        h = hashlib.sha256()
        for p in self.points:
            h.update(p.key.encode())
        return h.hexdigest()


def _points(
    base: RunSpec,
    fixed: dict,
    axes: dict,
    combine: str,
    n: int,
    seed: int,
    factors: dict,
    scaled: dict,
    source: str,
) -> list[SweepPoint]:
    names = list(axes)
    combos = (
        (
            list(itertools.product(*axes.values()))
            if combine == "cross"
            else list(zip(*axes.values(), strict=True))
        )
        if axes
        else [()]
    )
    flat = base.flat()
    for key in scaled:
        if key not in flat:
            raise ConfigError(f"{source}: [sweep.scaled] {key!r}: no such key in the base")
    out: list[SweepPoint] = []
    for combo in combos:
        coords = dict(zip(names, combo, strict=True))
        size = float(coords.get(MISMATCH_AXIS, 1.0))
        samples = range(n) if n else [None]
        for s in samples:
            # variants (whole sections) first, then the fixed overrides, then plain axis values
            changes: dict[str, Any] = {}
            plain = {}
            for k, v in coords.items():
                if k == MISMATCH_AXIS:
                    continue
                if isinstance(v, dict) and "name" in v:
                    changes.update(_variant_changes(k, v))
                else:
                    plain[k] = v
            changes.update(fixed)
            changes.update(plain)
            for key, value in scaled.items():
                changes[key] = (np.asarray(value, dtype=float) * size).tolist()
            index = len(out)
            if s is not None:
                # common random plants: the same draws for every point of the other axes;
                # draws the run configuration refuses (e.g. M(q) not positive definite) are
                # drawn again from the same stream
                rng = np.random.default_rng([seed, s, round(size * 1e6)])
                for _attempt in range(100):
                    drawn = dict(changes)
                    for key, h in factors.items():
                        value = changes.get(key, flat.get(key))
                        if value is None:
                            raise ConfigError(
                                f"{source}: [sweep.random.factors] {key!r}: no such key in the base"
                            )
                        f = rng.uniform(1 - h * size, 1 + h * size, np.shape(value))
                        drawn[key] = (np.asarray(value, dtype=float) * f).tolist()
                    try:
                        spec = base.with_(drawn)
                        break
                    except ConfigError as exc:
                        last = exc
                else:
                    raise ConfigError(
                        f"{source}: point {index} ({_describe(coords)}): 100 random draws were "
                        f"all refused; the last: {last}"
                    ) from None
                changes = drawn
            else:
                try:
                    spec = base.with_(changes)
                except ConfigError as exc:
                    raise ConfigError(
                        f"{source}: point {index} ({_describe(coords)}): {exc}"
                    ) from None
            out.append(SweepPoint(index, coords, changes, spec))
    return out


def _is_number(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _describe(coords: dict) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in coords.items()) or "the base"

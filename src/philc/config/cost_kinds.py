"""The references of ``[cost.tracking] reference`` (the paper's, files, waypoints) and the cost
terms of ``[cost.*]``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InvalidArgumentError
from ..params import REQUIRED, Context, Param, boolean, number, optional, rows, text, vector
from ..reference_files import (
    REFERENCE_SUFFIXES,
    SEGMENT_SHAPES,
    ReferenceFileError,
    check_reference,
    read_reference,
    resample,
    waypoint_reference,
)
from ..references import TRACKING_VARIANTS, tracking_reference
from ..signals import TimeGrid

if TYPE_CHECKING:
    pass

from .kinds import COSTS, REFERENCES

# -- references ---------------------------------------------------------------------------
for _variant, _doc in (
    (
        "continuous",
        "the paper's tracking reference, our continuous reading of θ2_d (does not end at rest)",
    ),
    ("literal", "the paper's tracking reference with θ2_d as printed (jumps at t = 3L/8)"),
    (
        "rest-to-rest",
        "θ1_d as printed, θ2_d = ½ − ½cos(2π(t − 1)/3) from t = 1 s: at rest at 0 and L",
    ),
):
    REFERENCES.register(
        _variant,
        params={},
        doc=_doc,
        build=lambda t, L, _v=_variant: tracking_reference(t, L, _v),
        channels=2,
    )
assert set(TRACKING_VARIANTS) <= set(REFERENCES.names())


# -- cost terms ---------------------------------------------------------------------------
def _file_digest(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def _reference_file(x: Any, ctx: Context, digest: str | None = None) -> dict:
    path = ctx.resolve(x)
    try:
        t, y, _ = read_reference(path)
        if ctx.L is not None and ctx.n_channels is not None:
            check_reference(path, t, y, ctx.L, ctx.n_channels)
    except ReferenceFileError as exc:
        raise ValueError(str(exc)) from None
    now = _file_digest(path)
    if digest is not None and digest != now:
        raise ValueError(
            f"{path} changed since the run started (its SHA-256 differs from the one stored); "
            f"restore it or start a new run"
        )
    return {"file": str(path.resolve()), "sha256": now}


def _reference(x: Any, ctx: Context) -> Any:
    if x is None:
        return None
    if isinstance(x, str) and Path(x).suffix in REFERENCE_SUFFIXES:
        return _reference_file(x, ctx)
    if isinstance(x, str):
        if x not in REFERENCES:
            raise ValueError(
                f"must be one of {REFERENCES.names()}, a file ending in {list(REFERENCE_SUFFIXES)} "
                f"or a table {{t, values}}; got {x!r}"
            )
        want = REFERENCES[x].channels
        if want is not None and ctx.n_channels is not None and want != ctx.n_channels:
            raise ValueError(
                f"reference {x!r} has {want} channels but the plant has {ctx.n_channels} outputs"
            )
        return x
    if isinstance(x, dict) and set(x) == {"file", "sha256"}:  # a resolved file reference
        return _reference_file(x["file"], ctx, x["sha256"])
    if isinstance(x, dict):
        if set(x) != {"t", "values"}:
            raise ValueError(
                f"a table reference needs exactly `t` and `values`; got keys {sorted(x)}"
            )
        try:
            t = vector(min_length=2, increasing=True)(x["t"], ctx)
        except ValueError as exc:
            raise ValueError(f"`t` {exc}") from None
        if ctx.L is not None and (t[0] > 0 or t[-1] < ctx.L - 1e-12):
            raise ValueError(f"`t` must cover [0, L] = [0, {ctx.L:g}]; got [{t[0]:g}, {t[-1]:g}]")
        try:
            vals = rows(len(t))(x["values"], ctx)
        except ValueError as exc:
            raise ValueError(f"`values` {exc}") from None
        return {"t": t, "values": vals}
    raise ValueError(f"must be a reference name, a file or a table {{t, values}}; got {x!r}")


def _waypoints(x: Any, ctx: Context) -> dict:
    if (
        not isinstance(x, dict)
        or not {"times", "values"} <= set(x)
        or set(x) - {"times", "values", "shape", "relative"}
    ):
        raise ValueError(
            f"must be a table with `times`, `values` and optionally `shape`, `relative`; got {x!r}"
        )
    try:
        times = vector(increasing=True)(x["times"], ctx)
    except ValueError as exc:
        raise ValueError(f"`times` {exc}") from None
    if ctx.L is not None and (times[0] < 0 or times[-1] > ctx.L):
        raise ValueError(f"`times` must lie in [0, L] = [0, {ctx.L:g}]; got {times}")
    try:
        vals = rows(len(times))(x["values"], ctx)
    except ValueError as exc:
        raise ValueError(f"`values` {exc}") from None
    shape = text(SEGMENT_SHAPES)(x.get("shape", "minimum-jerk"), ctx)
    try:
        relative = boolean()(x.get("relative", False), ctx)
    except ValueError as exc:
        raise ValueError(f"`relative` {exc}") from None
    return {"times": times, "values": vals, "shape": shape, "relative": relative}


def _check_tracking(params: dict) -> None:
    if params["reference"] is not None and params["waypoints"] is not None:
        raise ValueError("give one of `reference` or `waypoints`, not both")
    if params["reference"] is None and params["waypoints"] is None:
        params["reference"] = "continuous"


def reference_signal(
    grid: TimeGrid,
    ref: Any,
    m: int,
    waypoints: dict | None = None,
    y_rest: np.ndarray | None = None,
) -> np.ndarray:
    """The reference of a ``[cost.tracking]`` table on the grid (files and tables: linear
    interpolation; waypoints: rest-to-rest segments, offsets from ``y_rest`` when relative)."""
    if waypoints is not None:
        values = np.asarray(waypoints["values"], dtype=float)
        if waypoints.get("relative"):
            values = values + (np.zeros(m) if y_rest is None else np.asarray(y_rest))
        return waypoint_reference(grid.t, waypoints["times"], values, waypoints["shape"])
    if isinstance(ref, str):
        out = np.asarray(REFERENCES[ref].make(grid.t, grid.L), dtype=float)
        if out.shape != (grid.n_nodes, m):
            raise InvalidArgumentError(
                f"reference {ref!r} gave shape {out.shape}; expected ({grid.n_nodes}, {m})"
            )
        return out
    if "file" in ref:
        t, y, _ = read_reference(ref["file"])
        return resample(t, y, grid.t)
    t = np.asarray(ref["t"], dtype=float)
    vals = np.asarray(ref["values"], dtype=float).reshape(t.size, -1)
    return resample(t, vals, grid.t)


def _weight(doc: str = "weight of the term") -> Param:
    return Param(1.0, doc, number(nonnegative=True), "float")


def _via_times(x: Any, ctx: Context) -> list[float]:
    ts = vector()(x, ctx)
    if ctx.L is not None and any(t < 0 or t > ctx.L for t in ts):
        raise ValueError(f"must lie in [0, L] = [0, {ctx.L:g}]; got {ts}")
    return ts


def _via_values(x: Any, ctx: Context) -> list[list[float]]:
    if not isinstance(x, list) or not x:
        raise ValueError(f"must be a list of rows, one per via-point time; got {x!r}")
    return rows(len(x))(x, ctx)


def _check_via(params: dict) -> None:
    if len(params["values"]) != len(params["times"]):
        raise ValueError(f"`values` must have one row per time ({len(params['times'])})")


def _cost_class(name: str) -> Any:
    from .. import costs  # scipy.sparse: loaded when a cost is built, not when one is validated

    return getattr(costs, name)


def _tracking(p: dict, grid: TimeGrid, m: int, y_rest: np.ndarray | None = None) -> Any:
    ref = reference_signal(grid, p["reference"], m, p.get("waypoints"), y_rest)
    return _cost_class("Tracking")(ref, p["weight"])


def _via_points(p: dict, grid: TimeGrid, m: int) -> Any:
    return _cost_class("ViaPoints").from_points(
        grid, p["times"], p["values"], p["half_width"], p["weight"]
    )


COSTS.register(
    "tracking",
    doc="½ k ∫|y − y_d|² dt, cost (8). The reference is `reference` or `waypoints` (one of them).",
    params={
        "reference": Param(
            None,
            "a reference name (see the table below), a file `.csv` (header `t,<name1>,...`), `.npz` "
            "(arrays t, y) or `.nc` (variable y over t) relative to the TOML file, or a table "
            '{t = [...], values = [[...], ...]}; "continuous" when neither this nor `waypoints` is given',
            _reference,
            "str | table",
        ),
        "waypoints": Param(
            None,
            "rest-to-rest segments through waypoints: a table {times = [...], values = [[...], ...], "
            'shape = "minimum-jerk" | "cosine", relative = false}; with relative = true the values '
            "are offsets from the output at the rest point",
            optional(_waypoints),
            "table",
        ),
        "weight": _weight("k"),
    },
    build=_tracking,
    check=_check_tracking,
    relative=True,
)
COSTS.register(
    "via_points",
    doc="½ k_d ∫|F(t)(y − y_d)|² dt with F = 1 on [t_i − ε, t_i + ε], the first term of (10).",
    params={
        "times": Param(REQUIRED, "via-point times t_i in [0, L] [s]", _via_times, "list"),
        "values": Param(
            REQUIRED,
            "desired outputs at t_i, one row per time, one value per channel",
            _via_values,
            "list of lists",
        ),
        "half_width": Param(0.1, "half-width ε of each window [s]", number(positive=True), "float"),
        "weight": _weight("k_d"),
    },
    build=_via_points,
    check=_check_via,
)
COSTS.register(
    "time_symmetry",
    doc="½ k_t ∫|y − 𝓡y|² dt, a term of (10).",
    params={"weight": _weight("k_t")},
    build=lambda p, grid, m: _cost_class("TimeSymmetry")(p["weight"]),
)
COSTS.register(
    "input_energy",
    doc="½ k_u ∫|u|² dt, a term of (10).",
    params={"weight": _weight("k_u")},
    build=lambda p, grid, m: _cost_class("InputEnergy")(p["weight"]),
)

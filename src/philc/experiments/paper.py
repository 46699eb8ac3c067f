"""The paper's two problems for Python users: the shipped TOML files, with keyword overrides.

The values live in ``tracking.toml`` and ``optimal.toml`` only (``docs/paper.md`` gives the
readings behind them); :func:`tracking_problem` and :func:`optimal_problem` load those files and
apply the overrides you pass, so nothing is repeated here.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from ..config import RunSpec, Setup, build
from ..costs import Cost
from ..engine.runner import run_spec
from ..errors import InvalidArgumentError
from ..laws.base import Law
from ..schedulers import History
from ..schedulers._drive import OnRecord
from ..signals import TimeGrid
from ..systems.arm import TwoLinkArm
from .reproduce import paper_spec

__all__ = ["Problem", "tracking_problem", "optimal_problem"]

_SHORT = {
    "gain": "law.gain",
    "eps": "law.eps",
    "b": "scheduler.b",
    "max_wait": "scheduler.max_wait",
    "periods": "scheduler.periods",
    "scheduler": "scheduler.kind",
    "L": "grid.L",
    "dt": "grid.dt",
}


@dataclass(frozen=True, eq=False)
class Problem:
    """A learning problem: a :class:`~philc.config.RunSpec` with handy views of what it builds.

    Examples
    --------
    >>> problem = tracking_problem(dt=0.01)
    >>> problem.name, problem.grid.dt, problem.b
    ('tracking', 0.01, 0.05)
    >>> history = problem.run(4)
    >>> len(history.records)
    4
    """

    spec: RunSpec

    @cached_property
    def setup(self) -> Setup:
        return build(self.spec)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def grid(self) -> TimeGrid:
        return self.setup.grid

    @property
    def cost(self) -> Cost:
        return self.setup.cost

    @property
    def arm(self) -> TwoLinkArm | None:
        return self.setup.arm

    @property
    def x0(self) -> np.ndarray:
        return self.setup.x0

    @property
    def b(self) -> float:
        return float(self.spec.scheduler["b"])

    @property
    def periods(self) -> int:
        return self.spec.periods

    def with_(self, changes: dict[str, Any] | None = None, **short: Any) -> Problem:
        """A copy with keys changed: dotted keys (``{"law.gain": 60}``) or the short names
        gain, eps, b, max_wait, periods, scheduler, L, dt."""
        out = dict(changes or {})
        for key, value in short.items():
            if key not in _SHORT:
                raise InvalidArgumentError(
                    f"`{key}` is not a short name; expected one of {sorted(_SHORT)}"
                )
            out[_SHORT[key]] = value
        return Problem(self.spec.with_(out))

    def plant(self):  # noqa: ANN201
        """A fresh plant at x0."""
        return self.setup.plant()

    def law(self) -> Law:
        """The configured law (start it with ``law.init(u0)``)."""
        return self.setup.law()

    def run(self, periods: int | None = None, on_record: OnRecord | None = None) -> History:
        """Run the problem in memory and return its history."""
        return run_spec(self.spec, periods=periods, progress=False, on_record=on_record)


def _arm_changes(arm: TwoLinkArm | None) -> dict[str, Any]:
    if arm is None:
        return {}
    return {
        "plant.b1": arm.b1,
        "plant.b2": arm.b2,
        "plant.b3": arm.b3,
        "plant.friction": list(arm.friction),
        "feedback.KP": list(arm.KP),
        "feedback.KD": list(arm.KD),
    }


def _overrides(**values: Any) -> dict[str, Any]:
    return {_SHORT[k]: v for k, v in values.items() if v is not None}


def tracking_problem(
    *,
    variant: str | None = None,
    L: float | None = None,
    dt: float | None = None,
    gain: float | None = None,
    eps: float | None = None,
    b: float | None = None,
    arm: TwoLinkArm | None = None,
    periods: int | None = None,
) -> Problem:
    """Section IV.A: ``tracking.toml`` (law (9)); a keyword left None keeps the file's value.

    ``variant`` is the reference: "continuous" (the file's), "literal" or "rest-to-rest".

    Examples
    --------
    >>> problem = tracking_problem(dt=0.01, gain=120.0)       # the paper's law (9) on its arm
    >>> history = problem.run(20)
    >>> f"{history.nominal_costs[0]:.3g} -> {history.final_cost:.3g}"
    '1.35 -> 0.00328'
    """
    changes = {
        **_overrides(L=L, dt=dt, gain=gain, eps=eps, b=b, periods=periods),
        **_arm_changes(arm),
    }
    if variant is not None:
        changes["cost.tracking.reference"] = variant
        changes["name"] = f"tracking-{variant}"
    spec = paper_spec("tracking")
    return Problem(spec.with_(changes) if changes else spec)


def optimal_problem(
    *,
    L: float | None = None,
    dt: float | None = None,
    via_point: tuple[float, float] | None = None,
    half_width: float | None = None,
    kd: float | None = None,
    kt: float | None = None,
    ku: float | None = None,
    gain: float | None = None,
    eps: float | None = None,
    b: float | None = None,
    arm: TwoLinkArm | None = None,
    periods: int | None = None,
) -> Problem:
    """Section IV.B: ``optimal.toml`` (cost (10), law (12)); a keyword left None keeps the file's.

    ``via_point`` replaces the desired output at L/2; ``L`` moves the via points to 0, L/2, L.

    Examples
    --------
    >>> problem = optimal_problem(dt=0.01)                    # law (12): via points, symmetry, energy
    >>> history = problem.run(10)
    >>> f"{history.nominal_costs[0]:.4g} -> {history.final_cost:.4g}"
    '21 -> 5.483'
    """
    spec = paper_spec("optimal")
    changes = {
        **_overrides(L=L, dt=dt, gain=gain, eps=eps, b=b, periods=periods),
        **_arm_changes(arm),
    }
    vp = spec.term("via_points")
    if L is not None:
        changes["cost.via_points.times"] = [0.0, L / 2, L]
    if via_point is not None:
        values = vp["values"]  # type: ignore[index]
        values[1] = list(via_point)
        changes["cost.via_points.values"] = values
    for key, value in (("half_width", half_width), ("weight", kd)):
        if value is not None:
            changes[f"cost.via_points.{key}"] = value
    if kt is not None:
        changes["cost.time_symmetry.weight"] = kt
    if ku is not None:
        changes["cost.input_energy.weight"] = ku
    return Problem(spec.with_(changes) if changes else spec)

"""The scheduler kinds of ``[scheduler] kind``: the repetitive scheme and reset-based ILC."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..params import Param, integer, number, optional, vector

if TYPE_CHECKING:
    pass

from .kinds import SCHEDULERS


# -- schedulers ---------------------------------------------------------------------------
def _floor_factor(x: Any, ctx: Any) -> float:
    value = number(nonnegative=True)(x, ctx)
    if 0 < value < 1:
        raise ValueError(f"must be 0 (off) or at least 1 (a factor of the noise floor); got {x!r}")
    return value


def _check_ball(p: dict) -> None:
    if p.get("b_stalled") is not None and p["b_stalled"] <= p["b"]:
        raise ValueError(f"`b_stalled` must be larger than b = {p['b']:g}; got {p['b_stalled']!r}")


_PERIODS = Param(200, "number of periods (trials) to run", integer(1), "int")
_DIVERGE = Param(
    1e6,
    "stop when a nominal cost exceeds this multiple of the first one",
    number(positive=True),
    "float",
)
_RISE = {
    "rise_factor": Param(
        10.0,
        "stop when the last rise_updates nominal costs all exceed this multiple of the best so "
        "far (0: never)",
        number(nonnegative=True),
        "float",
    ),
    "rise_updates": Param(3, "consecutive rising updates that stop a run", integer(1), "int"),
    "stop_at_floor": Param(
        0.0,
        "end the run once the last 3 accepted costs are all within this factor of the "
        "largest estimated cost floor: the sensor noise's, or the spread of one input "
        "measured from two points of the ball b (≥ 1; 0: off)",
        _floor_factor,
        "float",
    ),
}
SCHEDULERS.register(
    "repetitive",
    doc="The paper's repetitive scheme: after each period, u = 0 until ‖x − x*‖ ≤ b (7).",
    params={
        "b": Param(0.05, "radius b of the ball in (7)", number(positive=True), "float"),
        "max_wait": Param(20.0, "longest wait after a period [s]", number(positive=True), "float"),
        "rest_point": Param(
            None, "centre x* of the ball; the plant's x0 when left out", optional(vector()), "list"
        ),
        "periods": _PERIODS,
        "divergence_factor": _DIVERGE,
        **_RISE,
        "b_stalled": Param(
            None,
            "a larger ball (> b) for the rest of the run once a wait has ended at max_wait "
            "without reaching b (rest states outside b: dry friction's dead band); b "
            "throughout when left out",
            optional(number(positive=True)),
            "float",
        ),
        "stop_unreached": Param(
            3,
            "stop after this many waits in a row end at max_wait without reaching the ball (0: never)",
            integer(0),
            "int",
        ),
    },
    check=_check_ball,
)
SCHEDULERS.register(
    "ilc",
    doc="Reset-based ILC: every trial starts from x0 (Δt = 0).",
    params={"periods": _PERIODS, "divergence_factor": _DIVERGE, **_RISE},
)

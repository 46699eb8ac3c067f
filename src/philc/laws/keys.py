"""The ``[law]`` keys several laws share, and what their tables turn into.

Each law declares its own keys on its class (``config_params``, :class:`philc.params.Param`:
default, one line of documentation, the check) and builds itself from a validated table
(``from_config``); :func:`philc.config.register_law` registers it from those, the built-in laws
as a user's. These are the declarations they have in common.
"""

from __future__ import annotations

from typing import Any

from ..params import Param, bounds, gain, number, optional

__all__ = ["BOUNDS", "DECAY", "EPS", "MODEL", "gain_key", "schedule", "box"]

#: ``bounds``: box limits on the input (every law that takes them).
BOUNDS = Param(
    None,
    "box limits [lower, upper] on the input (numbers or one per channel)",
    optional(bounds()),
    "list",
)
#: ``gain_decay``: the gain schedule's decay.
DECAY = Param(0.0, "gain schedule K(i) = K / (1 + i)^gain_decay", number(nonnegative=True), "float")
#: ``eps``: the probe's scale.
EPS = Param(
    1.0, "probe scale ε > 0 (1 is the paper's probe u + 𝓡Γ_y)", number(positive=True), "float"
)
#: ``model``: the model of a model-based law (checked against the plant kinds by philc.config).
MODEL = Param(
    None,
    "the model of a model-based law: a table with the keys of [plant] (and KP, KD), each "
    'the plant\'s own when left out; a JAX plant model, or an MJCF (file = "robot.xml")',
    lambda x, ctx: x,
    "table",
)


def gain_key(
    default: Any, doc: str = "learning gain K ≥ 0 (a number, or one per channel)"
) -> Param:
    """``gain``: a number, or one per channel."""
    return Param(default, doc, gain(), "float | list")


def schedule(p: dict) -> Any:
    """The :class:`~philc.laws.GainSchedule` of a table's ``gain`` and ``gain_decay``."""
    from .base import GainSchedule

    return GainSchedule(p["gain"], decay=p.get("gain_decay", 0.0))


def box(p: dict) -> tuple | None:
    """A table's ``bounds`` as the laws take them (None: no box)."""
    return None if p.get("bounds") is None else tuple(p["bounds"])

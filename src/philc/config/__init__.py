"""The run description: a frozen, validated spec of a learning run, its registries and builder.

``RunSpec.from_toml(path)`` or ``RunSpec.from_dict(d)`` validate a configuration;
:func:`build` turns it into plant, cost, law and schedule. New kinds are one registration:
:data:`PLANTS`, :data:`LAWS` (:func:`register_law`), :data:`COSTS`, :data:`REFERENCES`, each
kind a :class:`Param` per TOML key (checked by :func:`number`, :func:`vector` ...).
"""

from typing import TYPE_CHECKING

from .._lazy import exports
from ..params import REQUIRED, Context, Param, boolean, integer, number, optional, text, vector

# register the built-in kinds (device_kind imports plant_kinds first: the device comes last)
from . import cost_kinds, device_kind, plant_kinds, scheduler_kinds  # noqa: F401
from .kinds import (
    COSTS,
    LAWS,
    PLANTS,
    REFERENCES,
    SCHEDULERS,
    CostKind,
    LawContext,
    LawKind,
    PlantKind,
    ReferenceKind,
)
from .law_kinds import register_law
from .run import RunSpec, load_spec
from .schema import ConfigError, Kind
from .tables import Section

if TYPE_CHECKING:
    from .builder import Setup, build

__all__ = [
    "RunSpec",
    "Section",
    "Setup",
    "build",
    "load_spec",
    "ConfigError",
    "Param",
    "REQUIRED",
    "PLANTS",
    "LAWS",
    "COSTS",
    "REFERENCES",
    "SCHEDULERS",
    "LawContext",
    "register_law",
    "Kind",
    "PlantKind",
    "LawKind",
    "CostKind",
    "ReferenceKind",
    "Context",
    "number",
    "integer",
    "boolean",
    "text",
    "vector",
    "optional",
]

# the builder (JAX) loads on first use
__getattr__, __dir__ = exports(__name__, {"Setup": ".builder", "build": ".builder"})

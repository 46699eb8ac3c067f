"""Cost functionals Γ(u, y) on a time grid: the terms (:mod:`philc.costs.terms`) and their
sum (:mod:`philc.costs.cost`), with L2 gradients and constant second derivatives."""

from .cost import Cost, CostValue
from .terms import (
    CostTerm,
    InputEnergy,
    TimeSymmetry,
    Tracking,
    ViaPoints,
    term_noise_moments,
    weighted_noise_moments,
)

__all__ = [
    "CostTerm",
    "Tracking",
    "ViaPoints",
    "TimeSymmetry",
    "InputEnergy",
    "Cost",
    "CostValue",
    "term_noise_moments",
    "weighted_noise_moments",
]

"""Ready-made problems and studies: the paper's examples (shipped TOML), compare, Theorem 3."""

from ..references import TRACKING_VARIANTS, tracking_reference
from .paper import Problem, optimal_problem, tracking_problem

__all__ = [
    "Problem",
    "tracking_problem",
    "optimal_problem",
    "tracking_reference",
    "TRACKING_VARIANTS",
]

"""Ready-made problems: the paper's tracking and optimal-control examples."""

from .paper import Problem, optimal_problem, tracking_problem
from .references import TRACKING_VARIANTS, tracking_reference

__all__ = [
    "Problem",
    "tracking_problem",
    "optimal_problem",
    "tracking_reference",
    "TRACKING_VARIANTS",
]

"""Ready-made problems and studies: the paper's examples (shipped TOML), compare, Theorem 3.

The names load on first use, so ``philc.experiments.sweep`` (a sweep's client) does not import
JAX.
"""

from __future__ import annotations

from .._lazy import exports

_EXPORTS = {
    "Problem": ".paper",
    "tracking_problem": ".paper",
    "optimal_problem": ".paper",
    "tracking_reference": "..references",
    "TRACKING_VARIANTS": "..references",
}

__all__ = [
    "Problem",
    "tracking_problem",
    "optimal_problem",
    "tracking_reference",
    "TRACKING_VARIANTS",
]

__getattr__, __dir__ = exports(__name__, _EXPORTS)

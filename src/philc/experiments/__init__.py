"""Ready-made problems and studies: the paper's examples (shipped TOML), compare, Theorem 3.

The names load on first use, so ``philc.experiments.sweep`` (a sweep's client) does not import
JAX.
"""

from __future__ import annotations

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


def __getattr__(name: str):  # noqa: ANN202 - PEP 562
    import importlib

    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'philc.experiments' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

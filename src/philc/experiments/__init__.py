"""Ready-made problems and studies: the paper's examples (shipped TOML, ``reproduce``), compare,
Theorem 3, ``philc init`` and its check, the zoo of arms. The engines that run them are
:mod:`philc.engine`.

The names load on first use, so importing this package imports no JAX.
"""

from __future__ import annotations

import pkgutil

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

#: The modules, loaded when first named (``philc.experiments.reproduce.paper_config_path``).
_MODULES = tuple(m.name for m in pkgutil.iter_modules(__path__))

__getattr__, __dir__ = exports(__name__, _EXPORTS, _MODULES)

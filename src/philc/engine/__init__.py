"""The engines that run a configuration: one run into its directory (``runner``: run, resume,
the report and figures under the run's lock) and many on Dask (``sweep``, the sweep's
description; ``sweep_run``, the engine)."""

import pkgutil

from .._lazy import exports

#: The modules, loaded when first named (``philc.engine.runner.run_spec``).
_MODULES = tuple(m.name for m in pkgutil.iter_modules(__path__))

__getattr__, __dir__ = exports(__name__, {}, _MODULES)

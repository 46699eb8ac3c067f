"""The engines that run a configuration: one run into its directory (``runner``: run, resume,
the report and figures under the run's lock) and many on Dask (``sweep``, the sweep's
description; ``sweep_run``, the engine)."""

"""What the benchmarks share: the median time of repeated calls."""

from __future__ import annotations

import time

import numpy as np


def median_ms(fn, repeats: int) -> float:  # noqa: ANN001
    """Median wall time of ``repeats`` calls of ``fn`` [ms], after one call (compilation)."""
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times))

"""Test plugin: with PHILC_TEST_DELAY set, every simulated period takes that many seconds longer,
so that a test can SIGKILL a `philc run` subprocess reliably in the middle of a run. With
PHILC_TEST_GATE set to a path as well, no period starts before that file exists: a barrier
that holds the run until the test has done what must happen while it runs."""

import os
import time

from philc.plants.simulated import SimulatedPlant

_DELAY = float(os.environ.get("PHILC_TEST_DELAY", "0"))
_GATE = os.environ.get("PHILC_TEST_GATE", "")
if _DELAY > 0 and not getattr(SimulatedPlant, "_slowed", False):
    _run = SimulatedPlant.run

    def _slow_run(self, u):  # noqa: ANN001, ANN202
        while _GATE and not os.path.exists(_GATE):
            time.sleep(0.01)
        time.sleep(_DELAY)
        return _run(self, u)

    SimulatedPlant.run = _slow_run
    SimulatedPlant._slowed = True

"""A stand-in device with faults injected (tests): raises once or always, hangs, returns NaN or
short readings, or is slow at some ticks; the shared stand-in underneath runs the physics."""

import os
import time

import numpy as np

from philc.plants.mjcf import paper_arm_mjcf
from philc.plants.standin import MujocoStandIn

#: Stiffer than the paper's PD, so that the stand-in settles in a fraction of a second (tests).
KP, KD = [120.0, 60.0], [40.0, 12.0]


def paper_standin(KP=KP, KD=KD, **kw) -> MujocoStandIn:  # noqa: N803 - the gains' names
    return MujocoStandIn(paper_arm_mjcf(), ["tau1", "tau2"], ["theta1", "theta2"], KP, KD, **kw)


class FaultyDevice:
    """``inner`` with ``mode`` injected from call ``at`` (counted over the device's life)."""

    def __init__(self, inner, mode=None, at=10, times=None, in_waits=True):
        self.inner, self.mode, self.at = inner, mode, at
        self.in_waits = in_waits  # False: faults only while a nonzero input is sent
        self.times = times  # how many faulty calls (None: all from `at` on)
        self.calls = 0
        self.faults = 0
        self.delay = 0.01  # of a "slow" call [s]
        self.hung_at = self.stopped_at = None  # time.monotonic() of a hang and of stop()
        self.rest_point = inner.rest_point

    def exchange(self, u):
        self.calls += 1
        out = self.inner.exchange(u)
        if self.mode is None or self.calls < self.at:
            return out
        if self.times is not None and self.faults >= self.times:
            return out
        if not self.in_waits and not np.any(u):
            return out
        self.faults += 1
        t, y, x = out
        if self.mode == "raise":
            raise RuntimeError("bus error (injected)")
        if self.mode == "hang":
            self.hung_at = time.monotonic()
            time.sleep(3600)
        if self.mode == "nan":
            y = y.copy()
            y[1] = np.nan
            return t, y, x
        if self.mode == "short":
            return t, y[:1], x
        if self.mode == "slow":
            time.sleep(self.delay)
            return out
        raise AssertionError(self.mode)

    def stop(self):
        self.stopped_at = time.monotonic()
        self.inner.stop()

    def close(self):
        self.inner.close()


def from_env(**kw):
    """A factory for TOML runs: the fault from PHILC_TEST_FAULT ("mode:at"), none if unset."""
    spec = os.environ.get("PHILC_TEST_FAULT", "")
    if spec == "no-connection":
        raise RuntimeError("the device was connected to (reading a run back must not)")
    mode, _, at = spec.partition(":")
    return FaultyDevice(paper_standin(**kw), mode or None, int(at or 10))

"""Measurement noise on any plant: seeded Gaussian noise added to the measured output."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .. import _validate as v
from .base import Plant, PlantWrapper, Trial

__all__ = ["NoisyPlant"]


class NoisyPlant(PlantWrapper):
    r"""Wrap ``plant`` so that every trial's output is :math:`y + \sigma\,\nu`, :math:`\nu \sim N(0, I)`.

    Parameters
    ----------
    plant : Plant
    std : float
        Noise standard deviation :math:`\sigma \ge 0`, in the output's units (rad for the arm).
    seed : int
        Seed of the noise generator (``numpy.random.default_rng``), for reproducible runs.

    Notes
    -----
    Only the output the learning law sees is noisy; the state (``trial.x``) and the waiting
    step use the plant's true state, as a rig whose encoders are noisy but whose rest detection
    is not. The noise of the k-th trial (counted from 0 since construction, resets included)
    is drawn from ``default_rng([seed, k])``, so a resumed run (:meth:`restore` with the
    trial count) sees the same noise as an uninterrupted one.
    """

    def __init__(self, plant: Plant, std: float, seed: int = 0) -> None:
        super().__init__(plant)
        self.std = v.nonnegative("std", std)
        self.seed = int(v.nonnegative("seed", seed))
        self._trials = 0

    def run(self, u: np.ndarray) -> Trial:
        trial = self.plant.run(u)
        rng = np.random.default_rng([self.seed, self._trials])
        self._trials += 1
        return replace(trial, y=trial.y + self.std * rng.standard_normal(trial.y.shape))

    def restore(self, x: np.ndarray | None, time: float, trials: int = 0) -> None:
        super().restore(x, time, trials)
        self._trials = int(trials)

"""Measurement noise on any plant: seeded Gaussian noise added to the measured output."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .. import _validate as v
from .base import Plant, RestResult, Trial

__all__ = ["NoisyPlant"]


class NoisyPlant:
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
    is not. The noise stream restarts with :meth:`reset`.
    """

    def __init__(self, plant: Plant, std: float, seed: int = 0) -> None:
        self.plant = plant
        self.std = v.nonnegative("std", std)
        self.seed = int(seed)
        self.grid = plant.grid
        self.n_inputs = plant.n_inputs
        self._rng = np.random.default_rng(self.seed)

    @property
    def time(self) -> float:
        return self.plant.time

    @property
    def state(self) -> np.ndarray | None:
        return getattr(self.plant, "state", None)

    def run(self, u: np.ndarray) -> Trial:
        trial = self.plant.run(u)
        return replace(trial, y=trial.y + self.std * self._rng.standard_normal(trial.y.shape))

    def rest(self, b: float, max_wait: float) -> RestResult:
        return self.plant.rest(b, max_wait)

    def reset(self, x0: np.ndarray | None = None) -> None:
        self.plant.reset(x0)
        self._rng = np.random.default_rng(self.seed)

    def restore(self, x: np.ndarray, time: float) -> None:
        self.plant.restore(x, time)  # type: ignore[attr-defined]

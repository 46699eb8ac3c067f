"""Rig realism on any plant: seeded sensor noise, encoder quantisation and actuator noise."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError
from .base import Plant, PlantWrapper, RestResult, Trial

__all__ = ["NoisyPlant"]


def _per_channel(name: str, value: object, m: int) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or arr.size not in (1, m):
        raise InvalidArgumentError(
            f"`{name}` must be a number or one value per channel ({m}); got {np.asarray(value).tolist()}"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise InvalidArgumentError(f"`{name}` must be finite and non-negative; got {arr.tolist()}")
    return np.broadcast_to(arr, (m,)).copy()


class NoisyPlant(PlantWrapper):
    r"""Wrap ``plant`` with what a rig adds between the law and the physics.

    The measured output is :math:`y_m = q\,\mathrm{round}((y + \sigma\nu)/q)` (sensor noise
    :math:`\nu \sim N(0, I)`, then an encoder of resolution q), and the applied input is
    :math:`u + \sigma_u\mu`, :math:`\mu \sim N(0, I)` (actuator noise); the trial records the
    commanded u.

    Parameters
    ----------
    plant : Plant
    std : float or array_like (m,)
        Sensor noise :math:`\sigma \ge 0` per channel, in the output's units (rad for an arm).
    seed : int
        Seed of the noise (``numpy.random.default_rng``), for reproducible runs.
    resolution : float or array_like (m,)
        Encoder resolution q > 0 per channel (output units per count); 0: no quantisation.
    input_std : float or array_like (m,)
        Actuator noise :math:`\sigma_u \ge 0` per channel, in the input's units.

    Notes
    -----
    The noise of the k-th trial (counted from 0 since construction, resets included) is drawn
    from ``default_rng([seed, k])`` (sensor), ``default_rng([seed, k, 1])`` (actuator) and the
    output during the wait after it from ``default_rng([seed, k, 2])``, so a resumed run
    (:meth:`restore` with the trial count) sees the same noise as an uninterrupted one. The
    state (``trial.x``) and the rest detection use the plant's true state, as a rig whose
    encoders are noisy but whose rest detection is not. Every trial carries ``y_true``, its
    output without sensor noise and quantisation; with actuator noise the wrapped plant is run
    a second time from the same state without it (where it can be restored), so ``y_true`` is
    the noise-free answer to the commanded input.

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.01)
    >>> u = np.ones((grid.n_nodes, 1))
    >>> clean = SimulatedPlant(mass_spring_damper(), grid).run(u).y
    >>> noisy = NoisyPlant(SimulatedPlant(mass_spring_damper(), grid), std=1e-3, seed=0).run(u).y
    >>> round(float(np.std(noisy - clean)), 4)
    0.001
    """

    def __init__(
        self,
        plant: Plant,
        std: object = 0.0,
        seed: int = 0,
        *,
        resolution: object = 0.0,
        input_std: object = 0.0,
    ) -> None:
        super().__init__(plant)
        m = self.n_inputs
        self.std = _per_channel("std", std, m)
        self.resolution = _per_channel("resolution", resolution, m)
        self.input_std = _per_channel("input_std", input_std, m)
        self.seed = int(v.nonnegative("seed", seed))
        self._trials = 0

    def _measure(self, y: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        ym = y + self.std * rng.standard_normal(y.shape) if np.any(self.std > 0) else y.copy()
        q = self.resolution
        if np.any(q > 0):
            safe = np.where(q > 0, q, 1.0)
            ym = np.where(q > 0, np.round(ym / safe) * safe, ym)
        return ym

    def run(self, u: np.ndarray) -> Trial:
        k = self._trials
        if np.any(self.input_std > 0):
            ua = np.asarray(u, dtype=float)
            x, t = self.plant.state, self.plant.time
            clean = self.plant.run(ua) if x is not None else None
            if clean is not None:
                self.plant.restore(x, t, k)
            mu = np.random.default_rng([self.seed, k, 1]).standard_normal(ua.shape)
            trial = replace(self.plant.run(ua + self.input_std * mu), u=ua)
            y_true = None if clean is None else clean.y
        else:
            trial = self.plant.run(u)
            y_true = trial.y
        self._trials += 1
        ym = self._measure(trial.y, np.random.default_rng([self.seed, k]))
        return replace(trial, y=ym, y_true=y_true)

    def rest(self, b: float, max_wait: float, center: np.ndarray | None = None) -> RestResult:
        wait = self.plant.rest(b, max_wait, center)
        if wait.y is None:
            return wait
        rng = np.random.default_rng([self.seed, self._trials - 1, 2])
        return replace(wait, y=self._measure(wait.y, rng))

    def restore(self, x: np.ndarray | None, time: float, trials: int = 0) -> None:
        super().restore(x, time, trials)
        self._trials = int(trials)

r"""The measurement noise of a run, estimated from data the run already has, and its cost floor.

No extra experiment is needed. For a smooth signal s sampled on the grid and white noise n of
standard deviation :math:`\sigma`, the pseudo-residuals (Gasser, Sroka & Jennen-Steinmetz 1986)

.. math:: r_k = \frac{y_{k-1} - 2y_k + y_{k+1}}{\sqrt 6}, \qquad
          E\,r_k^2 = \sigma^2 + \frac{(\Delta t^2\,\ddot s_k)^2}{6} + O(\Delta t^6)

give :math:`\hat\sigma^2 = \frac{1}{K}\sum_k r_k^2`, with a bias of order :math:`\Delta t^4`. The
same holds for differences of order 3 and 4 (normalised by 20 and 70), whose signal bias is of
order :math:`\Delta t^6` and :math:`\Delta t^8`; since the signal only adds to each, the
estimate is the smallest of the three, per channel (for pure white noise the three agree to
about 1 %). The samples come from the waits of the repetitive scheme (u = 0: the output is
smoothest there) when a plant reports its output during the wait; else from **repeats**, two
trials of the same input from the same state (a law's ``repeats`` in reset-based ILC), where
:math:`(y_1 - y_2)/\sqrt2` is pure noise; else from the trials' own outputs (``source`` says
which).
Encoder quantisation q shows up as :math:`\sigma^2 = q^2/12` once the output moves across counts.

The **noise floor** is what a perfect input measures: :math:`E\,\Gamma(u, y + n) - \Gamma(u, y)
= E\,\tfrac12\langle n, \Gamma_{yy} n\rangle` (:meth:`philc.Cost.noise_moments`), e.g.
:math:`\tfrac12\sum_c\sigma_c^2 L` for the tracking cost.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "NoiseEstimate",
    "NoiseAccumulator",
    "residual_stats",
    "noise_std",
    "cost_sd",
    "MIN_SAMPLES",
]

#: Pseudo-residuals per channel needed before an estimate is given (relative error ≈ 1/√(K/2)).
MIN_SAMPLES = 200


#: Orders k of the differences and their normalisers C(2k, k) = E(Δᵏn)²/σ² for white n.
ORDERS = (2, 3, 4)
_NORM = {2: 6.0, 3: 20.0, 4: 70.0}


def residual_stats(y: np.ndarray) -> tuple[np.ndarray, int]:
    """Sums of squared normalised differences of orders 2, 3, 4 per channel of ``y`` (K, m):
    shape (3, m), over the K − 4 nodes that all three orders share, and that count."""
    y = np.asarray(y, dtype=float)
    m = y.shape[-1] if y.ndim == 2 else 0
    if y.ndim != 2 or y.shape[0] < 5:
        return np.zeros((len(ORDERS), m)), 0
    n = y.shape[0] - 4
    out = np.empty((len(ORDERS), m))
    for i, k in enumerate(ORDERS):
        d = np.diff(y, k, axis=0)[:n]
        out[i] = np.einsum("kc,kc->c", d, d) / _NORM[k]
    return out, n


def _sigma(ss: np.ndarray, n: int) -> np.ndarray:
    # the smallest order's estimate per channel (the signal only adds)
    return np.sqrt(np.min(ss, axis=0) / n)


def noise_std(y: np.ndarray) -> np.ndarray:
    """σ per channel estimated from one signal ``y`` (K, m) alone (zeros if K < 5)."""
    ss, n = residual_stats(y)
    return _sigma(ss, n) if n else np.zeros(np.shape(y)[-1])


def cost_sd(cost, grid, u: np.ndarray, y: np.ndarray, sigma: np.ndarray) -> float:
    r"""Standard deviation of a measured cost :math:`\Gamma(u, y + n)` under white noise.

    .. math:: \operatorname{sd}^2 = \sum_{k,c} w_k^2\sigma_c^2\,\Gamma_{y,kc}^2 + s^2,

    the linear term :math:`\langle\Gamma_y, n\rangle` (w the grid's weights) and the spread s
    of the quadratic part (:meth:`philc.Cost.noise_moments`); 0 without noise.
    """
    sigma = np.asarray(sigma, dtype=float)
    if not np.any(sigma > 0):
        return 0.0
    spread = cost.noise_moments(grid, sigma)[1]
    gy = cost.grad_y(grid, u, y)
    w2 = grid.weights[:, None] ** 2
    return float(np.sqrt(np.sum(w2 * gy**2 * sigma**2) + spread**2))


@dataclass(frozen=True)
class NoiseEstimate:
    """The estimated noise and the cost floor it implies.

    Attributes
    ----------
    std : ndarray (m,)
        Per-channel standard deviation :math:`\\hat\\sigma_c`, in the output's units.
    floor : float
        The cost floor :math:`E\\,\\tfrac12\\langle n, \\Gamma_{yy} n\\rangle` of the run's cost.
    spread : float
        Standard deviation (an upper bound) of the noise's quadratic part of a measured cost.
    source : str
        "waits", "repeats" or "trials" (the pseudo-residuals of the trial outputs).
    samples : int
        Pseudo-residuals per channel behind the estimate.
    """

    std: np.ndarray
    floor: float
    spread: float
    source: str
    samples: int

    def negligible(self, cost: float) -> bool:
        """Whether the floor is below 1e-6 × ``cost`` (a noise-free simulation's σ̂ is the
        signal's own Δt-residue, ~1e-11 rad at 1 ms: nothing to report)."""
        return not self.floor >= 1e-6 * cost

    def to_dict(self) -> dict:
        """JSON-ready: ``{"std": [...], "floor": ..., "spread": ..., "source": ..., "samples": ...}``."""
        return {
            "std": [float(s) for s in self.std],
            "floor": float(self.floor),
            "spread": float(self.spread),
            "source": self.source,
            "samples": int(self.samples),
        }


@dataclass
class NoiseAccumulator:
    """Running sums of pseudo-residuals from waits and trials, and of repeated trials' differences
    (fed by :class:`philc.History`)."""

    wait_ss: np.ndarray | None = None
    wait_n: int = 0
    repeat_ss: np.ndarray | None = None
    repeat_n: int = 0
    trial_ss: np.ndarray | None = None
    trial_n: int = 0
    _last: tuple | None = field(default=None, repr=False)  # (cost, grid, estimate)

    def add_trial(self, y: np.ndarray) -> None:
        """Add a trial's measured output (N + 1, m)."""
        ss, n = residual_stats(y)
        self.trial_ss = ss if self.trial_ss is None else self.trial_ss + ss
        self.trial_n += n
        self._last = None

    def add_repeat(self, y1: np.ndarray, y2: np.ndarray) -> None:
        """Add two outputs of the same input from the same state: (y1 − y2)/√2 is pure noise."""
        d = np.asarray(y1, dtype=float) - np.asarray(y2, dtype=float)
        ss = np.einsum("kc,kc->c", d, d) / 2.0
        self.repeat_ss = ss if self.repeat_ss is None else self.repeat_ss + ss
        self.repeat_n += int(d.shape[0])
        self._last = None

    def add_wait(self, ss: np.ndarray | None, n: int) -> None:
        """Add a wait's pseudo-residual sums (from :func:`residual_stats` of its output)."""
        if ss is None or n <= 0:
            return
        ss = np.asarray(ss, dtype=float)
        if ss.ndim == 1:  # one order only (sums of second differences)
            ss = np.broadcast_to(ss, (len(ORDERS), ss.size))
        self.wait_ss = ss if self.wait_ss is None else self.wait_ss + ss
        self.wait_n += int(n)
        self._last = None

    def std(self) -> tuple[np.ndarray, str, int] | None:
        """(σ per channel, source, samples), or None before MIN_SAMPLES pseudo-residuals."""
        if self.wait_ss is not None and self.wait_n >= MIN_SAMPLES:
            return _sigma(self.wait_ss, self.wait_n), "waits", self.wait_n
        if self.repeat_ss is not None and self.repeat_n >= MIN_SAMPLES:
            return np.sqrt(self.repeat_ss / self.repeat_n), "repeats", self.repeat_n
        if self.trial_ss is not None and self.trial_n >= MIN_SAMPLES:
            return _sigma(self.trial_ss, self.trial_n), "trials", self.trial_n
        return None

    def estimate(self, cost: object, grid: object) -> NoiseEstimate | None:
        """The estimate with the floor of ``cost`` on ``grid`` (None before enough samples)."""
        if self._last is not None and self._last[0] is cost and self._last[1] is grid:
            return self._last[2]
        got = self.std()
        est = None
        if got is not None:
            std, source, n = got
            floor, spread = cost.noise_moments(grid, std)  # type: ignore[attr-defined]
            est = NoiseEstimate(std, floor, spread, source, n)
        self._last = (cost, grid, est)
        return est

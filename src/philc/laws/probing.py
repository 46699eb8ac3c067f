r"""What a probe measures, for the laws that measure gradients by probes (L-BFGS, BB,
model-curvature): the probe's size, the curvature K0 along it, and each channel's curvature.

The probe applies :math:`p = \mathcal R\Gamma_y` scaled by :math:`\epsilon` on top of the accepted
input, and the plant answers :math:`w = (y_{probe} - y)/\epsilon`; :class:`ProbeRules` turns the
two into the numbers the laws step with (:class:`philc.laws.LBFGSLaw`'s module docstring has
the noise rule for :math:`\epsilon` and the first step :math:`K_0`).

**Each channel at its own scale** (``scaling = "channels"``; ``philc init`` writes it). A
robot's joints answer an input very differently: a stiff shoulder servo (:math:`K_P = 1.2\cdot10^4`) and a
light wrist (:math:`K_P = 73`) differ in static gain by 170 and in the cost's curvature along
their inputs by :math:`170^2 \approx 3\cdot10^4`, and one scalar :math:`K_0` then takes the step
one joint needs and crawls on the other. The same probe measures each channel's curvature,
the Rayleigh quotient restricted to channel c,

.. math:: \kappa_c = \frac{\langle p_c, (\Gamma_{uu} p)_c\rangle + \langle w_c, (\Gamma_{yy} w)_c\rangle
                         - \nu_c}{\langle p_c, p_c\rangle},

with :math:`\nu_c = 2\hat\sigma_c^2\epsilon^{-2}\sum_k w_k(\Gamma_{yy}\mathbf 1)_{kc}` what the noise
adds to :math:`\langle w_c, (\Gamma_{yy}w)_c\rangle` (for a cost diagonal in time). It is exact
for a plant whose channels do not couple, a diagonal estimate otherwise. The law works in the
variables :math:`v_c = u_c\sqrt{\kappa_c}` (Jacobi preconditioning): the plain step is
:math:`d = -D g` with :math:`D = \operatorname{diag}(1/\kappa_c)`, and the two-loop recursion
runs on :math:`D^{1/2}g`, :math:`D^{-1/2}s`, :math:`D^{1/2}y` (an initial matrix
:math:`\gamma D` in place of :math:`\gamma I`, Nocedal & Wright §7.2). A channel whose
:math:`\kappa_c` the probe did not resolve keeps the scalar :math:`K_0`: κ_c ≤ 0, or under noise
an answer :math:`\langle w_c, (\Gamma_{yy}w)_c\rangle` below :data:`SNR`² × :math:`\nu_c` (the probe
rule's signal-to-noise ratio: an answer barely above the noise gives a κ_c near 0 and a step
far too long, ``tests/test_lbfgs.py``).
``scaling = "scalar"`` (the default) is the law with :math:`D = I` (one :math:`K_0`). The
estimate needs probes that start where their nominal trial started: a start elsewhere in the
b-ball adds its free response to w, channel by channel. With the observation tail and a small
ball (``philc init``'s files: T = 2 s, b = 0.002) channel scaling is the faster law on every
arm measured (``benchmarks/bench_zoo.py``, ``docs/hardware.md``); on the paper's tracking
problem (b = 0.05, no tail) it is slower (``benchmarks/bench_scaling.py``), so it is not the
default.

**Probes larger than dry friction** (``probe_min``). A joint with dry (Coulomb) friction f
sticks while the torque on it is below f, so the plant is not differentiable there and a probe
smaller than f measures only one side of the kink: the gradient it returns is not a descent
direction, and the law stalls.
A finite difference wider than the kink measures the secant across it, the gradient of the
cost smoothed over the probe's size, which does point downhill. With ``probe_min`` = f_min
(input units, one per channel or one for all) the probe's largest sample is held at least at
the largest :math:`f_{min,c}`, however small the error becomes:
:math:`\epsilon_k \ge \max_c f_{min,c}/\max_{t,c}|\Gamma_{y,c}(t)|`. (Holding every channel at its
own :math:`f_{min,c}` instead would let the channel with the smallest error set ε, and the
probe on the others grow without bound.)
``philc init`` writes :math:`f_{min} = 3f` from the MJCF's ``frictionloss`` (3, as the noise
rule's signal-to-noise ratio: the kink's share of the secant at most a third).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError
from ..signals import reverse
from .state import LawState

__all__ = ["ProbeRules", "SNR", "probe_min_array"]

#: Signal-to-noise ratio of the probe's answer that ``probe = "snr"`` keeps.
SNR = 3.0


class ProbeRules:
    """The probe's rules, mixed into a law (after :class:`~philc.laws.Law` in its bases) that
    has ``cost``, ``grid``, ``gain``, ``eps``, ``probe``, ``probe_min``, ``scaling``, ``_ip``
    and ``probe_scale`` (:class:`philc.laws.LBFGSLaw`).

    Examples
    --------
    >>> grid = philc.TimeGrid(L=1.0, dt=0.01)
    >>> cost = philc.Cost(philc.Tracking(np.zeros((grid.n_nodes, 1))))
    >>> law = philc.laws.LBFGSLaw(cost, grid, scaling="channels", probe_min=0.3)
    >>> isinstance(law, ProbeRules), law.probe_min
    (True, array([0.3]))
    """

    cost: Any
    grid: Any
    gain: float | None
    eps: float
    probe: str
    probe_min: np.ndarray
    scaling: str

    _ip: Callable[[np.ndarray, np.ndarray], float]
    probe_scale: Callable[[LawState], float]

    def _first_step(
        self, gy: np.ndarray, dy: np.ndarray, g: np.ndarray, value: float, eps: float
    ) -> float:
        """K0 = 1/κ from the probe's response ``dy`` = y_probe − y to ``eps`` R ``gy`` (module
        docstring); the given gain if any."""
        if self.gain is not None:
            return self.gain
        p = reverse(gy)
        w = dy / eps
        pp = self._ip(p, p)
        kappa = (
            (self._ip(p, self.cost.hess_u(p)) + self._ip(w, self.cost.hess_y(w))) / pp
            if pp > 0
            else 0.0
        )
        if np.isfinite(kappa) and kappa > 0:
            return 1.0 / kappa
        gg = self._ip(g, g)
        return value / gg if gg > 0 else 1.0

    def _channel_scale(
        self, gy: np.ndarray, dy: np.ndarray, eps: float, sigma: np.ndarray, k0: float
    ) -> np.ndarray | None:
        r""":math:`D = \operatorname{diag}(1/\kappa_c)` from the probe (module docstring), the
        scalar ``k0`` on a channel the probe did not resolve; None with ``scaling = "scalar"``
        or a given gain."""
        if self.scaling != "channels" or self.gain is not None:
            return None
        p = reverse(gy)
        w = dy / eps
        wts = self.grid.weights
        pp = wts @ (p * p)
        ones = np.ones_like(w)
        noise = 2.0 * np.asarray(sigma, dtype=float) ** 2 / eps**2 * (wts @ self.cost.hess_y(ones))
        answer = wts @ (w * self.cost.hess_y(w))
        num = wts @ (p * self.cost.hess_u(p)) + answer - noise
        kappa = np.divide(num, pp, out=np.zeros(pp.shape), where=pp > 0)
        heard = answer >= SNR**2 * noise  # the channel's answer at least SNR × its noise
        ok = np.isfinite(kappa) & (kappa > 0) & heard
        return np.where(ok, 1.0 / np.where(ok, kappa, 1.0), k0)

    def _probe_eps(self, state: LawState, gy: np.ndarray) -> float:
        r""":math:`\epsilon_k` by the ``probe`` rule (module docstring), times the
        :meth:`~philc.laws.Law.probe_scale` of unsafe probes."""
        return self._probe_rule(state, gy) * self.probe_scale(state)

    def _probe_rule(self, state: LawState, gy: np.ndarray) -> float:
        eps = self._noise_rule(state, gy)
        if not np.any(self.probe_min > 0):
            return eps
        if self.probe_min.size not in (1, gy.shape[1]):
            raise InvalidArgumentError(
                f"`probe_min` must be one number or one per channel ({gy.shape[1]}); got "
                f"{self.probe_min.size}"
            )
        peak = float(np.max(np.abs(gy)))
        return float(max(eps, np.max(self.probe_min) / peak)) if peak > 0 else eps

    def _noise_rule(self, state: LawState, gy: np.ndarray) -> float:
        norm = np.sqrt(self._ip(gy, gy))
        if self.probe == "snr":
            sigma, gain = state.get("noise"), state.get("probe_gain")
            if sigma is None or gain is None or not gain > 0 or norm <= 0:
                return self.eps
            noise = np.sqrt(2.0 * np.sum(np.asarray(sigma) ** 2) * self.grid.L)
            return float(max(self.eps, SNR * noise / (gain * norm)))
        size = state.get("probe_size")
        if self.probe == "scaled" or size is None:
            return self.eps
        return float(size / norm) if norm > 0 and size > 0 else self.eps

    def _probe_gain(self, dy: np.ndarray, gy: np.ndarray, eps: float, sigma: np.ndarray) -> float:
        r"""The plant's gain along the probe, its noise removed (for ``probe = "snr"``):
        :math:`\gamma = \sqrt{\max(\|y_{probe} - y\|^2 - 2\sum_c\sigma_c^2 L, 0)}/\|\epsilon\Gamma_y\|`."""
        dy2 = self._ip(dy, dy) - 2.0 * float(np.sum(sigma**2)) * self.grid.L
        return float(np.sqrt(max(dy2, 0.0)) / (eps * np.sqrt(self._ip(gy, gy)) + 1e-300))


def probe_min_array(value: object) -> np.ndarray:
    """``probe_min`` as a 1-D array of numbers >= 0 (one, or one per channel).

    Examples
    --------
    >>> probe_min_array([0.0, 0.9])
    array([0. , 0.9])
    """
    arr = v.finite_array("probe_min", value)
    if arr.ndim > 1 or np.any(arr < 0):
        raise InvalidArgumentError(
            f"`probe_min` must be a number >= 0 or one per channel; got {value!r}"
        )
    return arr.reshape(-1)

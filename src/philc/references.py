r"""Desired trajectories of the paper's examples (Section IV; readings in ``docs/paper.md``).

Tracking, L = 4 s:

* :math:`\theta_1^d(t) = \tfrac12\sin(\tfrac\pi2(t - 1)) + \tfrac12` (as printed).
* :math:`\theta_2^d` is garbled in the paper. ``"continuous"`` (our reading, the default):
  0 for :math:`t < 3L/8`, then :math:`\tfrac12\sin(\tfrac\pi2(t - 1 - 3L/8)) + \tfrac12`, i.e.
  :math:`\theta_1^d` delayed by 1.5 s; it does **not** end at rest
  (:math:`\theta_2^d(L) \approx 0.854`). ``"literal"``: the printed
  :math:`\tfrac12\sin(\tfrac\pi2(t - 1 + 3L/8)) + \tfrac12`, which jumps at :math:`t = 3L/8`.
  ``"rest-to-rest"``: 0 for t < 1 s, then :math:`\tfrac12 - \tfrac12\cos(2\pi(t - 1)/3)`;
  both joints at rest at t = 0 and t = L.
"""

from __future__ import annotations

import numpy as np

from .errors import InvalidArgumentError

__all__ = ["TRACKING_VARIANTS", "tracking_reference"]

TRACKING_VARIANTS = ("continuous", "literal", "rest-to-rest")


def tracking_reference(t: np.ndarray, L: float = 4.0, variant: str = "continuous") -> np.ndarray:
    """The desired output (theta1_d, theta2_d) at times ``t``; shape (len(t), 2).

    Parameters
    ----------
    t : array_like
        Times in [0, L].
    L : float
        The period (the paper's 4 s; the switch time of theta2_d is 3L/8).
    variant : {"continuous", "literal", "rest-to-rest"}

    Examples
    --------
    >>> t = np.linspace(0.0, 4.0, 5)
    >>> tracking_reference(t, 4.0, "rest-to-rest").round(4)
    array([[0.  , 0.  ],
           [0.5 , 0.  ],
           [1.  , 0.75],
           [0.5 , 0.75],
           [0.  , 0.  ]])
    """
    if variant not in TRACKING_VARIANTS:
        raise InvalidArgumentError(f"`variant` must be one of {TRACKING_VARIANTS}; got {variant!r}")
    t = np.asarray(t, dtype=np.float64)
    th1 = 0.5 * np.sin(0.5 * np.pi * (t - 1.0)) + 0.5
    if variant == "rest-to-rest":
        th2 = np.where(t < 1.0, 0.0, 0.5 - 0.5 * np.cos(2.0 * np.pi * (t - 1.0) / 3.0))
    else:
        shift = -3.0 * L / 8.0 if variant == "continuous" else 3.0 * L / 8.0
        th2 = np.where(t < 3.0 * L / 8.0, 0.0, 0.5 * np.sin(0.5 * np.pi * (t - 1.0 + shift)) + 0.5)
    return np.stack([th1, th2], axis=1)

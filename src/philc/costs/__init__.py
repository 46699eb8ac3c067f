r"""Cost functionals Γ(u, y) on a time grid, with their L2 gradients.

Every term gives its value and its gradients :math:`\Gamma_y, \Gamma_u` as Riesz representers for
the grid's inner product (:func:`philc.signals.inner`), i.e. signals with
:math:`\frac{d}{ds}\Gamma(u, y + s\,v)|_{s=0} = \langle \Gamma_y, v\rangle` — exactly, on the grid.
These are the signals the learning law (6) uses. Every term is quadratic, so its second
derivatives are constant operators (``hess_y``, ``hess_u``), used by Gauss–Newton-type laws.

=====================  ==========================================  =========================================
term                   value                                       gradient
=====================  ==========================================  =========================================
:class:`Tracking`      :math:`\tfrac12 k\|y - y_d\|^2` (8)         :math:`\Gamma_y = k(y - y_d)`
:class:`ViaPoints`     :math:`\tfrac12 k_d\|F(y - y_d)\|^2`        :math:`\Gamma_y = k_d F^2 (y - y_d)`
:class:`TimeSymmetry`  :math:`\tfrac12 k_t\|y - \mathcal{R}y\|^2`  :math:`\Gamma_y = 2k_t(y - \mathcal{R}y)`
:class:`InputEnergy`   :math:`\tfrac12 k_u\|u\|^2`                 :math:`\Gamma_u = k_u u`
=====================  ==========================================  =========================================

The time-symmetry gradient uses that :math:`\mathcal{R}` is a self-adjoint involution:
:math:`(I - \mathcal{R})^*(I - \mathcal{R}) = 2(I - \mathcal{R})`. For an indicator window
:math:`F^2 = F`, so the via-point gradient is the paper's :math:`k_d F(y - y_d)` in (12).
"""

from .cost import Cost, CostValue
from .terms import (
    CostTerm,
    InputEnergy,
    TimeSymmetry,
    Tracking,
    ViaPoints,
    term_noise_moments,
    weighted_noise_moments,
)

__all__ = [
    "CostTerm",
    "Tracking",
    "ViaPoints",
    "TimeSymmetry",
    "InputEnergy",
    "Cost",
    "CostValue",
    "term_noise_moments",
    "weighted_noise_moments",
]

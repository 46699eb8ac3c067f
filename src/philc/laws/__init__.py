"""Learning laws behind one contract (immutable parameters, explicit state): the paper's law
and the baselines. See :mod:`philc.laws.base` for the contract.

The names load on first use (importing ``philc.laws.state`` does not import JAX).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import exports

if TYPE_CHECKING:
    from .base import GainSchedule, Law, Outcome, Request, as_gain
    from .fixed import FixedInputLaw
    from .gradient import VariationalSymmetryLaw
    from .huo import HuoModelFreeLaw
    from .lbfgs import LBFGSLaw
    from .model_curvature import ModelCurvatureLaw
    from .model_gradient import ModelGradientLaw
    from .models import LawModel, law_model
    from .norm_optimal import NormOptimalLaw
    from .ptype import PTypeLaw
    from .state import LawState

_EXPORTS = {
    "Law": ".base",
    "LawState": ".state",
    "Request": ".base",
    "Outcome": ".base",
    "GainSchedule": ".base",
    "as_gain": ".base",
    "VariationalSymmetryLaw": ".gradient",
    "PTypeLaw": ".ptype",
    "ModelGradientLaw": ".model_gradient",
    "NormOptimalLaw": ".norm_optimal",
    "ModelCurvatureLaw": ".model_curvature",
    "LawModel": ".models",
    "law_model": ".models",
    "HuoModelFreeLaw": ".huo",
    "LBFGSLaw": ".lbfgs",
    "FixedInputLaw": ".fixed",
}

__all__ = [
    "Law",
    "LawState",
    "Request",
    "Outcome",
    "GainSchedule",
    "as_gain",
    "VariationalSymmetryLaw",
    "PTypeLaw",
    "ModelGradientLaw",
    "NormOptimalLaw",
    "ModelCurvatureLaw",
    "LawModel",
    "law_model",
    "HuoModelFreeLaw",
    "LBFGSLaw",
    "FixedInputLaw",
]

__getattr__, __dir__ = exports(__name__, _EXPORTS)

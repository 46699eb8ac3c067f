"""Learning laws behind one contract (immutable parameters, explicit state): the paper's law
and the baselines. See :mod:`philc.laws.base` for the contract."""

from .base import GainSchedule, Law, Outcome, Request, as_gain
from .fixed import FixedInputLaw
from .gradient import VariationalSymmetryLaw
from .huo import HuoModelFreeLaw
from .lbfgs import LBFGSLaw
from .model_gradient import ModelGradientLaw
from .norm_optimal import NormOptimalLaw
from .ptype import PTypeLaw
from .state import LawState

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
    "HuoModelFreeLaw",
    "LBFGSLaw",
    "FixedInputLaw",
]

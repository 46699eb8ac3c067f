"""Learning laws behind one stepping interface: the paper's law and the baselines."""

from .base import GainSchedule, Law, Request, as_gain
from .gradient import VariationalSymmetryLaw
from .huo import HuoModelFreeLaw
from .lbfgs import LBFGSLaw
from .model_gradient import ModelGradientLaw
from .norm_optimal import NormOptimalLaw
from .ptype import PTypeLaw

__all__ = [
    "Law",
    "Request",
    "GainSchedule",
    "as_gain",
    "VariationalSymmetryLaw",
    "PTypeLaw",
    "ModelGradientLaw",
    "NormOptimalLaw",
    "HuoModelFreeLaw",
    "LBFGSLaw",
]

"""Learning laws behind one stepping interface."""

from .base import GainSchedule, Law, Request, as_gain
from .gradient import VariationalSymmetryLaw

__all__ = ["Law", "Request", "GainSchedule", "as_gain", "VariationalSymmetryLaw"]

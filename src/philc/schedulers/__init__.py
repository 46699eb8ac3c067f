"""Schedulers: one period (:func:`step`), the repetitive scheme and reset-based ILC."""

from .freeze import run_frozen
from .history import History, TrialRecord
from .ilc import run_ilc
from .repetitive import run_repetitive
from .step import Repetitive, Reset, step

__all__ = [
    "History",
    "TrialRecord",
    "Repetitive",
    "Reset",
    "step",
    "run_ilc",
    "run_repetitive",
    "run_frozen",
]

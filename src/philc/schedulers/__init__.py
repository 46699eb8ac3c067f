"""Schedulers: the repetitive scheme and reset-based ILC."""

from .freeze import run_frozen
from .history import History, TrialRecord
from .ilc import run_ilc
from .repetitive import run_repetitive

__all__ = ["History", "TrialRecord", "run_ilc", "run_repetitive", "run_frozen"]

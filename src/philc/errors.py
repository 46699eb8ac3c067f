"""The philc exception hierarchy.

Every exception subclasses a builtin as well as :class:`PhilcError`, so a user can catch
either ``ValueError`` or ``philc.errors.PhilcError``.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "PhilcError",
    "InvalidArgumentError",
    "StructureError",
    "SimulationError",
    "DivergenceError",
    "MissingDependencyError",
    "RestNotReachedError",
    "PhilcWarning",
]


class PhilcError(Exception):
    """Base class of every error philc raises."""


class InvalidArgumentError(PhilcError, ValueError):
    """An argument has the wrong type, shape or value."""


class StructureError(InvalidArgumentError):
    """A port-Hamiltonian structure is violated (J not skew, R not symmetric PSD, ...)."""


class SimulationError(PhilcError, RuntimeError):
    """A simulation produced non-finite values.

    Attributes
    ----------
    time : float or None
        The first time (relative to the start of the simulated interval) at which the
        state was non-finite.
    trial : int or None
        The index of the trial in which it happened, when raised by a scheduler.
    history : object or None
        The scheduler history up to (not including) the failed trial.
    """

    def __init__(
        self,
        message: str,
        *,
        time: float | None = None,
        trial: int | None = None,
        history: Any = None,
    ) -> None:
        super().__init__(message)
        self.time = time
        self.trial = trial
        self.history = history


class DivergenceError(SimulationError):
    """Learning diverged: the cost became non-finite or grew past the allowed factor."""


class RestNotReachedError(SimulationError):
    """Several waits in a row ended at ``max_wait`` without reaching the ball around the rest point."""


class PhilcWarning(UserWarning):
    """Something that may spoil a run but need not (e.g. a joint limit near the rest point)."""


class MissingDependencyError(PhilcError, ImportError):
    """An optional dependency (CasADi, MuJoCo) is needed but not installed."""

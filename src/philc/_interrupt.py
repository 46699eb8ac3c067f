"""A stop request that outlives a dropped exception.

A signal handler that raises :class:`KeyboardInterrupt` (the CLI's, for SIGTERM and SIGHUP)
can land while Python runs a finalizer or a callback, where an exception is printed as
"Exception ignored" and execution goes on. The handler therefore also records the request
(:func:`request`), and a long run asks for it between periods (:func:`check`).
"""

from __future__ import annotations

__all__ = ["request", "check", "clear"]

_requested: list[str] = []


def request(name: str) -> None:
    """Record that the process was asked to stop (``name``: the signal's name)."""
    _requested.append(name)


def check() -> None:
    """Raise ``KeyboardInterrupt(name)`` if a stop was requested and not yet handled."""
    if _requested:
        raise KeyboardInterrupt(_requested[0])


def clear() -> None:
    """Forget a handled request."""
    _requested.clear()

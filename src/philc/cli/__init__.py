"""The ``philc`` command line: ``parser`` (its arguments and the generated reference) and
``main`` (running a command)."""

from .main import main
from .parser import cli_reference

__all__ = ["cli_reference", "main"]

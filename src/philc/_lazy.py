"""A package's names loaded on first use (PEP 562): what keeps ``import philc`` and a sweep's
own process free of JAX until something needs it."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Iterable, Mapping
from typing import Any

__all__ = ["exports"]


def exports(
    package: str, names: Mapping[str, str], submodules: Iterable[str] = ()
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``: each of ``names`` ({name: module relative
    to the package, e.g. ``".base"``}) is imported from its module when first asked for and
    kept as an attribute; each of ``submodules`` is imported when asked for.

    A module must not share its name with one of ``names`` (importing the module would bind
    it over the name: ``tests/test_config.py`` checks the packages).
    """
    lazy_modules = frozenset(submodules)

    def __getattr__(name: str) -> Any:
        if name in names:
            value = getattr(importlib.import_module(names[name], package), name)
            setattr(sys.modules[package], name, value)  # later look-ups are plain reads
            return value
        if name in lazy_modules:
            return importlib.import_module(f"{package}.{name}")
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(names) | lazy_modules)

    return __getattr__, __dir__

"""Every class and function of the API reference has an example in its docstring, and the
example runs and prints what it shows (doctest; the API pages render the same text).

The names are those of the reference's autosummary tables (``docs/api.md``): ``philc.__all__``
and the subpackages' public names. An example runs with ``np`` (numpy), ``philc``, every name
of ``philc.__all__`` and every name of its own module's ``__all__`` in scope, as the API page
says; outputs are compared with ``NORMALIZE_WHITESPACE`` only (no ellipsis: an example shows
what it prints). Constants and registries (``philc.config.LAWS``, ...) are documented by value.
"""

from __future__ import annotations

import doctest
import importlib
import inspect
import re
from pathlib import Path

import numpy as np
import pytest

import philc

API = (Path(__file__).resolve().parent.parent / "docs" / "api.md").read_text()
TABLES = re.findall(
    r"\.\. currentmodule:: (\S+)\n\n\.\. autosummary::\n(?:   :\S+:.*\n)*\n((?:   \S+\n)+)", API
)


def _resolve(module: str, name: str) -> object:
    obj: object = importlib.import_module(module)
    path = module
    for part in name.split("."):
        path = f"{path}.{part}"
        obj = getattr(obj, part) if hasattr(obj, part) else importlib.import_module(path)
    return obj


NAMES = [
    f"{module}.{name}"
    for module, names in TABLES
    for name in names.split()
    if inspect.isclass(_resolve(module, name)) or inspect.isroutine(_resolve(module, name))
]


def test_the_reference_lists_every_public_name():
    listed = {n for n in NAMES if n.startswith("philc.") and n.count(".") == 1}
    want = {
        f"philc.{n}"
        for n in philc.__all__
        if inspect.isclass(getattr(philc, n)) or inspect.isroutine(getattr(philc, n))
    }
    assert want <= listed, sorted(want - listed)
    for module in {m for m, _ in TABLES if m != "philc"}:  # and each subpackage's
        mod = importlib.import_module(module)
        public = {
            f"{module}.{n}"
            for n in mod.__all__
            if n not in philc.__all__
            and (inspect.isclass(getattr(mod, n)) or inspect.isroutine(getattr(mod, n)))
        }
        assert public <= set(NAMES), sorted(public - set(NAMES))


@pytest.mark.parametrize("full", NAMES)
def test_the_example_of_each_api_name_runs(full):
    module, name = full.rsplit(".", 1)
    mod = importlib.import_module(module)
    scope = {
        "np": np,
        "philc": philc,
        **{n: getattr(philc, n) for n in philc.__all__},
        **{n: getattr(mod, n) for n in getattr(mod, "__all__", [])},
    }
    found = doctest.DocTestFinder(recurse=False).find(_resolve(module, name), full, globs=scope)
    tests = [t for t in found if t.examples]
    assert tests, f"{full}'s docstring has no example"
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    report: list[str] = []
    for test in tests:
        runner.run(test, out=report.append)
    assert runner.failures == 0, "".join(report)

"""Every public name of ``philc`` has an example in its docstring, and the example runs and
prints what it shows (doctest; the API pages of the site render the same text).

The examples run with ``np`` (numpy), ``philc`` and every name of ``philc.__all__`` in scope,
as the API page says; outputs are compared with ``NORMALIZE_WHITESPACE`` only (no ellipsis:
an example shows what it prints).
"""

from __future__ import annotations

import doctest
import inspect

import numpy as np
import pytest

import philc

NAMES = [n for n in philc.__all__ if not inspect.ismodule(getattr(philc, n))]


def _examples(name: str) -> list[doctest.DocTest]:
    obj = getattr(philc, name)
    scope = {"np": np, "philc": philc, **{n: getattr(philc, n) for n in philc.__all__}}
    found = doctest.DocTestFinder(recurse=False).find(obj, f"philc.{name}", globs=scope)
    return [t for t in found if t.examples]


@pytest.mark.parametrize("name", NAMES)
def test_the_example_of_each_public_name_runs(name):
    tests = _examples(name)
    assert tests, f"philc.{name}'s docstring has no example"
    runner = doctest.DocTestRunner(optionflags=doctest.NORMALIZE_WHITESPACE)
    report: list[str] = []
    for test in tests:
        runner.run(test, out=report.append)
    assert runner.failures == 0, "".join(report)

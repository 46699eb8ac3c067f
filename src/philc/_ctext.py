r"""C translations kept per model structure: a new plant of a known structure gets its
kernel's text and parameter vector without translating its jaxprs again.

A system that shares a structure (``PortHamiltonianSystem._template``) hands the C
translation jaxprs traced once per structure, with the plant's numbers bound as their *last*
constants (``_map_jaxprs``). :func:`philc._jaxpr_c.translate` meets those constants first,
after the structure's own: the parameters it appends for one jaxpr are

.. math::  p = (p_{\text{before}},\ p_{\text{numbers}},\ p_{\text{after}}),

where :math:`p_{\text{before}}` (the structure's constants) and :math:`p_{\text{after}}`
(its literals and inner constants) are the same for every plant, and the text depends on the
numbers only through their *pattern* (which are 0, 1 or non-finite, written as literals;
:func:`philc._jaxpr_c.constant_parameters`). So the text and the two fixed parts are kept
under (structure, what, pattern); another plant's vector is assembled from its numbers.
The first translation checks that layout (the numbers are the jaxprs' last constants and
their parameters sit where expected) and keeps nothing when it does not hold.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from ._jaxpr_c import CFunction, constant_parameters, translate
from ._structural import enabled

__all__ = ["translated"]

#: A function that translates like ``translate(name, closed_jaxpr, n_out)`` into one
#: parameter list shared by the kernel's functions.
Translate = Callable[[str, Any, int], CFunction]

_KEPT: dict[tuple, tuple[Any, list[tuple[list[float], list[float]]]]] = {}
_MAX_KEPT = 256  # (structure, what, pattern) entries: a process meets few
_lock = threading.Lock()


def translated(system: Any, what: str, build: Callable[[Translate], Any]) -> tuple[Any, np.ndarray]:
    """``build(translate)``'s result for ``system`` and the kernel's parameter vector.

    ``build`` translates the kernel's functions through the ``translate`` it is given, in a
    fixed order, and returns what the kernel needs of them (its text, …; the same for every
    plant of the structure). With parameters on (``PHILC_STRUCTURAL`` not 0) the vector is
    what the translations appended, plus a trailing 0 (never empty); a system of a known
    structure and pattern skips ``build``. Without parameters the numbers are literals.
    """
    numbers = _numbers(system) if enabled() else None
    if numbers is None:  # literals without parameters; else parameters, nothing kept
        plain: list[float] | None = [] if enabled() else None
        payload = build(lambda name, closed, n_out: translate(name, closed, n_out, plain))
        return payload, _vector(plain or [])
    key, leaves = numbers
    mine, pattern = constant_parameters(leaves)
    entry = (key, what, pattern)
    with _lock:
        kept = _KEPT.get(entry)
    if kept is not None:
        payload, parts = kept
        return payload, _vector([v for before, after in parts for v in (*before, *mine, *after)])
    params: list[float] = []
    layout: list[tuple[list[float], list[float]]] = []
    fits = True

    def translate_one(name: str, closed: Any, n_out: int) -> CFunction:
        nonlocal fits
        start = len(params)
        fn = translate(name, closed, n_out, params)
        consts = list(closed.consts)
        cut = len(consts) - len(leaves)
        if cut < 0 or any(c is not leaf for c, leaf in zip(consts[cut:], leaves, strict=True)):
            fits = False  # not the shared jaxprs (e.g. traced on the system itself)
            return fn
        n_before = len(constant_parameters(consts[:cut])[0])
        mine_at = params[start + n_before : start + n_before + len(mine)]
        if mine_at != mine:
            fits = False
            return fn
        layout.append((params[start : start + n_before], params[start + n_before + len(mine) :]))
        return fn

    payload = build(translate_one)
    if fits:
        with _lock:
            if len(_KEPT) >= _MAX_KEPT:
                _KEPT.pop(next(iter(_KEPT)))
            _KEPT[entry] = (payload, layout)
    return payload, _vector(params)


def _numbers(system: Any) -> tuple[str, list[np.ndarray]] | None:
    """(structure key, numbers) of a system that shares its structure, else None."""
    template = getattr(system, "_template", None)
    shared = template() if template is not None else None
    if shared is None or not system._numbers():
        return None
    return shared[0], system._numbers()


def _vector(params: list[float]) -> np.ndarray:
    return np.array([*params, 0.0], dtype=np.float64)

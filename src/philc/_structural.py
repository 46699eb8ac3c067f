r"""One compiled program per model *structure*: a function's numbers as run-time arguments.

A JAX function that closes over a plant's numbers (masses, lengths, gains, friction, a
setpoint) bakes them into its jaxpr as literals and constants, so ``jax.jit`` compiles it
again for every plant. :func:`structural_jit` traces the function (cheap), splits its jaxpr
into a *skeleton* and a *parameter vector*, and compiles one evaluator per skeleton:

* the parameters are every floating-point literal and constant array of the jaxpr, in the
  order a walk through it meets them (into the calls it inlines: ``pjit``, ``custom_jvp_call``,
  ``custom_vjp_call``, ``checkpoint``, …, and a ``custom_linear_solve``'s solve), packed into
  one vector per dtype;
* the skeleton's key is the walk's record of everything else: each primitive, its static
  parameters, the shapes and dtypes of its operands, which operand is which variable, and the
  values of integer and boolean constants. Two plants that differ only in their numbers have
  one key, so the second reuses the first one's compiled program (in memory, and through
  JAX's persistent compilation cache across processes, since the program is the same).

The evaluator binds the same primitives in the same order, so its results are ``jax.jit``'s
to rounding: XLA folds and reorders the constants ``jax.jit`` bakes into a program, which it
cannot do with run-time arguments (measured: ≤ 4e-15 relative on arm Hessians). They do not
depend on which plant compiled the program (tests compare them bit for bit), so a point of a
sweep gives what it gives alone. A jaxpr with a primitive whose parameters hold a function or
a jaxpr this walk does not inline (``scan``, ``while``, ``cond``, callbacks) is compiled by
``jax.jit`` as before. ``PHILC_STRUCTURAL=0`` turns the sharing off (here, in the C kernels'
parameters and in the reuse of identical plant tables: one program per plant).

:func:`structural_jit` still traces its function once per plant (tracing a Hessian of an
arm's energy costs ~0.1 s, more than running it). :func:`template` removes that: it traces
only a plant's *Hamiltonian* (first order, milliseconds) and returns an evaluator of its
skeleton with the numbers as an argument, one Python object per skeleton; what a system
derives from it (gradients, Hessians, the Jacobians of an RK4 step, the C kernel's jaxprs) is
then a function of (numbers, x, u) traced and compiled once per skeleton (:func:`derived`;
``PortHamiltonianSystem._program``). A template differentiates through its evaluator, so it
binds a ``custom_linear_solve`` as itself (its own derivative rule, its jaxprs' text in the
key) and refuses calls with custom derivative rules (``custom_jvp_call``, ``custom_vjp_call``),
which structural_jit handles as before.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from ._jaxpr_c import _CALLS, Unsupported, _linear_solve, _sub_jaxpr

__all__ = ["structural_jit", "split", "programs", "enabled", "ENV"]

ENV = "PHILC_STRUCTURAL"

#: Call primitives whose inner jaxpr is walked in place of the call (those the C translation
#: inlines too).
_INLINE = _CALLS
#: Compiled evaluators by skeleton key (bounded: a process meets few structures).
_PROGRAMS: dict[str, Callable[..., Any]] = {}
_MAX_PROGRAMS = 512
_lock = threading.Lock()


class _NotStraight(Exception):  # noqa: N818 - a reason to keep jax.jit, not an error
    pass


def _is_literal(var: object) -> bool:
    return type(var).__name__ == "Literal"


def _inner(params: dict) -> tuple[Any, list]:
    try:
        return _sub_jaxpr(params)
    except Unsupported as why:
        raise _NotStraight(str(why)) from None


def _static(params: dict) -> str:
    """The static parameters of an equation not inlined (refused when one is a function or a
    jaxpr, whose text would not say what it computes)."""
    parts = []
    for k in sorted(params):
        value = params[k]
        if callable(value) or hasattr(value, "eqns") or hasattr(value, "jaxpr"):
            raise _NotStraight(f"parameter {k!r} is a function or a jaxpr")
        if isinstance(value, tuple) and any(hasattr(x, "jaxpr") for x in value):
            raise _NotStraight(f"parameter {k!r} holds jaxprs")
        parts.append(f"{k}={value!r}")
    return ",".join(parts)


def _aval(var: object) -> str:
    aval = var.aval  # type: ignore[attr-defined]
    return f"{aval.dtype}{tuple(aval.shape)}{'w' if getattr(aval, 'weak_type', False) else ''}"


class _Walk:
    """One pass over a jaxpr: the skeleton's key and the parameter values, in order."""

    def __init__(self, bind_solves: bool = False) -> None:
        self.key: list[str] = []
        self.values: list[np.ndarray] = []
        self.bind_solves = bind_solves

    def constant(self, value: object, var: Any) -> None:
        arr = np.asarray(value, dtype=var.aval.dtype)
        if np.issubdtype(arr.dtype, np.floating):
            self.key.append(f"P{_aval(var)}")
            self.values.append(arr)
        else:  # integers and booleans shape the computation (indices, masks): in the key
            self.key.append(f"C{_aval(var)}{arr.tolist()!r}")

    def run(self, jaxpr: Any, consts: list) -> None:
        names: dict[Any, int] = {}

        def name(var: object) -> str:
            if _is_literal(var):
                self.constant(var.val, var)  # type: ignore[attr-defined]
                return "L"
            if var not in names:
                names[var] = len(names)
            return f"v{names[var]}"

        for var, c in zip(jaxpr.constvars, consts, strict=True):
            self.constant(c, var)
            name(var)
        self.key.append("in:" + ",".join(name(v) + _aval(v) for v in jaxpr.invars))
        for eqn in jaxpr.eqns:
            ins = ",".join(name(v) for v in eqn.invars)
            prim = eqn.primitive.name
            if prim in _INLINE:
                self.key.append(f"call({ins})[")
                self.run(*_inner(eqn.params))
                self.key.append("]")
            elif prim == "custom_linear_solve" and self.bind_solves:
                self.key.append(f"bound-solve({ins}){{{_bound_solve_key(eqn.params)}}}")
            elif prim == "custom_linear_solve":
                solve = eqn.params["jaxprs"].solve
                self.key.append(f"solve({ins}){eqn.params['const_lengths']!r}[")
                self.run(solve.jaxpr, list(solve.consts))
                self.key.append("]")
            else:
                self.key.append(f"{prim}({ins}){{{_static(eqn.params)}}}")
            self.key.append("->" + ",".join(name(v) + _aval(v) for v in eqn.outvars))
        self.key.append("out:" + ",".join(name(v) for v in jaxpr.outvars))


def _pack(values: list[np.ndarray]) -> dict[str, np.ndarray]:
    """The parameter values as one flat vector per dtype."""
    out: dict[str, list] = {}
    for v in values:
        out.setdefault(str(v.dtype), []).append(np.ravel(v))
    return {k: np.concatenate(parts) for k, parts in out.items()}


def _bound_solve_key(params: dict) -> str:
    """The text of a ``custom_linear_solve`` bound as it is (its jaxprs' own numbers in the
    key, not parameters); refused when its jaxprs hold constant arrays."""
    jaxprs = params["jaxprs"]
    parts = [f"const_lengths={params['const_lengths']!r}"]
    for name in jaxprs._fields:
        closed = getattr(jaxprs, name)
        if closed is None:
            parts.append(f"{name}=None")
            continue
        if closed.consts:
            raise _NotStraight("a linear solve with constant arrays")
        parts.append(f"{name}={closed.jaxpr}")
    return ";".join(parts)


def _evaluator(jaxpr: Any, consts: list, bind_solves: bool = False) -> Callable[..., Any]:
    """``evaluate(packed, *args)``: the skeleton's primitives bound on the parameters read
    from ``packed`` in the walk's order (with ``bind_solves``, a ``custom_linear_solve`` is
    bound as the primitive it is, keeping its derivative rule, instead of inlined)."""

    def evaluate(packed: dict, *args: Any) -> list:
        offsets = dict.fromkeys(packed, 0)

        def take(value: object, aval: Any) -> Any:
            arr = np.asarray(value, dtype=aval.dtype)
            if not np.issubdtype(arr.dtype, np.floating):
                return value
            k, n = str(arr.dtype), arr.size
            start = offsets[k]
            offsets[k] = start + n
            return packed[k][start : start + n].reshape(arr.shape)

        def run(jaxpr: Any, consts: list, args: tuple) -> list:
            env: dict[Any, Any] = {}

            def read(var: Any) -> Any:
                return take(var.val, var.aval) if _is_literal(var) else env[var]

            for var, c in zip(jaxpr.constvars, consts, strict=True):
                env[var] = take(c, var.aval)
            for var, a in zip(jaxpr.invars, args, strict=True):
                env[var] = a
            for eqn in jaxpr.eqns:
                ins = [read(v) for v in eqn.invars]
                if eqn.primitive.name in _INLINE:
                    outs = run(*_inner(eqn.params), tuple(ins))
                elif eqn.primitive.name == "custom_linear_solve" and bind_solves:
                    outs = eqn.primitive.bind(*ins, **eqn.params)
                elif eqn.primitive.name == "custom_linear_solve":
                    outs = run(*_linear_solve(eqn.params, ins))
                else:
                    bind = eqn.primitive.get_bind_params(eqn.params)
                    if isinstance(bind, tuple):  # (subfuns, params) in older JAX releases
                        ans = eqn.primitive.bind(*bind[0], *ins, **bind[1])
                    else:
                        ans = eqn.primitive.bind(*ins, **bind)
                    outs = ans if eqn.primitive.multiple_results else [ans]
                for var, val in zip(eqn.outvars, outs, strict=True):
                    if type(var).__name__ != "DropVar":
                        env[var] = val
            return [read(v) for v in jaxpr.outvars]

        return run(jaxpr, consts, args)

    return evaluate


def split(closed: Any, bind_solves: bool = False) -> tuple[str, dict[str, np.ndarray]]:
    """The skeleton key of a closed jaxpr and its packed parameters (raises
    :class:`_NotStraight` for a jaxpr this module leaves to ``jax.jit``)."""
    walk = _Walk(bind_solves)
    walk.run(closed.jaxpr, list(closed.consts))
    return "\n".join(walk.key), _pack(walk.values)


def enabled() -> bool:
    """False when ``PHILC_STRUCTURAL=0``: every plant gets its own programs and kernels."""
    return os.environ.get(ENV, "") != "0"


def programs() -> int:
    """How many programs this process holds for skeletons: compiled by :func:`structural_jit`,
    and derived (programs and traced jaxprs) by :func:`derived` (for tests and benchmarks)."""
    return len(_PROGRAMS) + len(_DERIVED)


def _program(key: str, closed: Any) -> Callable[..., Any]:
    with _lock:
        program = _PROGRAMS.get(key)
        if program is None:
            if len(_PROGRAMS) >= _MAX_PROGRAMS:
                _PROGRAMS.pop(next(iter(_PROGRAMS)))
            program = jax.jit(_evaluator(closed.jaxpr, list(closed.consts)))
            _PROGRAMS[key] = program
    return program


def structural_jit(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` compiled once per structure (module docstring); called with arrays, it returns
    what ``jax.jit(fn)`` returns (a pytree of arrays), bit for bit.

    The split is made once per shape and dtype of the arguments (a call traces ``fn`` only
    the first time); a function this module cannot split is ``jax.jit(fn)``.
    """
    seen: dict[tuple, tuple[Callable[..., Any], dict, Any]] = {}
    fallback: list[Callable[..., Any]] = [] if enabled() else [jax.jit(fn)]

    def call(*args: Any) -> Any:
        if fallback:
            return fallback[0](*args)
        sig = tuple((np.shape(a), str(getattr(a, "dtype", type(a).__name__))) for a in args)
        if sig not in seen:
            closed, shape = jax.make_jaxpr(fn, return_shape=True)(*args)
            try:
                key, packed = split(closed)
            except _NotStraight:
                fallback.append(jax.jit(fn))
                return fallback[0](*args)
            seen[sig] = (_program(key, closed), packed, jax.tree_util.tree_structure(shape))
        program, packed, tree = seen[sig]
        return jax.tree_util.tree_unflatten(tree, program(packed, *args))

    return call


#: Evaluators of Hamiltonian skeletons, and the programs derived from them, by key.
_TEMPLATES: dict[str, Callable[..., Any]] = {}
_DERIVED: dict[tuple, Any] = {}


def template(fn: Callable[..., Any], *args: Any) -> tuple[str, dict, Callable[..., Any]] | None:
    """``fn``'s skeleton key, its packed parameters and a function ``evaluate(packed, *args)``
    that computes what ``fn`` does with the parameters as arguments, the same Python object
    for every ``fn`` of that skeleton (so what JAX derives from it — gradients, Hessians,
    Jacobians of a step — is traced and compiled once per skeleton). None when the jaxpr
    cannot be split or sharing is off (``PHILC_STRUCTURAL=0``).
    """
    if not enabled():
        return None
    closed = jax.make_jaxpr(fn)(*args)
    if _custom_rules(closed.jaxpr):
        return None
    try:
        key, packed = split(closed, bind_solves=True)
    except _NotStraight:
        return None
    key = "template\n" + key
    with _lock:
        evaluate = _TEMPLATES.get(key)
        if evaluate is None:
            evaluate = _evaluator(closed.jaxpr, list(closed.consts), bind_solves=True)
            _TEMPLATES[key] = evaluate
    return key, packed, evaluate


#: Calls whose derivatives are their own rules, not those of the operations they run: an
#: evaluator that inlines them may be differentiated only where it was traced already
#: differentiated (structural_jit), never as a template (a linear solve is bound as itself).
_CUSTOM_RULES = {"custom_jvp_call", "custom_vjp_call", "custom_vjp_call_jaxpr"}


def _custom_rules(jaxpr: Any) -> bool:
    for eqn in jaxpr.eqns:
        if eqn.primitive.name in _CUSTOM_RULES:
            return True
        if eqn.primitive.name in _INLINE:
            try:
                inner, _ = _sub_jaxpr(eqn.params)
            except Unsupported:
                return True
            if _custom_rules(inner):
                return True
    return False


def derived(key: tuple, build: Callable[[], Any]) -> Any:
    """What is derived from a skeleton under ``key`` (a skeleton key and a name: a compiled
    program, a traced jaxpr), built by ``build()`` the first time."""
    with _lock:
        program = _DERIVED.get(key)
        if program is None:
            if len(_DERIVED) >= _MAX_PROGRAMS:
                _DERIVED.pop(next(iter(_DERIVED)))
            program = build()
            _DERIVED[key] = program
    return program

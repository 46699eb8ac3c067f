"""Straight-line C from a jaxpr: the vector field of a small model as one compiled function.

Every array of the jaxpr is held as a NumPy object array of C expressions, one per element,
so moving data (slice, reshape, transpose, broadcast, pad, concatenate…) emits no code and
every arithmetic element becomes one ``const`` scalar the C compiler can keep in a register.
The operations are those of the jaxpr, in its order and association (sums over a contracted
or reduced axis run from the first index to the last), and the compiler is asked not to
contract or reassociate them, so results agree with XLA's to rounding. Operations on literals
are folded, and ``x + 0``, ``x * 1`` and ``x * 0`` are simplified (the pads and zero entries of
reverse-mode gradients and of J − R are most of a vector field's jaxpr): exact for finite x;
for an infinite or NaN x only a product with a zero factor differs (0 instead of NaN), and a
state that turns non-finite still does so through its other terms. A primitive without a
translation here raises :class:`Unsupported` (the caller then keeps XLA).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Unsupported", "CFunction", "translate", "PRELUDE"]

#: Helpers the generated functions call (NaN-propagating max/min, as XLA's).
PRELUDE = """\
#include <math.h>
static inline double philc_max(double a, double b) { return (a > b || a != a) ? a : b; }
static inline double philc_min(double a, double b) { return (a < b || a != a) ? a : b; }
static inline double philc_sign(double a) { return a > 0 ? 1.0 : (a < 0 ? -1.0 : a); }
"""

MAX_STATEMENTS = 50_000  # beyond this a model is left to XLA (compile time, not correctness)


class Unsupported(Exception):  # noqa: N818 - a reason to fall back, not an error
    """The jaxpr uses something this translator does not produce C for."""


_CTYPE = {"f": "double", "i": "long long", "b": "int"}

_UNARY_F = {
    "neg": "-{0}", "sin": "sin({0})", "cos": "cos({0})", "tan": "tan({0})", "asin": "asin({0})",
    "acos": "acos({0})", "atan": "atan({0})", "sinh": "sinh({0})", "cosh": "cosh({0})",
    "tanh": "tanh({0})", "asinh": "asinh({0})", "acosh": "acosh({0})", "atanh": "atanh({0})",
    "exp": "exp({0})", "exp2": "exp2({0})", "log": "log({0})", "log1p": "log1p({0})",
    "expm1": "expm1({0})", "sqrt": "sqrt({0})", "rsqrt": "1.0 / sqrt({0})", "cbrt": "cbrt({0})",
    "abs": "fabs({0})", "floor": "floor({0})", "ceil": "ceil({0})", "sign": "philc_sign({0})",
    "logistic": "1.0 / (1.0 + exp(-{0}))", "square": "{0} * {0}", "erf": "erf({0})",
    "erfc": "erfc({0})", "lgamma": "lgamma({0})", "is_finite": "isfinite({0}) != 0",
}  # fmt: skip
_UNARY_I = {"neg": "-{0}", "abs": "llabs({0})", "square": "{0} * {0}"}
_BINARY_F = {
    "add": "{0} + {1}", "add_any": "{0} + {1}", "sub": "{0} - {1}", "mul": "{0} * {1}",
    "div": "{0} / {1}", "pow": "pow({0}, {1})", "atan2": "atan2({0}, {1})",
    "rem": "fmod({0}, {1})", "max": "philc_max({0}, {1})", "min": "philc_min({0}, {1})",
    "nextafter": "nextafter({0}, {1})",
}  # fmt: skip
_BINARY_I = {
    "add": "{0} + {1}", "add_any": "{0} + {1}", "sub": "{0} - {1}", "mul": "{0} * {1}",
    "max": "({0} > {1} ? {0} : {1})", "min": "({0} < {1} ? {0} : {1})",
    "and": "{0} & {1}", "or": "{0} | {1}", "xor": "{0} ^ {1}",
}  # fmt: skip
_COMPARE = {"eq": "==", "ne": "!=", "lt": "<", "le": "<=", "gt": ">", "ge": ">="}
_IDENTITY = {"stop_gradient", "copy", "copy_p", "optimization_barrier", "pvary", "device_put"}
_CALLS = {"jit", "pjit", "closed_call", "core_call", "custom_jvp_call", "custom_vjp_call",
          "custom_vjp_call_jaxpr", "checkpoint", "remat", "remat2", "named_call"}  # fmt: skip
_REDUCE = {"reduce_sum": "add", "reduce_prod": "mul", "reduce_max": "max", "reduce_min": "min",
           "reduce_and": "and", "reduce_or": "or"}  # fmt: skip
_CUMULATIVE = {"cumsum": "add", "cumprod": "mul", "cummax": "max", "cummin": "min"}
_INT_LITERAL = re.compile(r"^\(?(-?\d+)LL\)?$")
_FLOAT_LITERAL = re.compile(r"^\(?(-?0x[0-9a-f.]+p[+-]\d+)\)?$")


def _kind(dtype: np.dtype) -> str:
    dtype = np.dtype(dtype)
    if dtype == np.float64:
        return "f"
    if dtype in (np.int64, np.int32, np.int16, np.int8):
        return "i"
    if dtype == np.bool_:
        return "b"
    raise Unsupported(f"dtype {dtype}")


def _literal(value: Any, kind: str) -> str:
    if kind == "b":
        return "1" if bool(value) else "0"
    if kind == "i":
        iv = int(value)
        return f"{iv}LL" if iv >= 0 else f"({iv}LL)"
    fv = float(value)
    if math.isnan(fv):
        return "NAN"
    if math.isinf(fv):
        return "INFINITY" if fv > 0 else "(-INFINITY)"
    text = float.hex(fv)
    return f"({text})" if fv < 0 or text.startswith("-") else text


def _value(expr: str) -> float | None:
    """The value of a finite float literal made by :func:`_literal`, else None."""
    match = _FLOAT_LITERAL.match(expr)
    return float.fromhex(match.group(1)) if match else None


def _literal_array(value: object, kind: str) -> np.ndarray:
    arr = np.asarray(value)
    out = np.empty(arr.shape, dtype=object)
    for idx, x in np.ndenumerate(arr):
        out[idx] = _literal(x, kind)
    return out


def constant_parameters(values: list) -> tuple[list[float], tuple]:
    """What :func:`translate` with ``params`` makes of constant arrays met in this order: the
    values it appends to ``params``, and the *pattern* that, with the jaxpr, fixes the text
    (for each element, None where it is read from ``p``, else the literal written). Every
    float but 0, 1 (whose simplifications shape the code) and non-finite ones is read from
    ``p``."""
    found: list[float] = []
    pattern: list[str | None] = []
    for value in values:
        arr = np.asarray(value)
        kind = _kind(arr.dtype)
        for x in arr.flat:
            fx = float(x) if kind == "f" else 0.0
            if kind == "f" and fx not in (0.0, 1.0) and math.isfinite(fx):
                found.append(fx)
                pattern.append(None)
            else:
                pattern.append(_literal(x, kind))
    return found, tuple(pattern)


class _Writer:
    """Collects the statements of one C function; names temporaries t0, t1, …

    With ``params`` (a list the writer appends to), every float constant of the jaxpr other
    than 0 and 1 (whose simplifications shape the code) and non-finite values is read from
    ``p[k]`` at run time, its value appended as entry k: the text then depends only on the
    model's structure, not on its numbers (:func:`translate`)."""

    def __init__(self, params: list[float] | None = None) -> None:
        self.lines: list[str] = []
        self.params = params

    def constants(self, value: object, kind: str) -> np.ndarray:
        """The C expressions of a constant array of the jaxpr (a literal or a const)."""
        if kind != "f" or self.params is None:
            return _literal_array(value, kind)
        arr = np.asarray(value, dtype=np.float64)
        found, pattern = constant_parameters([arr])
        k = iter(range(len(self.params), len(self.params) + len(found)))
        self.params.extend(found)
        out = np.empty(len(pattern), dtype=object)
        out[:] = [f"p[{next(k)}]" if text is None else text for text in pattern]
        return out.reshape(arr.shape)

    def let(self, kind: str, expr: str) -> str:
        if len(self.lines) >= MAX_STATEMENTS:
            raise Unsupported(f"more than {MAX_STATEMENTS} scalar operations")
        name = f"t{len(self.lines)}"
        self.lines.append(f"const {_CTYPE[kind]} {name} = {expr};")
        return name

    def elementwise(self, template: str, kind: str, args: list[np.ndarray], shape) -> np.ndarray:  # noqa: ANN001
        args = [np.broadcast_to(a, shape) for a in args]
        out = np.empty(shape, dtype=object)
        for idx in np.ndindex(*shape):
            out[idx] = self.let(kind, template.format(*(a[idx] for a in args)))
        return out

    def fold(self, op: str, kind: str, terms: list[Any]) -> str:
        """terms[0] op terms[1] op … left to right, one temporary (literal 0/1 terms dropped)."""
        if kind == "f" and op in ("add", "mul"):
            values = [_value(t) for t in terms]
            if op == "mul" and 0.0 in values:
                return _literal(0.0, "f")
            neutral = 0.0 if op == "add" else 1.0
            terms = [t for t, val in zip(terms, values, strict=True) if val != neutral]
            if not terms:
                return _literal(neutral, "f")
        acc = terms[0]
        for term in terms[1:]:
            acc = (_BINARY_F if kind == "f" else _BINARY_I)[op].format(acc, term)
            if op in ("max", "min") or kind != "f":
                acc = f"({acc})"
        return self.let(kind, acc) if len(terms) > 1 else acc

    def arithmetic(self, op: str, a: np.ndarray, b: np.ndarray, shape) -> np.ndarray:  # noqa: ANN001
        """Float add/sub/mul/div elementwise; literal operands folded, 0 and 1 simplified."""
        a, b = np.broadcast_to(a, shape), np.broadcast_to(b, shape)
        out = np.empty(shape, dtype=object)
        for idx in np.ndindex(*shape):
            out[idx] = self._arithmetic(op, a[idx], b[idx])
        return out

    def _arithmetic(self, op: str, a: Any, b: Any) -> str:
        va, vb = _value(a), _value(b)
        if va is not None and vb is not None:  # IEEE float64, as the C compiler would fold it
            with np.errstate(all="ignore"):
                x, y = np.float64(va), np.float64(vb)
                return _literal({"add": x + y, "sub": x - y, "mul": x * y, "div": x / y}[op], "f")
        if op == "add" and va == 0.0:
            return b
        if op in ("add", "sub") and vb == 0.0:
            return a
        if op == "sub" and va == 0.0:
            return self.let("f", f"-{b}")
        if op == "mul":
            if va == 0.0 or vb == 0.0:  # exact for finite factors (see the module docstring)
                return _literal(0.0, "f")
            if va == 1.0:
                return b
            if vb == 1.0:
                return a
        if op == "div" and vb == 1.0:
            return a
        return self.let("f", _BINARY_F[op].format(a, b))


def _pad(a: np.ndarray, value: str, config) -> np.ndarray:  # noqa: ANN001
    out = a
    for axis, (lo, hi, interior) in enumerate(config):
        lo, hi, interior = int(lo), int(hi), int(interior)
        n = out.shape[axis]
        if interior > 0 and n > 1:
            shape = list(out.shape)
            shape[axis] = n + (n - 1) * interior
            dil = np.full(shape, value, dtype=object)
            index = [slice(None)] * out.ndim
            index[axis] = slice(None, None, interior + 1)
            dil[tuple(index)] = out
            out = dil
        for amount, front in ((lo, True), (hi, False)):
            if amount > 0:
                shape = list(out.shape)
                shape[axis] = amount
                block = np.full(shape, value, dtype=object)
                out = np.concatenate([block, out] if front else [out, block], axis=axis)
            elif amount < 0:
                index = [slice(None)] * out.ndim
                index[axis] = slice(-amount, None) if front else slice(None, amount)
                out = out[tuple(index)]
    return out


def _static_int(expr: str) -> int:
    match = _INT_LITERAL.match(str(expr))
    if match is None:
        raise Unsupported("an index known only at run time")
    return int(match.group(1))


def _sub_jaxpr(params: dict):  # noqa: ANN202 - (jaxpr, consts)
    """The inner jaxpr of a call primitive (one of :data:`_CALLS`) and its constants."""
    for key in ("jaxpr", "call_jaxpr", "fun_jaxpr"):
        if key in params:
            inner = params[key]
            if hasattr(inner, "consts"):  # ClosedJaxpr
                return inner.jaxpr, list(inner.consts)
            return inner, []
    raise Unsupported("a call without a jaxpr")


def _linear_solve(params: dict, ins: list) -> tuple:
    """A ``custom_linear_solve`` as its ``solve`` jaxpr, its constants and its arguments (the
    solve's constants and the right-hand side): what the primitive's lowering evaluates."""
    lengths = params["const_lengths"]
    start = lengths.matvec + lengths.vecmat
    solve = params["jaxprs"].solve
    args = [*ins[start : start + lengths.solve], *ins[sum(lengths) :]]
    return solve.jaxpr, list(solve.consts), args


class _Translator:
    def __init__(self, writer: _Writer) -> None:
        self.w = writer

    def run(self, jaxpr, consts: list, args: list[np.ndarray]) -> list[np.ndarray]:  # noqa: ANN001
        env: dict = {}

        def read(var) -> np.ndarray:  # noqa: ANN001
            if type(var).__name__ == "Literal":
                return self.w.constants(var.val, _kind(var.aval.dtype))
            return env[var]

        for var, c in zip(jaxpr.constvars, consts, strict=True):
            if isinstance(c, np.ndarray) and c.dtype == object:
                env[var] = c
            else:
                env[var] = self.w.constants(np.asarray(c), _kind(var.aval.dtype))
        for var, a in zip(jaxpr.invars, args, strict=True):
            env[var] = a
        for eqn in jaxpr.eqns:
            ins = [read(v) for v in eqn.invars]
            outs = self.eqn(eqn, ins)
            for var, val in zip(eqn.outvars, outs, strict=True):
                if type(var).__name__ != "DropVar":
                    env[var] = val
        return [read(v) for v in jaxpr.outvars]

    def eqn(self, eqn, ins: list[np.ndarray]) -> list[np.ndarray]:  # noqa: ANN001, C901, PLR0911, PLR0912
        name, p = eqn.primitive.name, eqn.params
        out_avals = [v.aval for v in eqn.outvars]
        shape = tuple(out_avals[0].shape)
        kind = _kind(out_avals[0].dtype)
        w = self.w
        if name in _IDENTITY:
            return ins
        if name in _CALLS:
            inner, consts = _sub_jaxpr(p)
            return self.run(inner, consts, ins)
        if name == "custom_linear_solve":
            return self.run(*_linear_solve(p, ins))
        in_kinds = [_kind(v.aval.dtype) for v in eqn.invars] or [kind]
        if name in _COMPARE:
            a, b = ins
            return [w.elementwise(f"{{0}} {_COMPARE[name]} {{1}}", "b", [a, b], shape)]
        if name == "not":
            return [w.elementwise("!{0}" if kind == "b" else "~{0}", kind, ins, shape)]
        if name in ("and", "or", "xor") and kind == "b":
            return [w.elementwise(_BINARY_I[name], "b", ins, shape)]
        if name == "integer_pow":
            return [self._integer_pow(ins[0], int(p["y"]), kind, shape)]
        if name == "round":
            fn = "round" if int(p.get("rounding_method", 0)) == 0 else "nearbyint"
            return [w.elementwise(f"{fn}({{0}})", "f", ins, shape)]
        if name == "clamp":
            lo, x, hi = ins
            if kind != "f":
                raise Unsupported("clamp of integers")
            return [w.elementwise("philc_min(philc_max({1}, {0}), {2})", "f", [lo, x, hi], shape)]
        table_u = _UNARY_F if in_kinds[0] == "f" else _UNARY_I
        if len(ins) == 1 and name in table_u and (kind == in_kinds[0] or name == "is_finite"):
            return [w.elementwise(table_u[name], kind, ins, shape)]
        if kind == "f" and name in ("add", "add_any", "sub", "mul", "div"):
            op = "add" if name == "add_any" else name
            return [w.arithmetic(op, ins[0], ins[1], shape)]
        table_b = _BINARY_F if kind == "f" else _BINARY_I
        if len(ins) == 2 and name in table_b:
            return [w.elementwise(table_b[name], kind, ins, shape)]
        if name == "select_n":
            pred, *cases = ins
            if len(cases) == 1:
                return [cases[0]]
            if in_kinds[0] == "b":
                return [w.elementwise("{0} ? {2} : {1}", kind, [pred, *cases[:2]], shape)]
            expr = f"{{{len(cases)}}}"
            for i in range(len(cases) - 2, -1, -1):
                expr = f"({{0}} == {i} ? {{{i + 1}}} : {expr})"
            return [w.elementwise(expr, kind, [pred, *cases], shape)]
        if name == "convert_element_type":
            src = in_kinds[0]
            if src == kind:
                return ins
            if kind == "f":
                return [w.elementwise("(double)({0})", "f", ins, shape)]
            if kind == "b":
                return [w.elementwise("{0} != 0", "b", ins, shape)]
            if src == "b":
                return [w.elementwise("(long long)({0})", "i", ins, shape)]
            raise Unsupported(f"conversion of {eqn.invars[0].aval.dtype} to an integer")
        return self._structural(name, p, ins, shape, kind)

    def _integer_pow(self, x: np.ndarray, y: int, kind: str, shape) -> np.ndarray:  # noqa: ANN001
        if y == 0:
            return np.full(shape, _literal(1, kind), dtype=object)
        w, n, acc = self.w, abs(y), None
        while n > 0:  # jax's own lowering: binary powering, then 1/acc for y < 0
            if n & 1:
                acc = x if acc is None else w.elementwise("{0} * {1}", kind, [acc, x], shape)
            n >>= 1
            if n > 0:
                x = w.elementwise("{0} * {0}", kind, [x], shape)
        if y < 0:
            if kind != "f":
                raise Unsupported("a negative integer power of an integer")
            assert acc is not None  # y != 0
            acc = w.elementwise("1.0 / {0}", "f", [acc], shape)
        assert acc is not None  # y != 0
        return acc

    def _structural(self, name: str, p: dict, ins: list[np.ndarray], shape, kind: str):  # noqa: ANN001, ANN202, C901, PLR0911, PLR0912
        w = self.w
        if name == "broadcast_in_dim":
            a = ins[0]
            expanded = [1] * len(shape)
            for i, d in enumerate(p["broadcast_dimensions"]):
                expanded[d] = a.shape[i]
            return [np.broadcast_to(a.reshape(expanded), shape).copy()]
        if name == "reshape":
            if p.get("dimensions") not in (None, ()):
                raise Unsupported("reshape with dimensions")
            return [ins[0].reshape(shape)]
        if name == "squeeze":
            return [np.squeeze(ins[0], axis=tuple(p["dimensions"]))]
        if name == "transpose":
            return [ins[0].transpose(p["permutation"])]
        if name == "rev":
            return [np.flip(ins[0], axis=tuple(p["dimensions"]))]
        if name == "slice":
            strides = p["strides"] or (1,) * len(shape)
            index = tuple(
                slice(s, e, st)
                for s, e, st in zip(p["start_indices"], p["limit_indices"], strides, strict=True)
            )
            return [ins[0][index]]
        if name == "concatenate":
            return [np.concatenate(ins, axis=p["dimension"])]
        if name == "stack":
            return [np.stack(ins, axis=p["axis"])]
        if name == "split":
            cuts = np.cumsum(p["sizes"])[:-1]
            return list(np.split(ins[0], cuts, axis=p["axis"]))
        if name == "pad":
            return [_pad(ins[0], ins[1].reshape(()).item(), p["padding_config"])]
        if name == "iota":
            d = p["dimension"]
            grid = np.broadcast_to(
                np.arange(shape[d]).reshape([-1 if i == d else 1 for i in range(len(shape))]), shape
            )
            return [_literal_array(grid, kind)]
        if name == "dynamic_slice":
            a, *starts = ins
            window: list[slice] = []
            for axis, (s, size) in enumerate(zip(starts, p["slice_sizes"], strict=True)):
                lo = min(max(_static_int(s.reshape(()).item()), 0), a.shape[axis] - size)
                window.append(slice(lo, lo + size))
            return [a[tuple(window)]]
        if name == "dynamic_update_slice":
            a, update, *starts = ins
            out, window = a.copy(), []
            for axis, s in enumerate(starts):
                size = update.shape[axis]
                lo = min(max(_static_int(s.reshape(()).item()), 0), a.shape[axis] - size)
                window.append(slice(lo, lo + size))
            out[tuple(window)] = update
            return [out]
        if name == "dot_general":
            return [self._dot(ins[0], ins[1], p["dimension_numbers"], shape, kind)]
        if name in _REDUCE:
            a = ins[0]
            axes = tuple(p["axes"])
            keep = [d for d in range(a.ndim) if d not in axes]
            moved = a.transpose(keep + list(axes)).reshape(len(np.empty(shape).flat), -1)
            op = _REDUCE[name]
            if op in ("and", "or") and kind != "b":
                raise Unsupported(f"{name} of integers")
            flat = [w.fold(op, "i" if kind == "b" else kind, list(row)) for row in moved]
            return [np.array(flat, dtype=object).reshape(shape)]
        if name in _CUMULATIVE:
            a = np.moveaxis(ins[0], p["axis"], -1)
            if p.get("reverse"):
                a = a[..., ::-1]
            out = np.empty(a.shape, dtype=object)
            for idx in np.ndindex(*a.shape[:-1]):
                acc: Any = None
                for j in range(a.shape[-1]):
                    term = a[idx + (j,)]
                    acc = term if acc is None else w.fold(_CUMULATIVE[name], kind, [acc, term])
                    out[idx + (j,)] = acc
            if p.get("reverse"):
                out = out[..., ::-1]
            return [np.moveaxis(out, -1, p["axis"])]
        raise Unsupported(f"primitive {name!r}")

    def _dot(self, lhs: np.ndarray, rhs: np.ndarray, numbers, shape, kind: str) -> np.ndarray:  # noqa: ANN001
        (lc, rc), (lb, rb) = numbers
        lc, rc, lb, rb = (list(map(int, x)) for x in (lc, rc, lb, rb))
        lfree = [d for d in range(lhs.ndim) if d not in lc + lb]
        rfree = [d for d in range(rhs.ndim) if d not in rc + rb]
        nb = int(np.prod([lhs.shape[d] for d in lb], dtype=int))
        nk = int(np.prod([lhs.shape[d] for d in lc], dtype=int))
        L = lhs.transpose(lb + lfree + lc).reshape(nb, -1, nk)
        R = rhs.transpose(rb + rc + rfree).reshape(nb, nk, -1)
        out = np.empty((nb, L.shape[1], R.shape[2]), dtype=object)
        for b, i, j in np.ndindex(*out.shape):
            terms = [self.w._arithmetic("mul", L[b, i, k], R[b, k, j]) for k in range(nk)]
            out[b, i, j] = (
                self.w.fold("add", kind, terms)
                if kind == "f"
                else self.w.let(
                    kind, " + ".join(f"{L[b, i, k]} * {R[b, k, j]}" for k in range(nk)) or "0"
                )
            )
        return out.reshape(shape)


_TEMP = re.compile(r"\bt(\d+)\b")
_ARG = re.compile(r"\ba(\d+)\[(\d+)\]")


@dataclass(frozen=True)
class CFunction:
    """A translated function: its scalar statements and the expressions of its outputs."""

    name: str
    sizes: tuple[int, ...]  # of the arguments a0, a1, …
    statements: tuple[str, ...]
    outputs: tuple[str, ...]

    def source(self, lanes: int = 1) -> str:
        """``static void name(const double *a0, …, const double *p, double *out)`` (``p``:
        the parameters of :func:`translate`); with ``lanes`` = W > 1, ``nameW`` evaluates W
        independent points at once, every statement written W times side by side (argument i
        and ``out`` hold the W points one after the other; ``p`` is shared), which gives the
        processor W independent chains of operations to overlap."""
        params = ", ".join(
            [f"const double *restrict a{i}" for i in range(len(self.sizes))]
            + ["const double *restrict p"]
        )
        lines = list(self.statements) + [f"out[{j}] = {e};" for j, e in enumerate(self.outputs)]
        name = self.name
        if lanes > 1:
            name = f"{self.name}{lanes}"
            n_out = len(self.outputs)
            wide = []
            for line in lines:
                for lane in range(lanes):

                    def temp(m: re.Match[str], k: int = lane) -> str:
                        return f"t{m.group(1)}_{k}"

                    def arg(m: re.Match[str], k: int = lane) -> str:
                        return f"a{m.group(1)}[{k * self.sizes[int(m.group(1))]} + {m.group(2)}]"

                    text = _ARG.sub(arg, _TEMP.sub(temp, line))
                    if text.startswith("out["):
                        text = f"out[{lane * n_out} + {text[4:]}"
                    wide.append(text)
            lines = wide
        body = "\n    ".join(lines)
        return f"static void {name}({params}, double *restrict out) {{\n    {body}\n}}\n"


def translate(name: str, closed_jaxpr, n_out: int, params: list[float] | None = None) -> CFunction:  # noqa: ANN001
    """Translate a jaxpr of float64 arrays to a C function (:meth:`CFunction.source`).

    Parameters
    ----------
    name : str
        The C function's name.
    closed_jaxpr : jax.core.ClosedJaxpr
        Of a function of float64 arrays returning float64 arrays.
    n_out : int
        Total size of the outputs, written to ``out`` in order, each flattened row-major.
    params : list of float, optional
        When given, the jaxpr's float constants other than 0, 1 and non-finite ones are read
        from the function's ``p`` at run time, their values appended to ``params`` in the order
        the translation meets them (the function reads ``p[len(params) before the call] …``).
        Two jaxprs that differ only in those constants then give the same text: the model's
        *structure* (its operations, shapes, and which constants are 0 or 1). The arithmetic is
        the same either way (IEEE operations on the same values; the compiler folds nothing
        that changes a result, as ``-ffp-contract=off`` keeps every product and sum apart).
        Without it the constants are written into the text as literals and ``p`` is unused.

    Raises
    ------
    Unsupported
        For a primitive or dtype without a translation, or a model too large to compile.
    """
    jaxpr = closed_jaxpr.jaxpr
    args, sizes = [], []
    for i, var in enumerate(jaxpr.invars):
        if _kind(var.aval.dtype) != "f":
            raise Unsupported("a non-float64 argument")
        shape = tuple(var.aval.shape)
        sizes.append(int(np.prod(shape, dtype=int)))
        args.append(np.array([f"a{i}[{j}]" for j in range(sizes[-1])], object).reshape(shape))
    writer = _Writer(params)
    outs = _Translator(writer).run(jaxpr, list(closed_jaxpr.consts), args)
    if any(_kind(v.aval.dtype) != "f" for v in jaxpr.outvars):
        raise Unsupported("a non-float64 output")
    flat_out = tuple(e for o in outs for e in o.flat)
    if len(flat_out) != n_out:
        raise Unsupported(f"outputs of total size {len(flat_out)}, expected {n_out}")
    return CFunction(name, tuple(sizes), tuple(writer.lines), flat_out)

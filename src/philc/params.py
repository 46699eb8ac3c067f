"""A TOML key's declaration: its default, one line of documentation and the check that
validates and normalises a value (:class:`Param`), with the checks themselves.

Laws declare their ``[law]`` keys with these (``params`` on the law class), and so do the plant
kinds, cost terms and schedulers of :mod:`philc.config`; ``docs/config.md`` is generated from
the declarations, so it lists exactly the keys that are accepted. A check takes the value and
a :class:`Context` and returns the normalised value or raises ``ValueError(message)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "REQUIRED",
    "Param",
    "Context",
    "Check",
    "number",
    "integer",
    "boolean",
    "text",
    "vector",
    "rows",
    "gain",
    "optional",
    "bounds",
    "any_of",
]


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: The default of a key that must be given.
REQUIRED: Any = _Required()


@dataclass
class Context:
    """What a check may need to know besides the value itself.

    Examples
    --------
    >>> ctx = Context(n_channels=2)
    >>> vector(per_channel=True)([1, 2], ctx)
    [1.0, 2.0]
    """

    n_channels: int | None = None
    L: float | None = None
    dt: float | None = None
    base_dir: Path | None = None
    spec: dict[str, Any] = field(default_factory=dict)  # the sections resolved so far

    def resolve(self, path: str | Path) -> Path:
        """``path``, relative to the configuration file's folder unless absolute."""
        p = Path(path)
        return self.base_dir / p if not p.is_absolute() and self.base_dir is not None else p


Check = Callable[[Any, Context], Any]


@dataclass(frozen=True)
class Param:
    """One TOML key: its default, its meaning, and the check that validates it.

    Examples
    --------
    >>> p = Param(1.0, "a positive weight", check=lambda x: None if x > 0 else "must be positive")
    >>> p.default, p.doc
    (1.0, 'a positive weight')
    """

    default: Any
    doc: str
    check: Check = lambda value, ctx: value  # noqa: E731
    type: str = "any"  # shown in the generated reference


# -- checks: each returns the normalised value or raises ValueError(message) ---------------
def _is_number(x: Any) -> bool:
    return not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x)


def number(
    *, positive: bool = False, nonnegative: bool = False, below: float | None = None
) -> Check:
    """A finite float (optionally > 0, >= 0, or < ``below``).

    Examples
    --------
    >>> check = number(positive=True)
    >>> check(2, Context())
    2.0
    >>> check(-1.0, Context())
    Traceback (most recent call last):
    ValueError: must be positive; got -1.0
    """

    def check(x: Any, ctx: Context) -> float:
        if not _is_number(x):
            raise ValueError(f"must be a finite number; got {x!r}")
        if positive and x <= 0:
            raise ValueError(f"must be positive; got {x!r}")
        if nonnegative and x < 0:
            raise ValueError(f"must be non-negative; got {x!r}")
        if below is not None and x >= below:
            raise ValueError(f"must be below {below:g}; got {x!r}")
        return float(x)

    return check


def integer(minimum: int = 0) -> Check:
    """A whole number >= ``minimum``.

    Examples
    --------
    >>> integer(1)(3, Context())
    3
    """

    def check(x: Any, ctx: Context) -> int:
        if isinstance(x, bool) or not isinstance(x, int) or x < minimum:
            raise ValueError(f"must be a whole number >= {minimum}; got {x!r}")
        return int(x)

    return check


def boolean() -> Check:
    """true or false.

    Examples
    --------
    >>> boolean()(True, Context())
    True
    """

    def check(x: Any, ctx: Context) -> bool:
        if not isinstance(x, bool):
            raise ValueError(f"must be true or false; got {x!r}")
        return x

    return check


def text(choices: tuple[str, ...] | None = None) -> Check:
    """A string (one of ``choices`` if given).

    Examples
    --------
    >>> text(("snr", "fixed"))("snr", Context())
    'snr'
    """

    def check(x: Any, ctx: Context) -> str:
        if not isinstance(x, str):
            raise ValueError(f"must be a string; got {x!r}")
        if choices is not None and x not in choices:
            raise ValueError(f"must be one of {list(choices)}; got {x!r}")
        return x

    return check


def vector(
    *,
    length: int | None = None,
    per_channel: bool = False,
    nonnegative: bool = False,
    positive: bool = False,
    min_length: int = 1,
    increasing: bool = False,
) -> Check:
    """A list of finite numbers (of ``length``, or one per channel with ``per_channel``;
    strictly increasing with ``increasing``).

    Examples
    --------
    >>> vector(per_channel=True, nonnegative=True)([0.5, 1], Context(n_channels=2))
    [0.5, 1.0]
    """
    item = number(nonnegative=nonnegative, positive=positive)

    def check(x: Any, ctx: Context) -> list[float]:
        if not isinstance(x, (list, tuple)):
            raise ValueError(f"must be a list of numbers; got {x!r}")
        want = ctx.n_channels if per_channel else length
        if want is not None and len(x) != want:
            what = "one per channel" if per_channel else "entries"
            raise ValueError(f"must have {want} entries ({what}); got {len(x)}")
        if len(x) < min_length:
            raise ValueError(f"must have at least {min_length} entries; got {len(x)}")
        out = []
        for i, e in enumerate(x):
            try:
                out.append(item(e, ctx))
            except ValueError as exc:
                raise ValueError(f"entry {i}: {exc}") from None
        if increasing:
            bad = [k for k in range(1, len(out)) if out[k] <= out[k - 1]]
            if bad:
                k = bad[0]
                raise ValueError(
                    f"must be strictly increasing; entry {k} = {out[k]} follows {out[k - 1]}"
                )
        return out

    return check


def rows(count: int, what: str = "time") -> Check:
    """A list of ``count`` rows, each one number per channel (a scalar row for one channel)."""
    row = vector(per_channel=True)

    def check(x: Any, ctx: Context) -> list[list[float]]:
        if not isinstance(x, list) or len(x) != count:
            raise ValueError(f"must have one row per {what} ({count}); got {x!r}")
        out = []
        for i, r in enumerate(x):
            try:
                out.append(row(r if isinstance(r, list) else [r], ctx))
            except ValueError as exc:
                raise ValueError(f"row {i}: {exc}") from None
        return out

    return check


def gain() -> Check:
    """A number >= 0, or one number >= 0 per channel."""
    scalar = number(nonnegative=True)
    per = vector(per_channel=True, nonnegative=True)

    def check(x: Any, ctx: Context) -> float | list[float]:
        if isinstance(x, (list, tuple)):
            if len(x) == 1:
                return scalar(x[0], ctx)
            return per(x, ctx)
        return scalar(x, ctx)

    return check


def optional(inner: Check) -> Check:
    """None (the key left out) or a value ``inner`` accepts.

    Examples
    --------
    >>> check = optional(number())
    >>> check(None, Context()), check(1, Context())
    (None, 1.0)
    """

    def check(x: Any, ctx: Context) -> Any:
        return None if x is None else inner(x, ctx)

    return check


def bounds() -> Check:
    """A pair [lower, upper], each a number or one number per channel, lower <= upper."""
    one = any_of(number(), vector(per_channel=True))

    def check(x: Any, ctx: Context) -> list:
        if not isinstance(x, (list, tuple)) or len(x) != 2:
            raise ValueError(f"must be a pair [lower, upper]; got {x!r}")
        lo, hi = one(x[0], ctx), one(x[1], ctx)
        los = lo if isinstance(lo, list) else [lo] * (ctx.n_channels or 1)
        his = hi if isinstance(hi, list) else [hi] * (ctx.n_channels or 1)
        if any(a > b for a, b in zip(los, his, strict=False)):
            raise ValueError(f"must have lower <= upper; got {x!r}")
        return [lo, hi]

    return check


def any_of(*checks: Check) -> Check:
    """The first of ``checks`` that accepts the value (the last one's message otherwise)."""

    def check(x: Any, ctx: Context) -> Any:
        err: ValueError | None = None
        for c in checks:
            try:
                return c(x, ctx)
            except ValueError as exc:
                err = exc
        raise err  # type: ignore[misc]

    return check

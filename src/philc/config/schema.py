"""The registries of the run description (machinery of philc.config) and its error.

A *kind* (a plant model, a law, a cost term, a scheduler ...) declares its TOML keys as
:class:`philc.params.Param` values; :class:`Registry` maps kind names to :class:`Kind`
entries; ``docs/config.md`` is generated from the registries, so it lists exactly the keys that
are accepted.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Generic, TypeVar

from ..errors import InvalidArgumentError
from ..params import Param

__all__ = ["Kind", "Registry", "ConfigError", "K"]


class ConfigError(InvalidArgumentError):
    """A configuration file or value is malformed; the message names file, key and line.

    Examples
    --------
    >>> try:
    ...     philc.RunSpec.from_dict({"name": "c", "cost": {"tracking": {}}, "law": {"gian": 1.0}})
    ... except ConfigError as err:
    ...     print(err)
    ...
    <config>: [law] gian: unknown key; expected one of ['anneal', 'bounds', 'eps', 'gain', 'gain_decay', 'kind', 'model', 'repeats']
    """


@dataclass(frozen=True)
class Kind:
    """A registered kind: its name, parameters, documentation, builder and parameter check.

    Registries of kinds with more to say (a plant's channels, whether a law takes the
    observation tail) hold a subclass with those fields (``philc.config.kinds``).

    Examples
    --------
    >>> kind = philc.config.SCHEDULERS["repetitive"]
    >>> kind.name, "b" in kind.params
    ('repetitive', True)
    """

    name: str
    params: Mapping[str, Param]
    doc: str
    build: Callable[..., Any] | None = None
    check: Callable[[dict], None] | None = None

    def make(self, *args: Any, **kwargs: Any) -> Any:
        """Call the builder (a kind registered for documentation only has none)."""
        if self.build is None:
            raise InvalidArgumentError(f"{self.name!r} has no builder; it documents keys only")
        return self.build(*args, **kwargs)

    def validate(self, params: dict) -> None:
        """Check the resolved parameters together (``check``); raises ValueError(message)."""
        if self.check is not None:
            self.check(params)


K = TypeVar("K", bound=Kind)


class Registry(Generic[K]):
    """Named kinds of one table (``[plant] model``, ``[law] kind``, ``[cost.<term>]`` ...), each
    an instance of ``kind_type``."""

    def __init__(self, what: str, table: str, key: str | None, kind_type: type[K]) -> None:
        self.what, self.table, self.key, self.kind_type = what, table, key, kind_type
        self._kinds: dict[str, K] = {}

    def register(
        self,
        name: str,
        *,
        params: Mapping[str, Param],
        build: Callable[..., Any] | None = None,
        doc: str = "",
        replace: bool = False,
        **fields: Any,
    ) -> K:
        """Add kind ``name``; ``fields`` are those of the registry's kind type (e.g.
        :class:`~philc.config.kinds.PlantKind`'s ``channels``); ``replace=True`` overrides an
        existing kind."""
        if not isinstance(name, str) or not name:
            raise InvalidArgumentError(
                f"a {self.what} name must be a non-empty string; got {name!r}"
            )
        if name in self._kinds and not replace:
            raise InvalidArgumentError(
                f"{self.what} {name!r} is already registered (pass replace=True to override it)"
            )
        for key, p in params.items():
            if not isinstance(p, Param):
                raise InvalidArgumentError(
                    f"parameter {key!r} of {self.what} {name!r} must be a philc Param; got {p!r}"
                )
        known = {f.name for f in dataclasses.fields(self.kind_type)} - {"name", "params", "doc"}
        unknown = sorted(set(fields) - known)
        if unknown:
            raise InvalidArgumentError(
                f"{self.what} {name!r}: unknown field(s) {unknown}; a "
                f"{self.kind_type.__name__} has {sorted(known - {'build'})}"
            )
        kind = self.kind_type(
            name=name, params=MappingProxyType(dict(params)), doc=doc, build=build, **fields
        )
        self._kinds[name] = kind
        return kind

    def unregister(self, name: str) -> None:
        """Remove kind ``name`` (for tests and plugins that clean up)."""
        self._kinds.pop(name, None)

    def __contains__(self, name: object) -> bool:
        return name in self._kinds

    def __getitem__(self, name: str | None) -> K:  # None: a table without a kind
        if name is None:
            raise KeyError(f"{self.what}: no kind given")
        return self._kinds[name]

    def names(self) -> list[str]:
        """The registered names, sorted."""
        return sorted(self._kinds)

    def kinds(self) -> list[K]:
        """The registered kinds, in name order."""
        return [self._kinds[n] for n in self.names()]

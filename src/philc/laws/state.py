r"""The state of a learning law: a small immutable value, serialisable and restorable exactly.

A law's parameters never change; everything that does (the current input, the stage of the
update, the outputs it waits to combine, an L-BFGS memory, counters) is a :class:`LawState`.
The law returns a new state from every update and takes it back for the next request, so a
run can be stopped after any trial and continued from the stored state bit for bit.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from types import MappingProxyType
from typing import Any

import numpy as np

from ..errors import InvalidArgumentError

__all__ = ["LawState", "hash_entries"]

_SCALARS = (bool, int, float, str, type(None))
# json.dumps(value, sort_keys=True, default=...) builds an encoder per call; one shared encoder
# writes the same text
_JSON = json.JSONEncoder(sort_keys=True, default=lambda o: o.item())


def hash_entries(items: Mapping[str, Any]) -> str:
    """SHA-256 of named arrays (dtype, shape and bytes) and JSON scalars, in name order."""
    h = hashlib.sha256()
    for key in sorted(items):
        value = items[key]
        h.update(key.encode())
        if isinstance(value, np.ndarray):
            arr = np.ascontiguousarray(value)
            h.update(f"{arr.dtype.str}{arr.shape}".encode())
            h.update(arr.tobytes())
        else:
            h.update(_JSON.encode(value).encode())
    return h.hexdigest()


def _freeze_value(key: str, value: Any) -> Any:
    if isinstance(value, np.ndarray):
        if not value.flags.writeable and value.flags.owndata:
            return value  # frozen by an earlier state: share it (evolve copies nothing)
        arr = np.array(value, dtype=value.dtype, copy=True)
        arr.setflags(write=False)
        return arr
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if isinstance(value, _SCALARS):
        return value
    raise InvalidArgumentError(
        f"law state entry `{key}` must be an array, a number, a string, a bool or None; "
        f"got {type(value).__name__}"
    )


@dataclass(frozen=True, eq=False)
class LawState:
    """What a law carries from one trial to the next.

    Attributes
    ----------
    u : ndarray (N + 1, m)
        The current nominal input :math:`\\bar u`.
    iteration : int
        Completed updates of the input.
    trials : int
        Trials observed so far.
    stage : str
        Which trial the law waits for next ("nominal", "probe", "candidate", ...).
    data : mapping
        Law-specific entries: arrays, numbers, strings, bools or None.

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.01)
    >>> law = VariationalSymmetryLaw(Cost(Tracking(np.ones((grid.n_nodes, 2)))), grid, gain=10.0)
    >>> state = law.init(grid.zeros(2))
    >>> state.stage, state.iteration, state.trials, state.u.shape
    ('nominal', 0, 0, (101, 2))
    """

    u: np.ndarray
    iteration: int = 0
    trials: int = 0
    stage: str = "nominal"
    data: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "u", _freeze_value("u", np.asarray(self.u, dtype=np.float64)))
        frozen = {str(k): _freeze_value(str(k), v) for k, v in dict(self.data).items()}
        object.__setattr__(self, "data", MappingProxyType(frozen))
        object.__setattr__(self, "iteration", int(self.iteration))
        object.__setattr__(self, "trials", int(self.trials))
        object.__setattr__(self, "stage", str(self.stage))

    def __getitem__(self, key: str) -> Any:
        return self.data[key]

    def get(self, key: str, default: Any = None) -> Any:
        """A law-specific entry, or ``default``."""
        return self.data.get(key, default)

    def evolve(self, *, data: Mapping[str, Any] | None = None, **changes: Any) -> LawState:
        """A new state with some fields changed; ``data`` entries are merged into the old ones."""
        if data is not None:
            changes["data"] = {**self.data, **data}
        return replace(self, **changes)

    # -- serialisation ------------------------------------------------------------------
    def to_flat(self) -> dict[str, Any]:
        """Every entry as ``name -> array or scalar`` (data entries prefixed ``data.``)."""
        out: dict[str, Any] = {
            "u": self.u,
            "iteration": self.iteration,
            "trials": self.trials,
            "stage": self.stage,
        }
        out.update({f"data.{k}": v for k, v in self.data.items()})
        return out

    @classmethod
    def from_flat(cls, flat: Mapping[str, Any]) -> LawState:
        """The inverse of :meth:`to_flat`."""
        missing = [k for k in ("u", "iteration", "trials", "stage") if k not in flat]
        if missing:
            raise InvalidArgumentError(f"a stored law state lacks {missing}")
        data = {k[5:]: v for k, v in flat.items() if k.startswith("data.")}
        return cls(
            np.asarray(flat["u"]),
            int(flat["iteration"]),
            int(flat["trials"]),
            str(flat["stage"]),
            data,
        )

    def digest(self) -> str:
        """SHA-256 of every entry (names, dtypes, shapes and bytes): equal iff bit-identical."""
        return self._digest

    @cached_property
    def _digest(self) -> str:  # the state is immutable: hash it once
        return hash_entries(self.to_flat())

    def same_as(self, other: object) -> bool:
        """Whether ``other`` is a bit-identical state."""
        return isinstance(other, LawState) and self.digest() == other.digest()

    def __repr__(self) -> str:
        keys = ", ".join(sorted(self.data))
        return (
            f"LawState(stage={self.stage!r}, iteration={self.iteration}, trials={self.trials}, "
            f"u.shape={self.u.shape}, data=[{keys}])"
        )

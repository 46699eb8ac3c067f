"""The fixed tables of a run description (``[grid]``, ``[tail]``, ``[noise]``, ``[safety]``,
``[device]``, ``[feedback]``) with their parameters, the top-level keys, and reading TOML."""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from ..params import REQUIRED, Context, Param, boolean, integer, number, optional, vector
from .schema import ConfigError

GRID_PARAMS: dict[str, Param] = {
    "L": Param(4.0, "period L [s]", number(positive=True), "float"),
    "dt": Param(
        1e-3, "time step [s]; must divide L into whole steps", number(positive=True), "float"
    ),
}
TAIL_PARAMS: dict[str, Param] = {
    "T": Param(
        2.0, "length of the observation tail after each period [s]", number(positive=True), "float"
    ),
    "w": Param(
        1.0, "weight w of ½ w ∫_L^{L+T} |y − y_rest|² dt", number(nonnegative=True), "float"
    ),
    "y_rest": Param(
        None, "the output at rest; zeros when left out", optional(vector(per_channel=True)), "list"
    ),
}


def _per_channel_nonnegative(x: Any, ctx: Context) -> float | list[float]:
    """A non-negative finite number, or a list of them with one per channel."""
    if isinstance(x, (list, tuple)):
        return vector(per_channel=True, nonnegative=True)(x, ctx)
    return number(nonnegative=True)(x, ctx)


NOISE_PARAMS: dict[str, Param] = {
    "std": Param(
        0.0,
        "standard deviation σ of Gaussian sensor noise on every measured output (one number, "
        "or one per channel, in the output's units)",
        _per_channel_nonnegative,
        "float or list",
    ),
    "resolution": Param(
        0.0,
        "encoder resolution q (output units per count, one number or one per channel): the "
        "measured output is rounded to whole counts after the noise; 0: none",
        _per_channel_nonnegative,
        "float or list",
    ),
    "input_std": Param(
        0.0,
        "standard deviation of Gaussian actuator noise added to the applied input (one number "
        "or one per channel); the trial records the commanded input",
        _per_channel_nonnegative,
        "float or list",
    ),
    "seed": Param(
        0, "seed of the noise (trial k draws from default_rng([seed, k]))", integer(0), "int"
    ),
}


def _per_channel_number(positive: bool = False):  # noqa: ANN202 - a Check
    def check(x: Any, ctx: Context) -> float | list[float]:
        if isinstance(x, (list, tuple)):
            return vector(per_channel=True, positive=positive)(x, ctx)
        return number(positive=positive)(x, ctx)

    return check


def _optional_per_channel(doc: str, positive: bool = False) -> Param:
    return Param(None, doc, optional(_per_channel_number(positive)), "float or list")


SAFETY_PARAMS: dict[str, Param] = {
    "u_max": _optional_per_channel(
        "|u| ≤ u_max on every sample sent (one number or one per channel); a request beyond it "
        "is clipped before it is sent and the clipped samples counted",
        positive=True,
    ),
    "u_rate": _optional_per_channel(
        "|du/dt| ≤ u_rate [input units/s] between grid nodes (a slew-rate limiter run forward "
        "through the period, before sending)",
        positive=True,
    ),
    "step": Param(
        None,
        "trust region of the learning updates: ‖Δū‖∞ ≤ step per update (the law scales its "
        "step); halved after every unsafe trial",
        optional(number(positive=True)),
        "float",
    ),
    "y_lower": _optional_per_channel(
        "lower side of the output envelope (one number or one per channel); a trial whose "
        "output goes below it is aborted (a device) or flagged (a simulation) as unsafe"
    ),
    "y_upper": _optional_per_channel("upper side of the output envelope"),
    "y_margin": Param(
        0.05,
        "where y_lower/y_upper are left out and the model has joint ranges: the envelope is "
        "each range shrunk by this fraction of its width at both ends (0 ≤ margin < 0.5)",
        number(nonnegative=True, below=0.5),
        "float",
    ),
}
FEEDBACK_KEYS = ("KP", "KD", "setpoint", "gravity_compensation")
TOP_KEYS = (
    "name",
    "plugins",
    "plant",
    "feedback",
    "grid",
    "cost",
    "tail",
    "law",
    "scheduler",
    "noise",
    "safety",
    "device",
)
#: Keys that may change between a run and its resume (they do not change any computed number).
NOT_FINGERPRINTED = ("name", "scheduler.periods")
#: Keys added after run directories already existed, with the value that reproduces the older
#: behaviour: left out of the fingerprint at that value, so that older runs still resume.
LATER_KEYS = {
    "plant.input_delay": 0.0,
    "plant.integrator": "model",
    "noise.resolution": 0.0,
    "noise.input_std": 0.0,
    "scheduler.stop_at_floor": 0.0,
}


def _feedback_params(defaults: dict | None) -> dict[str, Param]:
    d = defaults or {}
    return {
        "KP": Param(
            d.get("KP", REQUIRED),
            "proportional gains of the PD pre-feedback, one per joint",
            vector(per_channel=True, nonnegative=True),
            "list",
        ),
        "KD": Param(
            d.get("KD", REQUIRED),
            "derivative gains of the PD pre-feedback, one per joint",
            vector(per_channel=True, nonnegative=True),
            "list",
        ),
        "setpoint": Param(
            None,
            "PD setpoint q_r, one per joint: u = ū − KP (q − q_r) − KD q̇ (zeros when left out); "
            "places the rest point, e.g. inside the joints' ranges",
            optional(vector(per_channel=True)),
            "list",
        ),
        "gravity_compensation": Param(
            False,
            "add the gravity torque ∂V/∂q to the pre-feedback (then the rest point is the setpoint)",
            boolean(),
            "bool",
        ),
    }


#: The longest run philc accepts, in grid steps (about 32 years at 1 ms): past it the step
#: counts of a wait or of the clock overflow downstream.
MAX_STEPS = 1e12


def read_toml(path: str | Path, what: str = "configuration") -> tuple[dict, str]:
    """The table and the text of a TOML file; :class:`ConfigError` naming the file otherwise."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no such {what} file")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: not a text file (a TOML {what} is UTF-8 text)") from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot be read: {exc.strerror}") from None
    if text.startswith("\ufeff"):  # a byte-order mark, as some Windows editors write: not TOML
        text = text[1:]
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None


def _freeze(value: Any) -> Any:
    if isinstance(value, dict):
        return MappingProxyType({k: _freeze(v) for k, v in value.items()})
    if isinstance(value, (list, tuple)):
        return tuple(_freeze(v) for v in value)
    return value


def _thaw(value: Any, keep_none: bool = False) -> Any:
    if isinstance(value, Mapping):
        return {k: _thaw(v, keep_none) for k, v in value.items() if keep_none or v is not None}
    if isinstance(value, tuple):
        return [_thaw(v, keep_none) for v in value]
    return value


@dataclass(frozen=True)
class Section:
    """One table of a spec: its kind (where the table has one) and its resolved parameters.

    Examples
    --------
    >>> spec = philc.RunSpec.from_dict({"name": "s", "cost": {"tracking": {}}, "law": {"gain": 60.0}})
    >>> law = spec.law                            # a Section: its kind and its resolved keys
    >>> law.kind, law["gain"], law.get("eps")
    ('variational-symmetry', 60.0, 1.0)
    """

    kind: str | None
    params: Mapping[str, Any]

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", _freeze(dict(self.params)))

    def __getitem__(self, key: str) -> Any:
        return (
            _thaw(self.params[key])
            if isinstance(self.params[key], (tuple, Mapping))
            else self.params[key]
        )

    def get(self, key: str, default: Any = None) -> Any:
        return self[key] if key in self.params else default

    def to_dict(self) -> dict[str, Any]:
        """The table as TOML would hold it (None entries left out)."""
        return _thaw(self.params)

    def values(self) -> dict[str, Any]:
        """Every parameter, None (left out) included: what builders receive."""
        return _thaw(self.params, keep_none=True)

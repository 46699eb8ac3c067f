"""``[plant] model = "device"``: a machine driven in real time (:class:`philc.RealtimeDevice`).

The device object comes from a factory the configuration names, ``factory =
"package.module:function"`` or ``"rig.py:function"`` (a file relative to the TOML), called with
the ``[plant.args]`` table as keywords. ``[device]`` holds the timing and fault settings.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..params import Context, Param, integer, number, optional
from .kinds import PLANTS
from .plant_kinds import _names

__all__ = ["DEVICE_PARAMS", "load_factory"]

DEVICE_PARAMS: dict[str, Param] = {
    "max_late": Param(
        None,
        "late or missed ticks a trial may have before it is run again (after a wait); 1 % of the "
        "period's ticks when left out",
        optional(integer(0)),
        "int",
    ),
    "late_after": Param(
        None,
        "a tick sent more than this after its due time is late [s]; half the grid step when "
        "left out",
        optional(number(positive=True)),
        "float",
    ),
    "retries": Param(
        1,
        "after a device fault (an exception, a NaN or wrong-shaped reading): stop(), wait, and "
        "run the trial again this many times before the run stops",
        integer(0),
        "int",
    ),
    "timeout": Param(
        None,
        "a device call that has not returned after this long is a hang [s]: stop() is called "
        "and the run stops; max(0.5 s, L/10) when left out",
        optional(number(positive=True)),
        "float",
    ),
    "hold": Param(
        0.1,
        "for a device that reports no state: the wait ends once every output of the last "
        "hold seconds was within b of the rest output",
        number(nonnegative=True),
        "float",
    ),
}


def load_factory(ref: str, base_dir: Path | None = None) -> Callable[..., Any]:
    """The callable ``module:name`` or ``file.py:name`` refers to."""
    where, _, name = ref.rpartition(":")
    if not where or not name:
        raise ValueError(f"must be 'package.module:function' or 'file.py:function'; got {ref!r}")
    if where.endswith(".py"):
        path = Context(base_dir=base_dir).resolve(where).resolve()
        if not path.is_file():
            raise ValueError(f"no such file: {path}")
        mod_name = f"philc_device_{hashlib.sha1(str(path).encode()).hexdigest()[:12]}"
        module = sys.modules.get(mod_name)
        if module is None:
            spec = importlib.util.spec_from_file_location(mod_name, path)
            module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
            sys.modules[mod_name] = module
            spec.loader.exec_module(module)  # type: ignore[union-attr]
    else:
        module = importlib.import_module(where)
    fn = getattr(module, name, None)
    if not callable(fn):
        raise ValueError(f"{where!r} has no callable {name!r}")
    return fn


def _factory(x: Any, ctx: Context) -> str:
    if not isinstance(x, str):
        raise ValueError(f"must be 'package.module:function' or 'file.py:function'; got {x!r}")
    try:
        load_factory(x, ctx.base_dir)
    except ValueError:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's module: say what it raised
        raise ValueError(f"importing {x!r} failed: {type(exc).__name__}: {exc}") from None
    where, _, name = x.rpartition(":")
    if where.endswith(".py"):
        return f"{ctx.resolve(where).resolve()}:{name}"
    return x


def _args(x: Any, ctx: Context) -> dict:
    if x is None:
        return {}
    if not isinstance(x, dict):
        raise ValueError(f"must be a table of keyword arguments for the factory; got {x!r}")
    out = {}
    for key, value in x.items():
        if isinstance(value, str) and not value.startswith("package:"):
            path = ctx.resolve(value)
            if path.is_file():  # a file next to the TOML: made absolute
                value = str(path.resolve())
        elif isinstance(value, str):
            from .plant_kinds import package_file

            value = str(package_file(value))
        out[key] = value
    return out


PLANTS.register(
    "device",
    doc="A machine driven in real time by philc (philc.RealtimeDevice); the factory returns "
    "its device object (exchange/command+read, stop).",
    params={
        "factory": Param(
            "philc.plants.standin:MujocoStandIn",
            "'package.module:function' or 'file.py:function' (relative to the TOML) returning the "
            "device; called with [plant.args] as keywords",
            _factory,
            "str",
        ),
        "channels": Param(
            ["q1", "q2"], "names of the channels (one per input and output)", _names, "list"
        ),
        "args": Param(
            None,
            "keyword arguments of the factory (strings naming a file next to the TOML, or "
            "'package:<pkg>/<path>', become absolute paths)",
            _args,
            "table",
        ),
    },
    channels=lambda p: len(p["channels"]),
    channel_names=lambda p: [str(c) for c in p["channels"]],
    feedback_defaults=lambda p: {
        "KP": [0.0] * len(p["channels"]),
        "KD": [0.0] * len(p["channels"]),
    },
    system=None,
    device=True,
)

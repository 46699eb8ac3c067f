"""The law kinds of ``[law] kind``, and :func:`register_law`: a law class registered with the
keys it declares (``config_params``, ``from_config``), or, for a user's law that declares none,
with its parameters read from its constructor and numpydoc docstring. The built-in laws are
registered the same way."""

from __future__ import annotations

import inspect
import re
from typing import TYPE_CHECKING, Any

from .. import laws
from ..errors import InvalidArgumentError
from ..laws.gradient import VariationalSymmetryLaw
from ..laws.huo import HuoModelFreeLaw
from ..laws.keys import BOUNDS
from ..laws.lbfgs import BarzilaiBorweinLaw, LBFGSLaw
from ..laws.model_curvature import ModelCurvatureLaw
from ..laws.model_gradient import ModelGradientLaw
from ..laws.norm_optimal import NormOptimalLaw
from ..laws.ptype import PTypeLaw
from ..params import REQUIRED, Param, any_of, integer, number, text, vector
from .kinds import LAWS

if TYPE_CHECKING:
    pass

__all__ = ["register_law"]


def _doc_of(cls: type, name: str) -> str:
    """The numpydoc description of parameter ``name`` in ``cls``'s docstring, if any."""
    doc = inspect.getdoc(cls) or ""
    m = re.search(rf"^{re.escape(name)}\s*:.*\n((?:\s{{4}}.*\n?)+)", doc, re.M)
    return " ".join(line.strip() for line in m.group(1).splitlines()) if m else name


def _infer_check(default: Any) -> Any:
    if isinstance(default, bool):
        from ..params import boolean

        return boolean()
    if isinstance(default, int):
        return integer(-(2**62))
    if isinstance(default, float):
        return number()
    if isinstance(default, str):
        return text()
    if isinstance(default, (list, tuple)):
        return any_of(vector(), lambda x, ctx: list(x))
    return lambda x, ctx: x


_CONTEXT_ARGS = ("cost", "grid", "support", "model", "x0", "bounds")


def register_law(
    name: str,
    cls: type,
    params: dict[str, Param] | None = None,
    *,
    doc: str | None = None,
    replace: bool = False,
) -> None:
    """Make law class ``cls`` available as ``[law] kind = name`` in run configurations.

    Parameters
    ----------
    name : str
        The kind's name in TOML.
    cls : type
        A :class:`philc.laws.Law` subclass. Its constructor takes ``cost, grid`` and keyword
        parameters; ``bounds`` and ``support`` are passed through when it accepts them.
    params : dict of Param, optional
        The TOML keys. When None: the keys the class declares (``config_params``, built by its
        ``from_config``), as the built-in laws do; or, when it declares none, every
        constructor parameter after ``cost, grid``, with the constructor's default (a
        parameter without a default is required) and the documentation of the class
        docstring's numpydoc "Parameters" section.
    doc : str, optional
        One line for ``docs/config.md`` (the first docstring line by default).
    replace : bool
        Override an existing kind of the same name.

    Examples
    --------
    >>> register_law("paper-copy", VariationalSymmetryLaw, doc="The paper's law under another name.")
    >>> law = {"kind": "paper-copy", "gain": 60.0}
    >>> spec = RunSpec.from_dict({"name": "r", "cost": {"tracking": {}}, "law": law})
    >>> spec.law["kind"], spec.law["gain"]
    ('paper-copy', 60.0)
    >>> philc.config.LAWS.unregister("paper-copy")
    """
    if not (isinstance(cls, type) and issubclass(cls, laws.Law)):
        raise InvalidArgumentError(f"`cls` must be a philc.laws.Law subclass; got {cls!r}")
    sig = inspect.signature(cls.__init__)
    accepted = set(sig.parameters)
    first = (inspect.getdoc(cls) or name).splitlines()[0]
    if params is None and cls.config_params:  # the law declares its keys
        params = dict(cls.config_params)
    elif params is None:
        params = {}
        for pname, p in list(sig.parameters.items())[3:]:  # after self, cost, grid
            if pname in _CONTEXT_ARGS or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            default = REQUIRED if p.default is p.empty else p.default
            params[pname] = Param(
                default, _doc_of(cls, pname), _infer_check(default), type(default).__name__
            )
    if "bounds" in accepted and "bounds" not in params:
        params = {**params, "bounds": BOUNDS}
    LAWS.register(
        name,
        params=params,
        build=cls.from_config,  # the law's own, or Law's: each key as its keyword
        doc=doc or first,
        replace=replace,
        tail="support" in accepted,
        model_based="model" in params,
    )


for _law in (
    VariationalSymmetryLaw,
    PTypeLaw,
    ModelGradientLaw,
    NormOptimalLaw,
    LBFGSLaw,
    BarzilaiBorweinLaw,
    ModelCurvatureLaw,
    HuoModelFreeLaw,
):
    assert _law.config_kind is not None
    register_law(_law.config_kind, _law)

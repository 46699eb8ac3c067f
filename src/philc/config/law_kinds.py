"""The law kinds of ``[law] kind``, and :func:`register_law`: a user's law class registered with
its parameters read from its constructor and numpydoc docstring."""

from __future__ import annotations

import inspect
import re
from typing import TYPE_CHECKING, Any, Literal

from .. import laws
from ..errors import InvalidArgumentError
from ..params import (
    REQUIRED,
    Param,
    any_of,
    boolean,
    bounds,
    gain,
    integer,
    number,
    optional,
    text,
    vector,
)

if TYPE_CHECKING:
    from ..laws.base import GainSchedule, Law

from .kinds import LAWS, LawContext

# -- laws ---------------------------------------------------------------------------------
_BOUNDS = Param(
    None,
    "box limits [lower, upper] on the input (numbers or one per channel)",
    optional(bounds()),
    "list",
)


def _gain(default: Any, doc: str = "learning gain K ≥ 0 (a number, or one per channel)") -> Param:
    return Param(default, doc, gain(), "float | list")


_DECAY = Param(
    0.0, "gain schedule K(i) = K / (1 + i)^gain_decay", number(nonnegative=True), "float"
)
_EPS = Param(
    1.0, "probe scale ε > 0 (1 is the paper's probe u + 𝓡Γ_y)", number(positive=True), "float"
)
_MODEL = Param(
    None,
    "the model of a model-based law: a table with the keys of [plant] (and KP, KD), each "
    'the plant\'s own when left out; a JAX plant model, or an MJCF (file = "robot.xml")',
    lambda x, ctx: x,  # validated against the plant registry in philc.config.run
    "table",
)


def _schedule(p: dict) -> GainSchedule:
    return laws.GainSchedule(p["gain"], decay=p.get("gain_decay", 0.0))


def _bounds(p: dict) -> tuple | None:
    return None if p.get("bounds") is None else tuple(p["bounds"])


LAWS.register(
    "variational-symmetry",
    doc="The paper's law (6): gradient measured by a time-reversed probe; laws (9) and (12).",
    params={
        "gain": _gain(120.0),
        "gain_decay": _DECAY,
        "eps": _EPS,
        "repeats": Param(
            1, "average this many nominal and probe trials (against noise)", integer(1), "int"
        ),
        "anneal": Param(
            False,
            "once the cost stalls against the measured noise, decrease the gain as "
            "K / (1 + (i − i0)/5) (Robbins–Monro; docs/noise.md)",
            boolean(),
            "bool",
        ),
        "bounds": _BOUNDS,
    },
    build=lambda p, c: laws.VariationalSymmetryLaw(
        c.cost,
        c.grid,
        _schedule(p),
        p["eps"],
        repeats=p["repeats"],
        bounds=_bounds(p),
        support=c.support,
        anneal=p["anneal"],
    ),
    tail=True,
    model_based=False,
)
_LBFGS_PARAMS = {
    "gain": Param(
        None,
        "K0 > 0: the first step and the fall-back step; measured from each probe when left out",
        optional(number(positive=True)),
        "float",
    ),
    "eps": _EPS,
    "max_rejections": Param(
        3,
        "rejections in a row before the iteration restarts (the accepted input measured again, "
        "the memory cleared, the plain step K0 g)",
        integer(1),
        "int",
    ),
    "noise_tolerance": Param(
        2.0,
        "reject a candidate only when its cost rose by more than this many standard deviations "
        "of what the estimated measurement noise explains; 0 rejects every rise",
        number(nonnegative=True),
        "float",
    ),
    "probe": Param(
        "snr",
        '"snr": ε_k = max(ε, the ε that makes the probe\'s answer 3 × the noise of the '
        'difference of two trials), against noise; "fixed": every probe as large as the first '
        '(ε_k = ε‖Γ_y⁽¹⁾‖/‖Γ_y⁽ᵏ⁾‖); "scaled": ε fixed (as in the paper)',
        text(("snr", "fixed", "scaled")),
        "str",
    ),
    "bounds": _BOUNDS,
}


def _quasi_newton(method: Literal["lbfgs", "bb"]):  # noqa: ANN202 - the builder of the lbfgs and bb kinds
    def build(p: dict, c: LawContext) -> Law:
        return laws.LBFGSLaw(
            c.cost,
            c.grid,
            p["gain"],
            p["eps"],
            memory=p.get("memory", 1),  # BB uses only the last pair
            floor_memory=p.get("floor_memory", 1),
            method=method,
            max_rejections=p["max_rejections"],
            noise_tolerance=p["noise_tolerance"],
            probe=p["probe"],
            bounds=_bounds(p),
            support=c.support,
        )

    return build


LAWS.register(
    "lbfgs",
    doc="L-BFGS steps on measured gradients; a candidate whose cost rises is rejected, the step halved.",
    params={
        **_LBFGS_PARAMS,
        "memory": Param(10, "number of (s, y) pairs kept", integer(1), "int"),
        "floor_memory": Param(
            5,
            "pairs kept once the accepted cost is within 100x of the noise floor (a long memory "
            "overshoots there); >= memory keeps memory throughout",
            integer(1),
            "int",
        ),
    },
    build=_quasi_newton("lbfgs"),
    tail=True,
    model_based=False,
)
LAWS.register(
    "bb",
    doc="Barzilai–Borwein steps on measured gradients, with the same rejection as lbfgs.",
    params=dict(_LBFGS_PARAMS),
    build=_quasi_newton("bb"),
    tail=True,
    model_based=False,
)
LAWS.register(
    "ptype",
    doc="P-type (Arimoto) ILC u ← Q[u − γ(Γ_y + Γ_u)], optional zero-phase Butterworth Q-filter.",
    params={
        "gain": _gain(1.0, "γ ≥ 0 (a number, or one per channel)"),
        "gain_decay": _DECAY,
        "cutoff": Param(
            None,
            "Q-filter cut-off [Hz]; no filter when left out",
            optional(number(positive=True)),
            "float",
        ),
        "order": Param(2, "Butterworth order of the Q-filter", integer(1), "int"),
        "bounds": _BOUNDS,
    },
    build=lambda p, c: laws.PTypeLaw(
        c.cost, c.grid, _schedule(p), p["cutoff"], p["order"], bounds=_bounds(p)
    ),
    tail=False,
    model_based=False,
)
LAWS.register(
    "model-gradient",
    doc="Law (6) with the adjoint computed from a model (JAX VJP); one trial per update.",
    params={"gain": _gain(120.0), "gain_decay": _DECAY, "model": _MODEL, "bounds": _BOUNDS},
    build=lambda p, c: laws.ModelGradientLaw(
        c.cost, c.grid, c.model, _schedule(p), c.x0, bounds=_bounds(p)
    ),
    tail=False,
    model_based=True,
)
LAWS.register(
    "norm-optimal",
    doc="Norm-optimal ILC (Amann–Owens) on the model's linearisation: an exact sparse solve "
    "per update, or CG.",
    params={
        "input_weight": Param(
            1e-4, "r > 0, the weight of the input change", number(positive=True), "float"
        ),
        "solver": Param(
            "direct",
            '"direct" (the exact minimiser, one sparse factorisation) or "cg" (matrix-free '
            "conjugate gradients to rtol or maxiter)",
            text(("direct", "cg")),
            "str",
        ),
        "rtol": Param(
            1e-8,
            'relative tolerance of the CG solve (solver = "cg")',
            number(positive=True),
            "float",
        ),
        "maxiter": Param(
            200, 'CG iterations at most per update (solver = "cg")', integer(1), "int"
        ),
        "model": _MODEL,
        "bounds": _BOUNDS,
    },
    build=lambda p, c: laws.NormOptimalLaw(
        c.cost,
        c.grid,
        c.model,
        p["input_weight"],
        c.x0,
        p["rtol"],
        p["maxiter"],
        solver=p["solver"],
        bounds=_bounds(p),
        support=c.support,
    ),
    tail=True,
    model_based=True,
)
LAWS.register(
    "model-curvature",
    doc="The measured gradient with the model's curvature: Levenberg–Marquardt steps "
    "(G_mᵀPG_m + S + λW)δu = −Wg, λ chosen by the run; a descent direction however wrong the "
    "model, Gauss–Newton when it is right.",
    params={
        "eps": _EPS,
        "damping": Param(
            None,
            "a fixed λ > 0 instead of the Levenberg–Marquardt rule (for studies of the rule)",
            optional(number(positive=True)),
            "float",
        ),
        "max_rejections": _LBFGS_PARAMS["max_rejections"],
        "noise_tolerance": _LBFGS_PARAMS["noise_tolerance"],
        "probe": _LBFGS_PARAMS["probe"],
        "model": _MODEL,
        "bounds": _BOUNDS,
    },
    build=lambda p, c: laws.ModelCurvatureLaw(
        c.cost,
        c.grid,
        c.model,
        c.x0,
        p["eps"],
        damping=p["damping"],
        max_rejections=p["max_rejections"],
        noise_tolerance=p["noise_tolerance"],
        probe=p["probe"],
        bounds=_bounds(p),
        support=c.support,
    ),
    tail=True,
    model_based=True,
)
LAWS.register(
    "huo",
    doc="Huo et al.'s model-free gradient ILC (nominal, mean and probe trials).",
    params={
        "gain": _gain(120.0, "step size β ≥ 0"),
        "gain_decay": _DECAY,
        "alpha": Param(1.0, "perturbation size α > 0", number(positive=True), "float"),
        "bounds": _BOUNDS,
    },
    build=lambda p, c: laws.HuoModelFreeLaw(
        c.cost, c.grid, _schedule(p), p["alpha"], bounds=_bounds(p)
    ),
    tail=False,
    model_based=False,
)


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
        The TOML keys. When None, every constructor parameter after ``cost, grid`` becomes a
        key with the constructor's default (a parameter without a default is required); its
        documentation is taken from the class docstring's numpydoc "Parameters" section.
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
    if params is None:
        params = {}
        for pname, p in list(sig.parameters.items())[3:]:  # after self, cost, grid
            if pname in _CONTEXT_ARGS or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            default = REQUIRED if p.default is p.empty else p.default
            params[pname] = Param(
                default, _doc_of(cls, pname), _infer_check(default), type(default).__name__
            )
    if "bounds" in accepted and "bounds" not in params:
        params = {**params, "bounds": _BOUNDS}
    keys = [k for k in params if k != "bounds"]

    def build(p: dict, c: LawContext) -> Law:
        kwargs = {k: p[k] for k in keys}
        if "bounds" in accepted:
            kwargs["bounds"] = _bounds(p)
        if "support" in accepted:
            kwargs["support"] = c.support
        elif c.support is not None:
            raise InvalidArgumentError(
                f"law {name!r} does not take `support`: it cannot learn with [tail]"
            )
        return cls(c.cost, c.grid, **kwargs)

    first = (inspect.getdoc(cls) or name).splitlines()[0]
    LAWS.register(
        name,
        params=params,
        build=build,
        doc=doc or first,
        replace=replace,
        tail="support" in accepted,
        model_based=False,
    )

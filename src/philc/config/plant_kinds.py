"""The plant models of ``[plant] model``: the paper's arm, a mass-spring-damper chain, a MuJoCo
model (MJCF paths, ``package:`` files), the planar n-link arm; the simulated plant they run in."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import systems
from ..params import REQUIRED, Context, Param, integer, number, optional, text, vector
from ..signals import TimeGrid
from ..systems.arm_parameters import DEFAULT_FRICTION, DEFAULT_KD, DEFAULT_KP, PAPER_B

if TYPE_CHECKING:
    from ..systems import PortHamiltonianSystem, TwoLinkArm

from .kinds import PLANTS

# -- plants -------------------------------------------------------------------------------
# (the packages costs, laws and systems load their classes on first use: validating a run
# description, as a sweep's client does, imports no JAX)
_X0 = Param(
    None, "initial (stationary) state x0 = (q, p); zeros when left out", optional(vector()), "list"
)
_DELAY = Param(
    0.0,
    "input delay d [s]: the actuators apply u(t − d), zero before d (philc.DelayedPlant)",
    number(nonnegative=True),
    "float",
)


def _arm(params: dict, fb: dict) -> TwoLinkArm:
    return systems.TwoLinkArm(
        params["b1"],
        params["b2"],
        params["b3"],
        tuple(params["friction"]),
        tuple(fb["KP"]),
        tuple(fb["KD"]),
    )


def _arm_system(params: dict, fb: dict) -> PortHamiltonianSystem:
    return _arm(params, fb).closed_loop(setpoint=fb.get("setpoint"))


def _check_arm(params: dict) -> None:
    if params["b3"] ** 2 >= params["b1"] * params["b2"]:
        raise ValueError(
            f"M(q) must be positive definite: need b3^2 < b1*b2; got b1={params['b1']}, "
            f"b2={params['b2']}, b3={params['b3']}"
        )


PLANTS.register(
    "two-link-arm",
    doc="The paper's two-link arm on a horizontal plane (Section IV), simulated in JAX.",
    params={
        "b1": Param(
            PAPER_B[0], "inertia parameter b1 of M(q) [kg m²]", number(positive=True), "float"
        ),
        "b2": Param(
            PAPER_B[1], "inertia parameter b2 of M(q) [kg m²]", number(positive=True), "float"
        ),
        "b3": Param(
            PAPER_B[2], "inertia coupling b3 of M(q) [kg m²]; b3² < b1 b2", number(), "float"
        ),
        "friction": Param(
            list(DEFAULT_FRICTION),
            "joint friction d1, d2 [N m s/rad]",
            vector(length=2, nonnegative=True),
            "list",
        ),
        "x0": _X0,
        "input_delay": _DELAY,
    },
    channels=lambda p: 2,
    channel_names=lambda p: ["θ1", "θ2"],
    feedback_defaults=lambda p: {"KP": list(DEFAULT_KP), "KD": list(DEFAULT_KD)},
    system=_arm_system,
    arm=_arm,
    check=_check_arm,
)


def _chain(params: dict, fb: dict) -> PortHamiltonianSystem:
    open_ = systems.mass_spring_damper_chain(
        params["masses"], params["stiffnesses"], params["dampings"]
    )
    return systems.pd_feedback(open_, fb["KP"], fb["KD"], setpoint=fb.get("setpoint"))


def _check_chain(params: dict) -> None:
    n = len(params["masses"])
    for key in ("stiffnesses", "dampings"):
        if len(params[key]) != n:
            raise ValueError(f"`{key}` must have one entry per mass ({n}); got {len(params[key])}")


PLANTS.register(
    "mass-spring-damper",
    doc="A chain of masses: wall -k1- m1 -k2- m2 ..., each mass damped to ground (linear).",
    params={
        "masses": Param([1.0], "the masses [kg]", vector(positive=True), "list"),
        "stiffnesses": Param(
            [1.0], "spring constants k1, k2, ... [N/m]", vector(nonnegative=True), "list"
        ),
        "dampings": Param(
            [0.1], "damping of each mass to ground [N s/m]", vector(nonnegative=True), "list"
        ),
        "x0": _X0,
        "input_delay": _DELAY,
    },
    channels=lambda p: len(p["masses"]),
    channel_names=lambda p: [f"q{i + 1}" for i in range(len(p["masses"]))],
    feedback_defaults=lambda p: {"KP": [0.0] * len(p["masses"]), "KD": [0.0] * len(p["masses"])},
    system=_chain,
    check=_check_chain,
)


def _mujoco_plant(params: dict, fb: dict, grid: TimeGrid, x0: Any, rest: Any):  # noqa: ANN202
    from ..plants.mujoco_plant import MujocoPlant

    return MujocoPlant(
        mjcf_path(params["file"]),
        grid,
        params["actuators"],
        params["joints"],
        fb["KP"],
        fb["KD"],
        substeps=params["substeps"] or None,
        state=params["state"],
        x0=x0,
        setpoint=fb.get("setpoint"),
        gravity_compensation=fb.get("gravity_compensation", False),
        rest_point=rest,
        integrator=None if params["integrator"] == "model" else params["integrator"],
        engine=params.get("engine", "auto"),
    )


def _mujoco_model(plant: Any):  # noqa: ANN202 - a MujocoModel
    from ..plants.mujoco_model import MujocoModel

    return MujocoModel(plant)


def _names(x: Any, ctx: Context) -> list:
    if (
        not isinstance(x, list)
        or not x
        or not all(isinstance(e, (str, int)) and not isinstance(e, bool) for e in x)
    ):
        raise ValueError(f"must be a non-empty list of names or indices; got {x!r}")
    return list(x)


def package_file(x: str) -> Path:
    """``package:<pkg>/<path>``: a file shipped inside an installed Python package."""
    import importlib.util

    name, _, rest = x[len("package:") :].partition("/")
    try:
        found = importlib.util.find_spec(name) if name else None
    except (ImportError, ValueError):
        found = None
    if found is None or not found.submodule_search_locations:
        raise ValueError(f"{x!r}: no installed package {name!r}")
    path = Path(next(iter(found.submodule_search_locations))) / rest
    if not path.is_file():
        raise ValueError(f"{x!r}: no file {rest!r} in package {name!r} ({path})")
    return path


def mjcf_path(source: str) -> Path:
    """The file an MJCF source names: 'paper-arm' (the shipped arm), 'package:<pkg>/<path>'
    (:func:`package_file`) or a path (ValueError when there is no such file)."""
    if source == "paper-arm":
        from ..plants.mjcf import paper_arm_mjcf

        return paper_arm_mjcf()
    if source.startswith("package:"):
        return package_file(source)
    path = Path(source)
    if not path.is_file():
        raise ValueError(f"no such MJCF file: {path}")
    return path


def _mjcf_file(x: Any, ctx: Context) -> str:
    if not isinstance(x, str):
        raise ValueError(f"must be a path or 'paper-arm'; got {x!r}")
    if x == "paper-arm":
        return x
    if x.startswith("package:"):
        package_file(x)
        return x
    path = ctx.resolve(x)
    if not path.is_file():
        raise ValueError(f"no such MJCF file: {path}")
    return str(path.resolve())


def _check_mujoco(params: dict) -> None:
    if len(params["actuators"]) != len(params["joints"]):
        raise ValueError(f"`actuators` must name one actuator per joint ({len(params['joints'])})")


PLANTS.register(
    "mujoco",
    doc="An MJCF model run by MuJoCo; the PD pre-feedback is applied inside the plant.",
    params={
        "file": Param(
            "paper-arm",
            "MJCF path (relative to the TOML file), 'package:<pkg>/<path>' for a file inside an "
            "installed package (e.g. 'package:gymnasium/envs/mujoco/assets/reacher.xml'), or "
            "'paper-arm' for the shipped arm",
            _mjcf_file,
            "str",
        ),
        "actuators": Param(
            ["tau1", "tau2"], "actuator names or indices, one per joint", _names, "list"
        ),
        "joints": Param(
            ["theta1", "theta2"], "joint names or indices (outputs and state)", _names, "list"
        ),
        "substeps": Param(
            0, "physics steps per grid step; 0 keeps the model's timestep", integer(0), "int"
        ),
        "state": Param(
            "qp", "reported state: 'qp' = (q, M(q) q̇), 'qv' = (q, q̇)", text(("qp", "qv")), "str"
        ),
        "integrator": Param(
            "model",
            "MuJoCo's integrator, set in memory: 'model' keeps the file's; 'RK4', 'Euler', "
            "'implicit' or 'implicitfast' (first order, about 3x cheaper per step than RK4, the "
            "PD damping integrated implicitly)",
            text(("model", "RK4", "Euler", "implicit", "implicitfast")),
            "str",
        ),
        "engine": Param(
            "auto",
            "'rollout': the PD as MuJoCo actuators, trials in C (mujoco.rollout); 'python': the PD "
            "in Python at each physics step (coupled gains); 'auto': rollout for diagonal gains",
            text(("auto", "rollout", "python")),
            "str",
        ),
        "x0": _X0,
        "input_delay": _DELAY,
    },
    channels=lambda p: len(p["joints"]),
    channel_names=lambda p: [str(j) for j in p["joints"]],
    feedback_defaults=lambda p: (
        {"KP": list(DEFAULT_KP), "KD": list(DEFAULT_KD)} if p["file"] == "paper-arm" else None
    ),
    system=None,
    plant=_mujoco_plant,
    law_model=lambda params, fb, grid: _mujoco_model(_mujoco_plant(params, fb, grid, None, None)),
    check=_check_mujoco,
    gravity=True,
)


# -- the planar n-link arm ----------------------------------------------------------------
def _limits(x: Any, ctx: Context) -> list[list[float]] | None:
    if x is None:
        return None
    if not isinstance(x, list) or (ctx.n_channels is not None and len(x) != ctx.n_channels):
        raise ValueError(f"must be one [low, high] pair per joint; got {x!r}")
    out = []
    for i, pair in enumerate(x):
        if not isinstance(pair, list) or len(pair) != 2:
            raise ValueError(f"entry {i}: must be [low, high]; got {pair!r}")
        lo, hi = (number()(e, ctx) for e in pair)
        if lo >= hi:
            raise ValueError(f"entry {i}: low {lo} must be below high {hi}")
        out.append([lo, hi])
    return out


def _planar_arm(params: dict):  # noqa: ANN202 - a PlanarArm
    from ..systems.planar_arm import PlanarArm

    return PlanarArm(
        params["lengths"],
        params["masses"],
        params["inertias"],
        params["com"],
        params["friction"],
        params["gravity"],
        params["limits"],
    )


def _planar_system(params: dict, fb: dict) -> PortHamiltonianSystem:
    return _planar_arm(params).closed_loop(
        fb["KP"], fb["KD"], fb.get("setpoint"), fb.get("gravity_compensation", False)
    )


def _check_planar(params: dict) -> None:
    n = len(params["lengths"])
    for key in ("masses", "inertias", "com", "friction", "limits", "names"):
        if params.get(key) is not None and len(params[key]) != n:
            raise ValueError(f"`{key}` must have one entry per link ({n}); got {len(params[key])}")


def _joint_names(x: Any, ctx: Context) -> list[str] | None:
    if x is None:
        return None
    if not isinstance(x, list) or not all(isinstance(e, str) and e for e in x):
        raise ValueError(f"must be a list of non-empty names; got {x!r}")
    if len(set(x)) != len(x):
        raise ValueError(f"must be distinct; got {x!r}")
    return list(x)


PLANTS.register(
    "planar-arm",
    doc="A planar arm of n links (serial chain, relative joint angles), simulated in JAX; "
    "gravity along −y of its plane.",
    params={
        "lengths": Param(REQUIRED, "link lengths [m]", vector(positive=True), "list"),
        "masses": Param(REQUIRED, "link masses [kg]", vector(positive=True), "list"),
        "inertias": Param(
            REQUIRED,
            "inertia of each link about its centre of mass [kg m²]",
            vector(nonnegative=True),
            "list",
        ),
        "com": Param(
            None,
            "distance of each centre of mass from its joint [m]; half the length when left out",
            optional(vector(nonnegative=True)),
            "list",
        ),
        "friction": Param(
            None,
            "viscous joint friction [N m s/rad]; zeros when left out",
            optional(vector(nonnegative=True)),
            "list",
        ),
        "gravity": Param(
            0.0,
            "gravitational acceleration along −y of the arm's plane [m/s²]; 0 for a horizontal arm",
            number(nonnegative=True),
            "float",
        ),
        "limits": Param(
            None,
            "joint ranges [[low, high], ...] [rad], for the joint-limit check (not modelled as forces)",
            _limits,
            "list",
        ),
        "names": Param(
            None,
            "joint names for plots and reports; q1, q2, ... when left out",
            _joint_names,
            "list",
        ),
        "x0": _X0,
        "input_delay": _DELAY,
    },
    channels=lambda p: len(p["lengths"]),
    channel_names=lambda p: p.get("names") or [f"q{i + 1}" for i in range(len(p["lengths"]))],
    feedback_defaults=lambda p: None,
    system=_planar_system,
    limits=lambda p: p["limits"],
    check=_check_planar,
    gravity=True,
)


def simulated_plant(system: Any, grid: TimeGrid, x0: np.ndarray | None, rest: np.ndarray | None):  # noqa: ANN201
    """The default plant of a JAX model: :class:`~philc.SimulatedPlant`."""
    from ..plants.simulated import SimulatedPlant

    return SimulatedPlant(system, grid, x0, rest)

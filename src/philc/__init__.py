"""philc: learning control of port-Hamiltonian systems by variational symmetry.

Importing philc switches JAX to double precision (``jax_enable_x64``), so every array it
computes with is float64. Set it yourself before importing JAX code of your own if you build
Hamiltonians in a separate process.
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from . import errors  # noqa: E402
from .costs import Cost, CostValue, InputEnergy, TimeSymmetry, Tracking, ViaPoints  # noqa: E402
from .laws import GainSchedule, Law, LawState, Outcome, Request, VariationalSymmetryLaw  # noqa: E402
from .plants import CallbackPlant, NoisyPlant, Plant, RestResult, SimulatedPlant, Trial  # noqa: E402
from .schedulers import (  # noqa: E402
    History,
    Repetitive,
    Reset,
    TrialRecord,
    run_frozen,
    run_ilc,
    run_repetitive,
    step,
)
from .signals import TimeGrid, inner, norm, reverse, window  # noqa: E402
from .simulation import Trajectory, simulate, simulate_batch  # noqa: E402
from .symmetry import (  # noqa: E402
    SymmetryDefects,
    experiment_adjoint,
    mechanical_T,
    model_adjoint,
    theorem1_defects,
)
from .systems import (  # noqa: E402
    PortHamiltonianSystem,
    TwoLinkArm,
    linear_port_hamiltonian,
    mass_spring_damper,
    mass_spring_damper_chain,
    pd_feedback,
)

__version__ = "0.1.0"

_LAZY = (
    "spec",
    "store",
    "report",
    "plotting",
    "optimum",
    "optimum_casadi",
    "linearize",
    "tail",
    "experiments",
    "references",
)
_LAZY_NAMES = {"RunSpec": "spec", "register_law": "spec"}


def __getattr__(name: str):  # noqa: ANN202 - PEP 562: heavier submodules load on first use
    import importlib

    if name in _LAZY:
        return importlib.import_module(f"{__name__}.{name}")
    if name in _LAZY_NAMES:
        return getattr(importlib.import_module(f"{__name__}.{_LAZY_NAMES[name]}"), name)
    raise AttributeError(f"module 'philc' has no attribute {name!r}")


__all__ = [
    "errors",
    "Cost",
    "CostValue",
    "Tracking",
    "ViaPoints",
    "TimeSymmetry",
    "InputEnergy",
    "Law",
    "LawState",
    "Outcome",
    "Request",
    "step",
    "Repetitive",
    "Reset",
    "RunSpec",
    "register_law",
    "GainSchedule",
    "VariationalSymmetryLaw",
    "Plant",
    "Trial",
    "RestResult",
    "SimulatedPlant",
    "CallbackPlant",
    "NoisyPlant",
    "History",
    "TrialRecord",
    "run_repetitive",
    "run_ilc",
    "run_frozen",
    "SymmetryDefects",
    "mechanical_T",
    "theorem1_defects",
    "experiment_adjoint",
    "model_adjoint",
    "TimeGrid",
    "inner",
    "norm",
    "reverse",
    "window",
    "Trajectory",
    "simulate",
    "simulate_batch",
    "PortHamiltonianSystem",
    "TwoLinkArm",
    "linear_port_hamiltonian",
    "mass_spring_damper",
    "mass_spring_damper_chain",
    "pd_feedback",
]

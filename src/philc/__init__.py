"""philc: learning control of port-Hamiltonian systems by variational symmetry.

Importing philc switches JAX to double precision (``jax_enable_x64``; before JAX is imported,
through the ``JAX_ENABLE_X64`` environment variable), so every array it computes with is float64.
Set it yourself before importing JAX code of your own if you build Hamiltonians in a separate
process. Submodules and names load on first use, so ``import philc`` itself is fast.

It also sets ``XLA_FLAGS`` to :data:`XLA_FLAGS` (XLA's CPU option that emits a small
``while`` loop, such as one RK4 trial, as a single kernel instead of one kernel per operation:
3x faster trials, identical results to 1e-16) -- but only when ``XLA_FLAGS`` is unset and JAX
has not created its CPU backend yet. ``PHILC_XLA_FLAGS=0`` leaves XLA alone; a user who sets
``XLA_FLAGS`` keeps exactly theirs.
"""

import os as _os
import sys as _sys

from ._lazy import exports as _exports

#: What philc puts in ``XLA_FLAGS`` when it is unset (see the module docstring).
XLA_FLAGS = "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000"


def _backend_started() -> bool:
    if "jax" not in _sys.modules:
        return False
    try:
        from jax._src import xla_bridge

        return bool(xla_bridge.backends_are_initialized())
    except Exception:  # noqa: BLE001 - a JAX without this probe: assume started, change nothing
        return True


if (
    "XLA_FLAGS" not in _os.environ
    and _os.environ.get("PHILC_XLA_FLAGS", "1") != "0"
    and not _backend_started()
):
    _os.environ["XLA_FLAGS"] = XLA_FLAGS

if "jax" in _sys.modules:  # JAX already imported: switch it now
    _sys.modules["jax"].config.update("jax_enable_x64", True)
else:  # JAX reads this when it is first imported (by philc or by you): no import cost here
    _os.environ["JAX_ENABLE_X64"] = "1"

#: Public names and the submodule each comes from (loaded on first use, PEP 562), so that
#: ``import philc`` and ``philc --help`` do not import JAX.
_EXPORTS = {
    "Cost": "costs",
    "CostValue": "costs",
    "InputEnergy": "costs",
    "TimeSymmetry": "costs",
    "Tracking": "costs",
    "ViaPoints": "costs",
    "GainSchedule": "laws",
    "Law": "laws",
    "LawState": "laws",
    "Outcome": "laws",
    "Request": "laws",
    "VariationalSymmetryLaw": "laws",
    "CallbackPlant": "plants",
    "NoisyPlant": "plants",
    "DelayedPlant": "plants",
    "RealtimeDevice": "plants",
    "DeviceError": "plants",
    "MujocoStandIn": "plants",
    "Plant": "plants",
    "RestResult": "plants",
    "SimulatedPlant": "plants",
    "Trial": "plants",
    "History": "schedulers",
    "Repetitive": "schedulers",
    "Reset": "schedulers",
    "TrialRecord": "schedulers",
    "run_frozen": "schedulers",
    "run_ilc": "schedulers",
    "run_repetitive": "schedulers",
    "step": "schedulers",
    "TimeGrid": "signals",
    "inner": "signals",
    "norm": "signals",
    "reverse": "signals",
    "window": "signals",
    "Trajectory": "simulation",
    "simulate": "simulation",
    "simulate_batch": "simulation",
    "trial_backend": "simulation",
    "SymmetryDefects": "symmetry",
    "experiment_adjoint": "symmetry",
    "mechanical_T": "symmetry",
    "model_adjoint": "symmetry",
    "theorem1_defects": "symmetry",
    "PortHamiltonianSystem": "systems",
    "TwoLinkArm": "systems",
    "PlanarArm": "systems",
    "equilibrium": "systems",
    "linear_port_hamiltonian": "systems",
    "mass_spring_damper": "systems",
    "mass_spring_damper_chain": "systems",
    "pd_feedback": "systems",
    "RunSpec": "config",
    "register_law": "config",
    "Safety": "safety",
    "SafePlant": "safety",
    "UnsafeTrialError": "safety",
    "enable_compilation_cache": "compile_cache",
}

__version__ = "0.3.0"

_LAZY: tuple[str, ...] = (
    "config",
    "store",
    "report",
    "plotting",
    "optimum",
    "optimum_casadi",
    "linearize",
    "tail",
    "engine",
    "experiments",
    "references",
    "compile_cache",
    "safety",
)
_LAZY += (
    "errors",
    "costs",
    "laws",
    "plants",
    "schedulers",
    "signals",
    "simulation",
    "symmetry",
    "systems",
)


__getattr__, __dir__ = _exports(
    __name__, {name: f".{module}" for name, module in _EXPORTS.items()}, _LAZY
)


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
    "DelayedPlant",
    "RealtimeDevice",
    "DeviceError",
    "MujocoStandIn",
    "Safety",
    "SafePlant",
    "UnsafeTrialError",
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
    "trial_backend",
    "PortHamiltonianSystem",
    "TwoLinkArm",
    "PlanarArm",
    "equilibrium",
    "linear_port_hamiltonian",
    "mass_spring_damper",
    "mass_spring_damper_chain",
    "pd_feedback",
    "enable_compilation_cache",
]

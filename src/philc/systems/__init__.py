"""Port-Hamiltonian systems: the general class, PD pre-feedback, and built-in plants.

The names load on first use (``philc.systems.arm_parameters`` imports without JAX).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .arm import TwoLinkArm
    from .equilibria import equilibrium
    from .feedback import pd_feedback
    from .linear import linear_port_hamiltonian, mass_spring_damper, mass_spring_damper_chain
    from .planar_arm import PlanarArm
    from .porthamiltonian import STRUCTURE_RTOL, PortHamiltonianSystem

_EXPORTS = {
    "PortHamiltonianSystem": "porthamiltonian",
    "STRUCTURE_RTOL": "porthamiltonian",
    "pd_feedback": "feedback",
    "TwoLinkArm": "arm",
    "PlanarArm": "planar_arm",
    "equilibrium": "equilibria",
    "linear_port_hamiltonian": "linear",
    "mass_spring_damper": "linear",
    "mass_spring_damper_chain": "linear",
}

__all__ = [
    "PortHamiltonianSystem",
    "STRUCTURE_RTOL",
    "pd_feedback",
    "TwoLinkArm",
    "PlanarArm",
    "equilibrium",
    "linear_port_hamiltonian",
    "mass_spring_damper",
    "mass_spring_damper_chain",
]


def __getattr__(name: str):  # noqa: ANN202 - PEP 562
    import importlib

    if name in _EXPORTS:
        value = getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

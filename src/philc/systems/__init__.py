"""Port-Hamiltonian systems: the general class, PD pre-feedback, and built-in plants.

The names load on first use (``philc.systems.arm_parameters`` imports without JAX).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import exports

if TYPE_CHECKING:
    from .arm import TwoLinkArm
    from .equilibria import equilibrium
    from .feedback import pd_feedback
    from .linear import linear_port_hamiltonian, mass_spring_damper, mass_spring_damper_chain
    from .planar_arm import PlanarArm
    from .porthamiltonian import STRUCTURE_RTOL, PortHamiltonianSystem

_EXPORTS = {
    "PortHamiltonianSystem": ".porthamiltonian",
    "STRUCTURE_RTOL": ".porthamiltonian",
    "pd_feedback": ".feedback",
    "TwoLinkArm": ".arm",
    "PlanarArm": ".planar_arm",
    "equilibrium": ".equilibria",
    "linear_port_hamiltonian": ".linear",
    "mass_spring_damper": ".linear",
    "mass_spring_damper_chain": ".linear",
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

__getattr__, __dir__ = exports(__name__, _EXPORTS)

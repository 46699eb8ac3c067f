"""Port-Hamiltonian systems: the general class, PD pre-feedback, and built-in plants."""

from .arm import TwoLinkArm
from .equilibrium import equilibrium
from .feedback import pd_feedback
from .linear import linear_port_hamiltonian, mass_spring_damper, mass_spring_damper_chain
from .planar_arm import PlanarArm
from .porthamiltonian import STRUCTURE_RTOL, PortHamiltonianSystem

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

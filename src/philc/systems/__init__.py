"""Port-Hamiltonian systems: the general class, PD pre-feedback, and built-in plants."""

from .arm import TwoLinkArm
from .feedback import pd_feedback
from .linear import linear_port_hamiltonian, mass_spring_damper, mass_spring_damper_chain
from .porthamiltonian import STRUCTURE_RTOL, PortHamiltonianSystem

__all__ = [
    "PortHamiltonianSystem",
    "STRUCTURE_RTOL",
    "pd_feedback",
    "TwoLinkArm",
    "linear_port_hamiltonian",
    "mass_spring_damper",
    "mass_spring_damper_chain",
]

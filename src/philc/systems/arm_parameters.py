"""The paper arm's numbers (no JAX: what a run description's defaults need)."""

__all__ = ["PAPER_B", "DEFAULT_FRICTION", "DEFAULT_KP", "DEFAULT_KD"]

#: Inertia parameters (b1, b2, b3) printed in the paper.
PAPER_B = (2.292, 0.600, 0.750)
#: Defaults the paper leaves unstated (docs/paper.md): friction D, PD gains KP, KD.
DEFAULT_FRICTION = (0.5, 0.5)
DEFAULT_KP = (20.0, 10.0)
DEFAULT_KD = (12.0, 3.5)

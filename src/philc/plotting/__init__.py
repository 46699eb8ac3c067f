"""Figures from learning runs and stored run directories (matplotlib, no pyplot state)."""

from .animation import animate_arm, arm_points, plot_arm_snapshots
from .figures import (
    plot_against_reference,
    plot_cost,
    plot_delta_t,
    plot_end_state,
    plot_input,
    plot_joint_periods,
    plot_periods,
    plot_reference,
    plot_via_points,
)
from .run import draw_run

__all__ = [
    "animate_arm",
    "arm_points",
    "plot_arm_snapshots",
    "draw_run",
    "plot_against_reference",
    "plot_cost",
    "plot_delta_t",
    "plot_end_state",
    "plot_input",
    "plot_joint_periods",
    "plot_periods",
    "plot_reference",
    "plot_via_points",
]

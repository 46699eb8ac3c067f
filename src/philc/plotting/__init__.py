"""Figures of learning runs and sweeps (matplotlib, no pyplot state, no files: a stored
run's figures are written by :func:`philc.engine.figures.draw_run`).

The functions load on first use (``philc.plotting.sweep`` can be imported for
``figure_stems`` without matplotlib's import cost).
"""

from __future__ import annotations

from .._lazy import exports

_EXPORTS = {
    "animate_arm": ".animation",
    "arm_points": ".animation",
    "plot_arm_snapshots": ".animation",
    "plot_against_reference": ".figures",
    "plot_cost": ".figures",
    "plot_delta_t": ".figures",
    "plot_end_state": ".figures",
    "plot_input": ".figures",
    "plot_joint_periods": ".figures",
    "plot_periods": ".figures",
    "plot_reference": ".figures",
    "plot_via_points": ".figures",
}

__all__ = [
    "animate_arm",
    "arm_points",
    "plot_arm_snapshots",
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

__getattr__, __dir__ = exports(__name__, _EXPORTS)

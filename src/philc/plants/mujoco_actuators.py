"""A MuJoCo model's actuators as philc drives them: their force limits, and servos turned into
plain motors (philc's own PD replaces a position servo's)."""

from __future__ import annotations

import numpy as np

__all__ = ["as_motors", "force_limits"]


def force_limits(mujoco, m, a: int) -> tuple[float, float]:  # noqa: ANN001
    """The actuator force range of actuator ``a`` (±inf where unlimited): its ``forcerange``,
    and for a motor (no bias) its ``ctrlrange`` times its gain. A servo's ``ctrlrange`` is a
    range of targets, not of forces, so it limits nothing here."""
    lo, hi = -np.inf, np.inf
    if m.actuator_ctrllimited[a] and int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE):
        fixed = int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
        gain0 = float(m.actuator_gainprm[a, 0]) if fixed else 1.0
        lo, hi = sorted(gain0 * m.actuator_ctrlrange[a])
    if m.actuator_forcelimited[a]:
        lo = max(lo, float(m.actuator_forcerange[a, 0]))
        hi = min(hi, float(m.actuator_forcerange[a, 1]))
    return float(lo), float(hi)


def as_motors(mujoco, m, acts: list[int]) -> None:  # noqa: ANN001
    """The selected actuators become plain motors in memory (force = ctrl; the plant clips ctrl
    to :func:`force_limits` itself), so a position servo's own PD is replaced by philc's."""
    for a in acts:
        m.actuator_dyntype[a] = mujoco.mjtDyn.mjDYN_NONE
        m.actuator_gaintype[a] = mujoco.mjtGain.mjGAIN_FIXED
        m.actuator_biastype[a] = mujoco.mjtBias.mjBIAS_NONE
        m.actuator_gainprm[a, :] = 0.0
        m.actuator_gainprm[a, 0] = 1.0
        m.actuator_biasprm[a, :] = 0.0
        m.actuator_ctrllimited[a] = 0
        m.actuator_forcelimited[a] = 0

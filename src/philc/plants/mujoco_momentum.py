r"""Generalised momenta of MuJoCo joints from sensors, so a rollout reports them with the states.

For a hinge joint j with world axis :math:`a_j` through the anchor :math:`o_j`, moving the
subtree of its body b, the momentum is the subtree's angular momentum about the joint axis,

.. math:: p_j = \frac{\partial T}{\partial \dot q_j}
          = a_j \cdot \bigl(L_b + (c_b - o_j) \times m_b v_b\bigr) + r_j \dot q_j ,

with :math:`L_b` the subtree's angular momentum about its centre of mass :math:`c_b`,
:math:`m_b v_b` its linear momentum and :math:`r_j` the joint's armature (the rotor inertia
MuJoCo adds to the mass matrix). For a slide joint :math:`p_j = a_j \cdot m_b v_b + r_j \dot q_j`.
This equals :math:`(M(q)\dot q)_j`. MuJoCo provides every term as a sensor (``subtreelinvel``,
``subtreeangmom``, ``subtreecom``, and ``framepos`` / ``framezaxis`` of a site placed on the
joint), so the sensors are added to the model in memory (through ``MjSpec``, never in the
user's file) and :func:`mujoco.rollout.rollout` returns them at every physics step; the
momenta of a whole trial are then one vectorised expression instead of a mass-matrix product
per grid node. The sensors read the state at the start of each physics step.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MomentumSensors", "add_momentum_sensors"]

_PREFIX = "philc_momentum_"
_PER_JOINT = 15  # subtree COM velocity, angular momentum, COM; site position, site z-axis


def _quat_z_to(axis: np.ndarray) -> list[float]:
    """Unit quaternion (w, x, y, z) rotating ẑ onto ``axis``."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    z = np.array([0.0, 0.0, 1.0])
    c = np.cross(z, a)
    s, cos = float(np.linalg.norm(c)), float(z @ a)
    if s < 1e-12:
        return [1.0, 0.0, 0.0, 0.0] if cos > 0 else [0.0, 1.0, 0.0, 0.0]
    half = 0.5 * np.arctan2(s, cos)
    return [float(np.cos(half)), *(np.sin(half) * c / s).tolist()]


def add_momentum_sensors(mujoco, spec, model, joints) -> None:  # noqa: ANN001
    """Add, to ``spec`` (the MjSpec ``model`` was compiled from), the sensors of the momenta of
    ``joints`` (hinge or slide joint ids): a site on each joint and five sensors per joint,
    appended after the model's own sensors. Unnamed bodies get a name."""
    s_type, o_type = mujoco.mjtSensor, mujoco.mjtObj
    bodies = list(spec.bodies)
    for j in joints:
        body = bodies[int(model.jnt_bodyid[j])]
        if not body.name:
            body.name = f"{_PREFIX}body{int(model.jnt_bodyid[j])}"
        site = f"{_PREFIX}joint{j}"
        body.add_site(
            name=site,
            pos=model.jnt_pos[j].tolist(),
            quat=_quat_z_to(model.jnt_axis[j]),
            group=5,
        )
        for kind, obj, name in (
            (s_type.mjSENS_SUBTREELINVEL, o_type.mjOBJ_BODY, body.name),
            (s_type.mjSENS_SUBTREEANGMOM, o_type.mjOBJ_BODY, body.name),
            (s_type.mjSENS_SUBTREECOM, o_type.mjOBJ_BODY, body.name),
            (s_type.mjSENS_FRAMEPOS, o_type.mjOBJ_SITE, site),
            (s_type.mjSENS_FRAMEZAXIS, o_type.mjOBJ_SITE, site),
        ):
            spec.add_sensor(name=f"{site}_{int(kind)}", type=kind, objtype=obj, objname=name)


class MomentumSensors:
    """Decodes the sensors :func:`add_momentum_sensors` added into the joints' momenta."""

    def __init__(self, mujoco, model, joints) -> None:  # noqa: ANN001
        joints = [int(j) for j in joints]
        name = f"{_PREFIX}joint{joints[0]}_{int(mujoco.mjtSensor.mjSENS_SUBTREELINVEL)}"
        first = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
        if first < 0:
            raise ValueError("the model has no momentum sensors")
        self.start = int(model.sensor_adr[first])
        self.stop = self.start + _PER_JOINT * len(joints)
        self.mass = np.array([model.body_subtreemass[model.jnt_bodyid[j]] for j in joints])
        self.armature = np.array([model.dof_armature[model.jnt_dofadr[j]] for j in joints])
        self.hinge = np.array(
            [int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE) for j in joints]
        )

    def momenta(self, sensordata: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """p (K, n) from sensor rows (K, nsensordata) and the joints' velocities (K, n)."""
        blocks = sensordata[:, self.start : self.stop].reshape(sensordata.shape[0], -1, 5, 3)
        vel, ang, com, anchor, axis = (blocks[:, :, i] for i in range(5))
        lin = self.mass[None, :, None] * vel
        about = ang + np.cross(com - anchor, lin)
        p = np.where(self.hinge[None], np.sum(axis * about, -1), np.sum(axis * lin, -1))
        return p + self.armature * qdot

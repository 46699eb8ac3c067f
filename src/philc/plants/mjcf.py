"""MJCF: the shipped model of the paper's arm, the writer of a planar arm's model, loading a
model, finding its elements by name, and whether a constraint can ever act in it."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError

__all__ = [
    "INTEGRATORS",
    "constraint_free",
    "element_ids",
    "load_model",
    "paper_arm_mjcf",
    "planar_arm_mjcf",
]


INTEGRATORS = {
    "RK4": "mjINT_RK4",
    "Euler": "mjINT_EULER",
    "implicit": "mjINT_IMPLICIT",
    "implicitfast": "mjINT_IMPLICITFAST",
}


def paper_arm_mjcf() -> Path:
    """The path of the shipped MJCF of the paper's two-link arm.

    Examples
    --------
    >>> path = paper_arm_mjcf()
    >>> path.name, path.is_file()
    ('two_link_arm.xml', True)
    """
    return Path(str(resources.files("philc.plants").joinpath("assets/two_link_arm.xml")))


def load_model(mujoco, model: object):  # noqa: ANN001, ANN202
    """An MjModel from an MjModel (copied: the plant changes its model in memory, never the
    caller's), an MJCF string or the path of an MJCF file."""
    if isinstance(model, mujoco.MjModel):
        return copy.copy(model)
    text = str(model)
    try:
        if text.lstrip().startswith("<"):
            return mujoco.MjModel.from_xml_string(text)
        path = Path(text)
        if not path.is_file():
            raise InvalidArgumentError(f"`model`: no such MJCF file: {path}")
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:  # MuJoCo's parse errors
        raise InvalidArgumentError(f"`model` does not parse as MJCF: {exc}") from None


def element_ids(mujoco, m, kind, names: Sequence[str | int], what: str) -> list[int]:  # noqa: ANN001
    """The ids of the model's actuators or joints (``what``) given by name or index; an
    unknown name is refused with the names the model has."""
    count = {"actuator": m.nu, "joint": m.njnt}[what]
    known = [mujoco.mj_id2name(m, kind, i) for i in range(count)]
    out = []
    for name in names:
        if isinstance(name, (int, np.integer)) and not isinstance(name, bool):
            if not 0 <= int(name) < count:
                raise InvalidArgumentError(
                    f"`{what}s`: index {name} out of range (the model has {count})"
                )
            out.append(int(name))
            continue
        i = mujoco.mj_name2id(m, kind, str(name))
        if i < 0:
            raise InvalidArgumentError(
                f"`{what}s`: no {what} named {name!r} in the model; it has {known}"
            )
        out.append(i)
    return out


def constraint_free(m) -> bool:  # noqa: ANN001 - an MjModel
    """Whether no constraint can ever be active in ``m``: no contact can be generated (no
    contype bit of any geom meets a conaffinity bit of any geom, no explicit pairs), and there
    are no equality constraints, joint or tendon limits, friction loss or flexes."""
    types = int(np.bitwise_or.reduce(m.geom_contype, initial=0))
    affinities = int(np.bitwise_or.reduce(m.geom_conaffinity, initial=0))
    return (
        types & affinities == 0
        and m.npair == 0
        and m.neq == 0
        and not np.any(m.jnt_limited)
        and not np.any(m.dof_frictionloss)
        and not np.any(m.tendon_limited)
        and not np.any(m.tendon_frictionloss)
        and getattr(m, "nflex", 0) == 0
    )


def planar_arm_mjcf(
    arm: object,
    *,
    timestep: float = 0.0005,
    ctrlrange: float | None = None,
    joint_names: Sequence[str] | None = None,
    integrator: str = "RK4",
) -> str:
    r"""The MJCF of a :class:`~philc.systems.PlanarArm` (the same physics, for MuJoCo).

    The arm moves in the x-y plane (hinges about z), gravity ``-g`` along y, each link's
    mass and inertia given explicitly (``inertiafromgeom`` off), friction as joint damping,
    no contacts; joint limits as ``range`` when the arm has them (MuJoCo enforces them, the
    JAX model does not). Motors ``tau1 … taun`` with gear 1, limited to ``±ctrlrange``
    when given. ``integrator``: MuJoCo's ("RK4", "Euler", "implicit", "implicitfast").

    Returns
    -------
    str
        The XML; load it with ``philc.MujocoPlant(xml, ...)`` or write it to a file.

    Examples
    --------
    >>> arm = philc.PlanarArm((0.5, 0.4, 0.3), (1.0, 0.8, 0.5), (0.02, 0.01, 0.005), gravity=9.81)
    >>> xml = planar_arm_mjcf(arm, timestep=0.001)
    >>> xml.count("<joint "), xml.count("<motor ")
    (3, 3)
    """
    from ..systems.planar_arm import PlanarArm

    if not isinstance(arm, PlanarArm):
        raise InvalidArgumentError(f"`arm` must be a philc.PlanarArm; got {type(arm).__name__}")
    n = arm.n_joints
    names = [f"q{i + 1}" for i in range(n)] if joint_names is None else list(joint_names)
    if len(names) != n:
        raise InvalidArgumentError(f"`joint_names` must have {n} entries; got {len(names)}")
    v.positive("timestep", timestep)
    if integrator not in INTEGRATORS:
        raise InvalidArgumentError(
            f"`integrator` must be one of {list(INTEGRATORS)}; got {integrator!r}"
        )
    lines = [
        f'<mujoco model="philc planar {n}-link arm">',
        '  <compiler angle="radian" inertiafromgeom="false"/>',
        f'  <option timestep="{timestep!r}" integrator="{integrator}" gravity="0 {-arm.gravity!r} 0"/>',
        "  <worldbody>",
    ]
    indent = "    "
    assert arm.friction is not None and arm.com is not None  # set by PlanarArm
    for i in range(n):
        pos = "0 0 0" if i == 0 else f"{arm.lengths[i - 1]!r} 0 0"
        limit = ""
        if arm.limits is not None:
            lo, hi = arm.limits[i]
            limit = f' limited="true" range="{lo!r} {hi!r}"'
        inertia = arm.inertias[i]
        lines += [
            f'{indent}<body name="link{i + 1}" pos="{pos}">',
            f'{indent}  <joint name="{names[i]}" type="hinge" axis="0 0 1" '
            f'damping="{arm.friction[i]!r}"{limit}/>',
            f'{indent}  <inertial pos="{arm.com[i]!r} 0 0" mass="{arm.masses[i]!r}" '
            f'diaginertia="{inertia!r} {inertia!r} {inertia!r}"/>',
            f'{indent}  <geom type="capsule" fromto="0 0 0 {arm.lengths[i]!r} 0 0" size="0.02" '
            f'contype="0" conaffinity="0"/>',
        ]
        indent += "  "
    for _ in range(n):
        indent = indent[:-2]
        lines.append(f"{indent}</body>")
    lines += ["  </worldbody>", "  <actuator>"]
    limit = (
        "" if ctrlrange is None else f' ctrllimited="true" ctrlrange="{-ctrlrange!r} {ctrlrange!r}"'
    )
    for i in range(n):
        lines.append(f'    <motor name="tau{i + 1}" joint="{names[i]}" gear="1"{limit}/>')
    lines += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(lines)

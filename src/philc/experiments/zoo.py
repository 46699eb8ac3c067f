"""A seeded zoo of MJCF arms that nobody tuned philc for: the test of "your robot, first time".

``zoo_arm(seed)`` writes one serial arm as MJCF text, every number drawn from the seed:

* 2–7 hinge joints, the first about z, the others about y or x (gravity acts on some, not
  others); capsule links of length 0.05–1 m and mass 0.05–20 kg (log-uniform, independently:
  a heavy link may hang from a light one);
* joint damping 0–5, dry friction (``frictionloss``) 0 or 0–1, armature 0–0.1;
* gravity on or off; a joint range of ±0.5–3 rad on most joints, none on the others;
* motors (gear 1, a ``ctrlrange``) or position servos (``kp`` for 1–5 Hz on the outboard
  inertia, ``kv`` 0.2–1.5 times critical, a ``forcerange``), with force limits tight (2–3
  times) or loose (20–50 times) what holding the arm out straight against gravity and moving
  it 0.3 rad at 1 Hz take;
* a keyframe ``home`` inside the ranges, or none; timestep 1 or 2 ms.

The estimate of what a joint takes is the chain held straight: the gravity torque of
everything outboard and its inertia about the joint. It only sets the scale of the limits;
``philc init`` reads the model itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ZooArm", "zoo_arm", "zoo"]

G = 9.81


@dataclass(frozen=True)
class ZooArm:
    """One arm of the zoo: its seed, the MJCF text and a line that says what it is."""

    seed: int
    xml: str
    description: str

    @property
    def name(self) -> str:
        return f"zoo-{self.seed}"


def _log_uniform(rng: np.random.Generator, lo: float, hi: float, size: int) -> np.ndarray:
    return np.exp(rng.uniform(np.log(lo), np.log(hi), size))


def zoo_arm(seed: int) -> ZooArm:
    """The arm of ``seed`` (module docstring)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))
    length = _log_uniform(rng, 0.05, 1.0, n)
    mass = _log_uniform(rng, 0.05, 20.0, n)
    axes = ["0 0 1"] + [str(rng.choice(["0 1 0", "1 0 0"])) for _ in range(n - 1)]
    damping = rng.uniform(0.0, 5.0, n)
    friction = np.where(rng.random(n) < 0.5, 0.0, rng.uniform(0.0, 1.0, n))
    armature = rng.uniform(0.0, 0.1, n)
    gravity = bool(rng.random() < 0.5)
    limited = rng.random(n) < 0.7
    half_range = rng.uniform(0.5, 3.0, n)
    servos = bool(rng.random() < 0.5)
    tight = bool(rng.random() < 0.5)
    keyframe = bool(rng.random() < 0.5)
    timestep = float(rng.choice([0.001, 0.002]))
    # what each joint takes with the chain held straight: gravity, and 0.3 rad at 1 Hz
    centre = np.cumsum(length) - 0.5 * length  # each link's centre along the chain
    start = np.concatenate([[0.0], np.cumsum(length)[:-1]])  # each joint's position
    torque, inertia = np.zeros(n), np.zeros(n)
    for j in range(n):
        lever = centre[j:] - start[j]
        torque[j] = G * float(np.sum(mass[j:] * lever)) if gravity else 0.0
        inertia[j] = float(np.sum(mass[j:] * (lever**2 + length[j:] ** 2 / 12))) + armature[j]
    need = torque + inertia * (2 * np.pi) ** 2 * 0.3 + damping * 2 * np.pi * 0.3 + friction
    factor = rng.uniform(2.0, 3.0, n) if tight else rng.uniform(20.0, 50.0, n)
    force = factor * need

    body: list[str] = []
    close: list[str] = []
    for j in range(n):
        pad = "  " * (j + 2)
        pos = "0 0 0.1" if j == 0 else f"{length[j - 1]:.6g} 0 0"
        rng_attr = f' range="{-half_range[j]:.6g} {half_range[j]:.6g}"' if limited[j] else ""
        radius = max(0.01, 0.08 * length[j])
        body += [
            f'{pad}<body name="link{j}" pos="{pos}">',
            f'{pad}  <joint name="j{j}" type="hinge" axis="{axes[j]}"{rng_attr} '
            f'damping="{damping[j]:.6g}" frictionloss="{friction[j]:.6g}" '
            f'armature="{armature[j]:.6g}"/>',
            f'{pad}  <geom type="capsule" fromto="0 0 0 {length[j]:.6g} 0 0" size="{radius:.4g}" '
            f'mass="{mass[j]:.6g}" contype="0" conaffinity="0"/>',
        ]
        close.insert(0, f"{pad}</body>")
    acts = []
    for j in range(n):
        if servos:
            kp = inertia[j] * (2 * np.pi * rng.uniform(1.0, 5.0)) ** 2
            kv = 2 * np.sqrt(kp * inertia[j]) * rng.uniform(0.2, 1.5)
            ctrl = f' ctrlrange="{-half_range[j]:.6g} {half_range[j]:.6g}"' if limited[j] else ""
            acts.append(
                f'    <position name="a{j}" joint="j{j}" kp="{kp:.6g}" kv="{kv:.6g}"{ctrl} '
                f'forcerange="{-force[j]:.6g} {force[j]:.6g}"/>'
            )
        else:
            acts.append(
                f'    <motor name="a{j}" joint="j{j}" gear="1" '
                f'ctrlrange="{-force[j]:.6g} {force[j]:.6g}"/>'
            )
    key = ""
    if keyframe:
        home = np.where(limited, rng.uniform(-0.3, 0.3, n) * half_range, rng.uniform(-0.5, 0.5, n))
        key = (
            '  <keyframe><key name="home" qpos="' + " ".join(f"{q:.6g}" for q in home) + '"/>'
            "</keyframe>\n"
        )
    grav = "0 0 -9.81" if gravity else "0 0 0"
    xml = (
        f'<mujoco model="zoo-{seed}">\n'
        '  <compiler angle="radian"/>\n'
        f'  <option timestep="{timestep:g}" gravity="{grav}" integrator="implicitfast"/>\n'
        "  <worldbody>\n" + "\n".join(body + close) + "\n  </worldbody>\n"
        "  <actuator>\n" + "\n".join(acts) + "\n  </actuator>\n" + key + "</mujoco>\n"
    )
    description = (
        f"{n} joints, masses {mass.min():.2g}-{mass.max():.2g} kg, lengths "
        f"{length.min():.2g}-{length.max():.2g} m, damping ≤ {damping.max():.2g}, friction ≤ "
        f"{friction.max():.2g}, {'gravity' if gravity else 'no gravity'}, "
        f"{'servos' if servos else 'motors'} with {'tight' if tight else 'loose'} limits, "
        f"{int(limited.sum())} ranges, {'keyframe' if keyframe else 'no keyframe'}, "
        f"dt {timestep * 1e3:g} ms"
    )
    return ZooArm(seed, xml, description)


def zoo(n: int, seed: int) -> list[ZooArm]:
    """``n`` arms whose seeds are drawn from ``seed``."""
    seeds = np.random.default_rng(seed).integers(0, 2**31 - 1, n)
    return [zoo_arm(int(s)) for s in seeds]

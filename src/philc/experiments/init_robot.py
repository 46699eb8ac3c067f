r"""``philc init MODEL``: a first run configuration for a robot from its MJCF, every number explained.

What is read from the model, and the rules for what is not there:

* **Channels**: every hinge or slide joint driven by a joint actuator (one actuator per joint,
  the first if several); tendon, site and other actuators, and free or ball joints, are
  skipped and listed. ``joints`` picks a subset by name.
* **Setpoint** q_r: the keyframe ``home`` when the model has one, else 0 where 0 lies inside
  the joint's range with 10 % of its width to spare, else the middle of the range.
* **KP, KD**: from the model's own position servo on the joint (MuJoCo's ``position``
  actuator: force = kp·ctrl − kp·l − kv·l̇ on the actuator length l = gear·q, so
  KP = kp·gear², KD = kv·gear²), else by the rule :math:`K_P = M_{ii}\,\omega^2`,
  :math:`K_D = 2\zeta\omega M_{ii} - d_i` (≥ 0) with the joint's diagonal inertia
  :math:`M_{ii}` (armature included) at the setpoint and its damping :math:`d_i`:
  ω = :data:`BANDWIDTH` (1 Hz), ζ = :data:`DAMPING_RATIO` (0.7); a KP below 1/:data:`SPREAD`
  (1/10) of the largest is raised to it, with :math:`K_D = 2\zeta\sqrt{K_P M_{ii}} - d_i`: a
  light wrist would otherwise answer an input a thousand times more than the shoulder, and the
  measured gradient would be that badly scaled. Where the joint's damping alone overdamps it
  (K_D = 0), K_P puts its slow pole at the rule's rate (:func:`rule_gains`).
* **The check**: the file is run on the model before it is written
  (:func:`philc.experiments.init_file.prove`, :mod:`philc.experiments.init_check`): the
  reference's force within half of each actuator's range (else a smaller waypoint), the
  first periods' waits within a quarter of ``max_wait``.
* **Gravity**: ``gravity_compensation = true`` when the model has gravity.
* **Grid**: L = 3 s, dt = the multiple of the model's timestep nearest 2 ms, with substeps
  so that the closed loop (PD, no input) released from 5 % of each range decays without
  blowing up in the model's own integrator (the substeps are doubled until it does, at most
  16; :func:`stable_substeps`).
* **Reference**: waypoints relative to the rest point, 0 → a → 0 at t = 0, L/2, L, with
  ``a`` :data:`REACH` (10 %) of each joint's range (0.3 rad or m where unlimited, at most 0.5),
  alternating in sign from joint to joint where the range leaves 10 % of its width clear
  beyond the waypoint (the envelope's 5 % and the preflight's 5 %), else towards the other
  side, else shortened to fit.
* **Probe**: where a joint has dry friction (``frictionloss`` f > 0), ``[law] probe_min`` =
  3 f per joint, so that every probe crosses the stiction band
  (:class:`philc.laws.LBFGSLaw`'s module docstring).
* **Law** ``lbfgs`` (no gain to tune) with ``scaling = "channels"`` (each joint's step by its
  own measured curvature: joints of one robot differ in stiffness by orders of magnitude), the
  observation tail (T = 2 s), ``b = 0.002``,
  150 periods, and ``[safety]`` with the envelope of the joint ranges less 5 %.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InvalidArgumentError, MissingDependencyError

__all__ = [
    "RobotInit",
    "inspect_model",
    "rule_gains",
    "wait_ball",
    "stable_substeps",
    "BANDWIDTH",
    "DAMPING_RATIO",
    "REACH",
    "PROBE_FRICTION",
]

#: Closed-loop natural frequency of the rule for KP/KD [rad/s] (1 Hz).
BANDWIDTH = 2.0 * np.pi
#: Damping ratio of the rule for KD.
DAMPING_RATIO = 0.7
#: The rule's KP stay within this factor of the largest (KD follows for the damping ratio).
SPREAD = 10.0
#: Waypoint amplitude as a fraction of each joint's range.
REACH = 0.10
L_DEFAULT, DT_DEFAULT = 3.0, 2e-3
#: The wait's ball where dry friction does not set it.
BALL = 0.002
#: ``[law] probe_min`` is this many times each joint's dry friction (as the probe's noise rule:
#: the stiction band's share of the probe's secant at most a third).
PROBE_FRICTION = 3.0


@dataclass
class RobotInit:
    """What ``philc init`` found in a model and the numbers it chose, each with its origin."""

    source: str
    file: str
    joints: list[str]
    actuators: list[str]
    ranges: np.ndarray
    force_limits: np.ndarray
    setpoint: np.ndarray
    setpoint_from: str
    KP: np.ndarray
    KD: np.ndarray
    gains_from: list[str]
    gravity: bool
    dt: float
    substeps: int
    amplitude: np.ndarray
    skipped: list[str] = field(default_factory=list)
    #: M_ii at the setpoint and the joint's damping d_i (the rule's inputs)
    inertia: np.ndarray = field(default_factory=lambda: np.zeros(0))
    damping: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: each joint's dry friction (MuJoCo's frictionloss)
    friction: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: ``probe_min`` as a multiple of each joint's dry friction (the check may lower it)
    probe_friction: float = PROBE_FRICTION
    #: The wait's ball b, and why
    ball: float = BALL
    ball_from: str = "the default"
    #: What the check of the file changed, one line each (written into the file)
    changes: list[str] = field(default_factory=list)


def _mujoco():  # noqa: ANN202
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover
        raise MissingDependencyError(
            "philc init needs MuJoCo: pip install 'philc[mujoco]'"
        ) from exc
    return mujoco


def _resolve(model: str) -> tuple[str, Path]:
    """(what the TOML names, the file): a path is made absolute; 'paper-arm' and
    'package:...' stay as written."""
    from ..config.plant_kinds import mjcf_path

    try:
        path = mjcf_path(model)
    except ValueError as exc:
        raise InvalidArgumentError(f"`MODEL`: {exc}") from None
    named = model == "paper-arm" or model.startswith("package:")
    return (model if named else str(path.resolve())), path


def _servo(mj, m, a: int) -> tuple[float, float] | None:  # noqa: ANN001
    """(kp, kv) of a position servo (fixed gain kp, affine bias [0, −kp, −kv]), else None."""
    fixed, affine = int(mj.mjtGain.mjGAIN_FIXED), int(mj.mjtBias.mjBIAS_AFFINE)
    if int(m.actuator_gaintype[a]) != fixed or int(m.actuator_biastype[a]) != affine:
        return None
    kp = float(m.actuator_gainprm[a, 0])
    b0, b1, b2 = (float(v) for v in m.actuator_biasprm[a, :3])
    if kp <= 0 or abs(b0) > 1e-12 or abs(b1 + kp) > 1e-9 * kp:
        return None
    return kp, -b2


def inspect_model(model: str, joints: list[str] | None = None) -> RobotInit:
    """Read a model and choose every number of its first run (module docstring)."""
    mj = _mujoco()
    source, path = _resolve(model)
    try:
        m = mj.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise InvalidArgumentError(f"`MODEL` does not compile as MJCF: {exc}") from None
    name = lambda kind, i: mj.mj_id2name(m, kind, i) or i  # noqa: E731 - a name, else the index
    J, A = mj.mjtObj.mjOBJ_JOINT, mj.mjtObj.mjOBJ_ACTUATOR
    hinge_slide = (int(mj.mjtJoint.mjJNT_HINGE), int(mj.mjtJoint.mjJNT_SLIDE))
    found: dict[int, int] = {}
    skipped = []
    for a in range(m.nu):
        trn, target = int(m.actuator_trntype[a]), int(m.actuator_trnid[a, 0])
        if trn != int(mj.mjtTrn.mjTRN_JOINT):
            kind = {int(mj.mjtTrn.mjTRN_TENDON): "tendon", int(mj.mjtTrn.mjTRN_SITE): "site"}
            skipped.append(f"actuator {name(A, a)!r} ({kind.get(trn, 'non-joint')} transmission)")
        elif int(m.jnt_type[target]) not in hinge_slide:
            skipped.append(
                f"actuator {name(A, a)!r} (drives joint {name(J, target)!r}, not a hinge or slide)"
            )
        elif target in found:
            skipped.append(f"actuator {name(A, a)!r} (joint {name(J, target)!r} already driven)")
        else:
            found[target] = a
    if not found:
        raise InvalidArgumentError(
            f"`MODEL` {source}: no hinge or slide joint is driven by a joint actuator"
            + (f" (skipped: {'; '.join(skipped)})" if skipped else "")
        )
    order = sorted(found)
    if joints:
        known = {name(J, j): j for j in order}
        missing = [j for j in joints if j not in known]
        if missing:
            raise InvalidArgumentError(
                f"`--joints`: {missing} are not actuated joints of the model; it has {list(known)}"
            )
        order = [known[j] for j in joints]
    acts = [found[j] for j in order]
    n = len(order)
    ranges = np.array([m.jnt_range[j] if m.jnt_limited[j] else [-np.inf, np.inf] for j in order])
    gear = np.array([m.actuator_gear[a, 0] for a in acts])
    force = np.full((n, 2), [-np.inf, np.inf])
    for i, a in enumerate(acts):
        if m.actuator_forcelimited[a]:
            force[i] = m.actuator_forcerange[a]
        elif m.actuator_ctrllimited[a] and _servo(mj, m, a) is None:
            force[i] = gear[i] * m.actuator_ctrlrange[a]
    # setpoint
    home = next((k for k in range(m.nkey) if m.key(k).name == "home"), None)
    with np.errstate(invalid="ignore"):
        width = ranges[:, 1] - ranges[:, 0]
    finite = np.isfinite(width)
    lo_f, hi_f = np.where(finite, ranges[:, 0], -1.0), np.where(finite, ranges[:, 1], 1.0)
    if home is not None:
        setpoint = np.array([m.key_qpos[home, m.jnt_qposadr[j]] for j in order])
        setpoint_from = "keyframe 'home'"
    else:
        w = hi_f - lo_f
        inside = (lo_f + 0.1 * w < 0) & (0 < hi_f - 0.1 * w)
        setpoint = np.where(~finite | inside, 0.0, 0.5 * (lo_f + hi_f))
        setpoint_from = "0 inside each range, else its middle (no keyframe 'home')"
    # gains
    d = mj.MjData(m)
    d.qpos[:] = m.qpos0
    for i, j in enumerate(order):
        d.qpos[m.jnt_qposadr[j]] = setpoint[i]
    mj.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    if hasattr(d, "qM"):  # MuJoCo < 4: mj_fullM(m, dst, qM)
        mj.mj_fullM(m, M, d.qM)
    else:
        mj.mj_fullM(m, d, M)
    KP, KD, gains_from = np.zeros(n), np.zeros(n), []
    for i, (j, a) in enumerate(zip(order, acts, strict=True)):
        servo = _servo(mj, m, a)
        dof = m.jnt_dofadr[j]
        mii = float(M[dof, dof])
        if servo is not None:
            KP[i], KD[i] = servo[0] * gear[i] ** 2, servo[1] * gear[i] ** 2
            gains_from.append(f"position servo kp = {servo[0]:g}, kv = {servo[1]:g}")
            if KD[i] <= 0:
                KD[i] = max(2 * DAMPING_RATIO * np.sqrt(KP[i] * mii) - m.dof_damping[dof], 0.0)
                gains_from[-1] += f"; KD = 2ζ√(KP·M_ii) − d (the servo has no kv), M_ii = {mii:.4g}"
        else:
            KP[i], KD[i], why = rule_gains(mii, float(m.dof_damping[dof]))
            gains_from.append(
                f"rule ω = 2π·1 Hz, ζ = 0.7: M_ii = {mii:.4g} at the setpoint, damping "
                f"{m.dof_damping[dof]:g}{why}"
            )
    rule = np.array([g.startswith("rule") for g in gains_from])
    if rule.any():  # keep the rule's gains within SPREAD of each other (module docstring)
        floor = KP[rule].max() / SPREAD
        for i in np.flatnonzero(rule & (KP < floor)).tolist():
            dof = int(m.jnt_dofadr[order[i]])
            KP[i], KD[i], why = rule_gains(float(M[dof, dof]), float(m.dof_damping[dof]), floor)
            gains_from[i] += (
                f"; KP raised to 1/{SPREAD:g} of the largest, KD = 2ζ√(KP·M_ii) − d{why}"
            )
    gravity = bool(np.linalg.norm(m.opt.gravity) > 0)
    # reference amplitude: 10 % of the range towards the roomier side
    room_up = ranges[:, 1] - setpoint
    room_down = setpoint - ranges[:, 0]
    size = np.where(finite, REACH * (hi_f - lo_f), 0.3)
    size = np.minimum(size, 0.5)
    # clear of the envelope (5 %) and of the preflight's warning band (5 %): 10 % of the width
    clear = np.where(finite, 0.1 * (hi_f - lo_f), 0.0)
    up_ok, down_ok = room_up >= size + clear, room_down >= size + clear
    prefer_up = np.arange(n) % 2 == 0
    sign = np.where(
        prefer_up, np.where(up_ok | ~down_ok, 1.0, -1.0), np.where(down_ok | ~up_ok, -1.0, 1.0)
    )
    room = np.where(sign > 0, room_up, room_down) - clear
    size = np.where(up_ok | down_ok, size, np.maximum(np.minimum(size, room), 0.0))
    amplitude = sign * size
    h = float(m.opt.timestep)
    base = max(1, round(DT_DEFAULT / h))  # the model's steps per grid step
    dt = h * base
    init = RobotInit(
        source,
        str(path),
        [name(J, j) for j in order],
        [name(A, a) for a in acts],
        ranges,
        force,
        setpoint,
        setpoint_from,
        KP,
        KD,
        gains_from,
        gravity,
        dt,
        base,
        amplitude,
        skipped,
        np.array([float(M[m.jnt_dofadr[j], m.jnt_dofadr[j]]) for j in order]),
        np.array([float(m.dof_damping[m.jnt_dofadr[j]]) for j in order]),
        np.array([float(m.dof_frictionloss[m.jnt_dofadr[j]]) for j in order]),
    )
    init.substeps = stable_substeps(init)
    return init


def wait_ball(init: RobotInit) -> tuple[float, str]:
    r"""The ball b of the wait for a file whose waits do not settle: twice the dead band of dry
    friction, when that is larger than :data:`BALL` (else :data:`BALL`).

    A PD loop with dry friction :math:`f_i` stops wherever the spring is weaker than the
    friction, :math:`|q_i - q_{r,i}| \le f_i / K_{P,i}`: every point of that band is a rest
    state of the arm, and a wait aimed at a ball that does not contain it ends only by chance
    (or at ``max_wait``). So :math:`b \ge 2 \|f / K_P\|_2`, the band with a margin of 2. It is
    applied only when the check's waits fail (:func:`prove`): a larger ball is a larger spread
    of start states, which limits what learning reaches, and arms whose waits end at
    :data:`BALL` keep it.
    """
    band = float(np.linalg.norm(init.friction / np.maximum(init.KP, 1e-300)))
    if 2 * band <= BALL:
        return BALL, "the default"
    return 2 * band, (
        f"twice the band where dry friction holds the PD loop, ‖f/KP‖ = {band:.3g} (a wait to a "
        f"smaller ball ends only by chance)"
    )


def rule_gains(
    mii: float, damping: float, kp_floor: float = 0.0, omega: float = BANDWIDTH
) -> tuple[float, float, str]:
    r"""KP, KD of one joint by the rule, and a note when its own damping set them.

    The closed loop of a joint, :math:`M_{ii}\ddot q + (d + K_D)\dot q + K_P q = 0`, should
    settle with the rate :math:`r = \zeta\omega` of the rule's second-order loop (time constant
    1/r = 0.23 s): :math:`K_P = \max(M_{ii}\omega^2, K_{P,\min})`,
    :math:`K_D = \max(2\zeta\sqrt{K_P M_{ii}} - d, 0)`. Where the joint's own damping d alone
    exceeds what that needs (K_D = 0) the loop is overdamped and its slow pole
    :math:`(-c + \sqrt{c^2 - 4 M_{ii} K_P}) / 2M_{ii}`, c = d, tends to :math:`-K_P/d`: a light
    joint with heavy damping would then relax for seconds (d/K_P), and every wait with it.
    There K_P is raised to put the slow pole at -r exactly: :math:`K_P = d\,r - M_{ii} r^2`.
    """
    r = DAMPING_RATIO * omega
    kp = max(mii * omega**2, kp_floor)
    kd = max(2 * DAMPING_RATIO * np.sqrt(kp * mii) - damping, 0.0)
    if kd > 0 or mii <= 0:
        return kp, kd, ""
    c = damping
    disc = c * c - 4 * mii * kp
    slow = c / (2 * mii) if disc <= 0 else (c - np.sqrt(disc)) / (2 * mii)
    if slow >= r:
        return kp, kd, ""
    kp = damping * r - mii * r * r
    return (
        kp,
        0.0,
        (
            f"; the joint's own damping dominates (KD = 0): KP = d·r − M_ii·r² with r = ζω puts "
            f"its slow pole at −r (it was {slow:.3g}/s, a {1 / slow:.3g} s time constant)"
        ),
    )


def stable_substeps(init: RobotInit, most: int = 16) -> int:
    """The fewest physics substeps per grid step (from the model's own) at which the closed
    loop, released from 5 % of each range off the setpoint with no input, stays finite and
    ends 2 s later closer to rest than it started."""
    from ..plants.mujoco_plant import MujocoPlant
    from ..signals import TimeGrid

    s = init.substeps
    while True:
        plant = MujocoPlant(
            init.file,
            TimeGrid(L=2.0, dt=init.dt),
            init.actuators,
            init.joints,
            np.diag(init.KP),
            np.diag(init.KD),
            substeps=s,
            setpoint=init.setpoint,
            gravity_compensation=init.gravity,
            state="qv",
        )
        with np.errstate(invalid="ignore"):
            width = init.ranges[:, 1] - init.ranges[:, 0]
        width = np.where(np.isfinite(width), width, 1.0)
        x0 = plant.rest_point.copy()
        n = len(init.joints)
        x0[:n] += 0.05 * width * np.where(init.amplitude >= 0, 1.0, -1.0)
        plant.reset(x0)
        try:
            trial = plant.run(np.zeros((plant.grid.n_nodes, n)))
            assert trial.x is not None  # a MuJoCo trial measures its state
            start = np.linalg.norm(x0 - plant.rest_point)
            end = np.linalg.norm(trial.x[-1] - plant.rest_point)
            ok = bool(np.all(np.isfinite(trial.x)) and end < start)
        except Exception:  # noqa: BLE001 - a blown-up simulation is the answer "no"
            ok = False
        if ok or s >= most * init.substeps:
            return s
        s *= 2

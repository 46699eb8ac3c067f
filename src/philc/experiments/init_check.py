r"""What ``philc init`` proves of the file it writes, and ``philc init --check FILE`` of an edited
one: built by the builder ``philc run`` uses, on the model itself.

Two checks, each with its reason:

* **The actuators can follow the reference.** Along the reference :math:`q_d(t)` the actuators
  must deliver the inverse dynamics :math:`\tau_{inv}(q_d, \dot q_d, \ddot q_d)` (MuJoCo's
  ``mj_inverse`` on the plant's own model, gravity compensation and passive forces included):
  once learning has converged the actuator force :math:`\bar u - K_P (q - q_r) - K_D \dot q` is
  exactly that. Its peak must lie within :data:`FORCE_SHARE` (half) of each actuator's range,
  leaving the other half to the transients of learning. The learned input itself,
  :math:`\bar u_d = \tau_{inv} + K_P (q_d - q_r) + K_D \dot q_d`, also carries what the PD
  loop's spring and damper take; the actuator sees that part while the joint lags behind the
  input, so its peak over the force range is measured and reported (``spring_share``), not
  refused: arms whose spring at the waypoint takes 2.5 times the range learn well.
* **The first periods run.** The first three periods of the run (the nominal trial of the
  zero input, the law's first probe, its first candidate), each with its wait: every wait must
  reach the ball within :data:`WAIT_SHARE` of ``max_wait`` (a wait that needs most of
  ``max_wait`` on the first periods will exceed it on a later one), and neither the first trial
  nor the probe may leave the safety envelope (an unsafe candidate is a failed step the law
  recovers from: it steps back and halves its trust region).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidArgumentError

__all__ = ["FORCE_SHARE", "WAIT_SHARE", "InitCheck", "reference_input", "check_spec"]

#: The reference's peak input may use this share of each actuator's force range.
FORCE_SHARE = 0.5
#: Every wait of the first periods must end within this share of ``max_wait``.
WAIT_SHARE = 0.25
#: Periods run by the check: the zero input's trial, the first probe, the first candidate.
CHECK_PERIODS = 3


@dataclass
class InitCheck:
    """What the check measured, per joint and per period, and what failed (``problems``)."""

    joints: list[str]
    peak_force: np.ndarray  #: max_t |τ_inv| along the reference, per joint (N·m or N)
    force_range: np.ndarray  #: the actuator's largest force per joint (inf: unlimited)
    peak_input: np.ndarray  #: max_t |ū_d| per joint: τ_inv and the PD's spring and damper
    waits: list[float] = field(default_factory=list)  #: Δt of each period checked [s]
    reached: list[bool] = field(default_factory=list)
    max_wait: float = np.inf
    unsafe: int = 0
    saturated: int = 0
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def over(self) -> np.ndarray:
        """Per joint: the reference's peak force over the share of the range it may use."""
        return self.peak_force / (FORCE_SHARE * self.force_range)

    @property
    def spring_share(self) -> np.ndarray:
        """Per joint: the learned input's peak along the reference over the force range."""
        return self.peak_input / self.force_range

    def summary(self) -> str:
        """One line of what was checked."""
        force = float(np.max(self.peak_force / self.force_range))
        spring = float(np.max(self.spring_share))
        waits = ", ".join(f"{w:.2f}" for w in self.waits)
        return (
            f"checked on the model: following the reference takes at most {force:.0%} of an "
            f"actuator's force range (the learned input, the PD's spring included, "
            f"{spring:.2g}x); the first {len(self.waits)} waits took {waits} s of "
            f"max_wait = {self.max_wait:g} s"
        )


def _mujoco_plant(plant):  # noqa: ANN001, ANN202 - unwrap safety, noise, delay, confirmation
    from ..plants.mujoco_plant import MujocoPlant

    while not isinstance(plant, MujocoPlant):
        inner = getattr(plant, "plant", None)
        if inner is None:
            raise InvalidArgumentError(
                '`philc init --check` needs a MuJoCo plant ([plant] model = "mujoco"); '
                f"this file's plant is a {type(plant).__name__}"
            )
        plant = inner
    return plant


def reference_input(setup, plant=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:  # noqa: ANN001
    """(τ_inv and ū_d over the grid, each of shape (N + 1, n); the force range per joint; the
    joints' names) for a run's Setup (module docstring); the run's tracking reference.
    ``plant``: the Setup's MuJoCo plant, when the caller has built it already."""
    terms = {t.name: t for t in setup.cost.terms}
    if "tracking" not in terms:
        raise InvalidArgumentError("the check needs a [cost.tracking] reference")
    plant = plant if plant is not None else _mujoco_plant(setup.plant())
    mj, m = plant._mj, plant.model
    grid = setup.grid
    q = np.asarray(terms["tracking"].reference, dtype=float)
    qd = np.gradient(q, grid.dt, axis=0, edge_order=2)
    qdd = np.gradient(qd, grid.dt, axis=0, edge_order=2)
    d = mj.MjData(m)
    tau = np.empty_like(q)
    for k in range(q.shape[0]):
        d.qpos[:] = m.qpos0
        d.qvel[:] = 0.0
        d.qacc[:] = 0.0
        d.qpos[plant._qadr] = q[k]
        d.qvel[plant._dadr] = qd[k]
        d.qacc[plant._dadr] = qdd[k]
        mj.mj_inverse(m, d)
        tau[k] = d.qfrc_inverse[plant._dadr]
    kp, kd = np.diag(plant.KP), np.diag(plant.KD)
    ubar = tau + kp * (q - plant.setpoint) + kd * qd
    limits = np.abs(np.column_stack([plant._lo, plant._hi])).max(axis=1) * np.abs(plant._gear)
    names = [mj.mj_id2name(m, mj.mjtObj.mjOBJ_JOINT, j) or str(j) for j in plant._jnt]
    return tau, ubar, limits, names


def check_spec(spec) -> InitCheck:  # noqa: ANN001 - a RunSpec
    """Both checks of the module docstring on ``spec`` (a MuJoCo plant with a tracking term)."""
    from ..config import build
    from ..engine.runner import run_spec

    setup = build(spec)
    plant = _mujoco_plant(setup.plant())
    tau, ubar, limits, names = reference_input(setup, plant)
    peak = np.max(np.abs(tau), axis=0)
    check = InitCheck(names, peak, limits, np.max(np.abs(ubar), axis=0))
    for j, p, f in zip(names, peak, limits, strict=True):
        if p > FORCE_SHARE * f:
            check.problems.append(
                f"joint {j!r}: following the reference takes {p:.4g} of force at its peak, "
                f"more than {FORCE_SHARE:.0%} of the actuator's ±{f:.4g}"
            )
    if check.problems:  # no trial before the reference fits
        return check
    check.max_wait = float(getattr(setup.schedule(), "max_wait", np.inf))
    # every wait must reach b itself: the check does not widen the ball (b_stalled)
    trial_spec = spec.with_({"scheduler.periods": CHECK_PERIODS})
    if trial_spec.scheduler.get("b_stalled") is not None:
        trial_spec = trial_spec.with_({"scheduler.b_stalled": None})
    history = run_spec(trial_spec, progress=False)
    check.waits = [float(r.delta_t) for r in history.records]
    check.reached = [bool(r.reached) for r in history.records]
    check.unsafe = sum(r.kind == "unsafe" for r in history.records)
    check.saturated = history.saturated_samples
    for r in history.records:
        if not r.reached or r.delta_t > WAIT_SHARE * check.max_wait:
            slowest = _slowest_joint(setup, plant, r)
            check.problems.append(
                f"the wait after period {r.index} ({r.kind}) took {r.delta_t:.3g} s of "
                f"max_wait = {check.max_wait:g} s"
                + ("" if r.reached else " and did not reach the ball")
                + slowest
            )
        if r.kind == "unsafe" and r.index < CHECK_PERIODS:  # (a candidate's is the law's)
            check.problems.append(f"period {r.index} left the safety envelope: {r.unsafe}")
    return check


def _slowest_joint(setup, plant, record) -> str:  # noqa: ANN001
    """Which joint was farthest from rest when the wait ended, for the message."""
    x = record.x_after
    if x is None:
        return ""
    rest = setup.rest_point
    n = setup.n_channels
    off = np.abs(np.asarray(x)[:n] - rest[:n])
    i = int(np.argmax(off))
    name = plant._mj.mj_id2name(plant.model, plant._mj.mjtObj.mjOBJ_JOINT, plant._jnt[i])
    return (
        f"; joint {name or i!r} ended {off[i]:.3g} from its rest point (KP = "
        f"{plant.KP[i, i]:.4g}, KD = {plant.KD[i, i]:.4g})"
    )

r"""A MuJoCo model as a :class:`~philc.plants.Plant`: learning on a simulator philc did not write.

Inside every physics step the plant applies the PD pre-feedback from the measured joint
angles and velocities, plus the learning input (linearly interpolated between grid nodes and
sampled at the middle of the physics step):

.. math:: \tau = \bar u(t) - K_P (q - q_r) - K_D \dot q, \qquad \text{ctrl} = \operatorname{clip}(\tau / \text{gear}),

so that the closed loop is the port-Hamiltonian system the method needs. With gravity
compensation, MuJoCo's own gravity forces are cancelled on the arm's bodies (``body_gravcomp``
set to 1 on the loaded model in memory, never in the user's file; MuJoCo applies it as a
passive force). The rest point (the centre of the waiting step's ball and the default ``x0``)
is the closed loop's equilibrium, solved from MuJoCo's own forces:
:math:`K_P(q_* - q_r) + f_{bias}(q_*, 0) - f_{passive}(q_*, 0) = 0`. Controls beyond an
actuator's ``ctrlrange`` are clipped and counted (:attr:`Trial.saturated`). Needs the optional
dependency ``mujoco`` (``pip install philc[mujoco]``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError, MissingDependencyError
from ..signals import TimeGrid
from ..systems.feedback import gain_matrix
from .base import RestResult, Trial
from .mjcf import INTEGRATORS, constraint_free, element_ids, load_model
from .mujoco_actuators import as_motors, force_limits

__all__ = ["MujocoPlant"]


def _as_slice(idx: np.ndarray) -> slice | np.ndarray:
    """A slice for contiguous increasing indices (a view, no copy), else the index array."""
    idx = np.asarray(idx, dtype=int)
    if idx.size and np.all(np.diff(idx) == 1):
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


class MujocoPlant:
    """A MuJoCo model behind the Plant protocol.

    Parameters
    ----------
    model : str, Path or mujoco.MjModel
        An MJCF path or XML string, or a compiled model (copied: the plant changes its own
        model in memory — actuators, integrator, disabled stages — never the caller's).
    grid : TimeGrid
    actuators : sequence of str or int
        The actuators that take the inputs (names or indices), one per joint, each a joint
        actuator on the joint of the same position in ``joints``.
    joints : sequence of str or int
        The hinge or slide joints whose positions are the output q.
    KP, KD : float or array_like
        PD pre-feedback gains (symmetric PSD).
    substeps : int, optional
        Physics steps per grid step; the model's own timestep is then overridden to
        dt / substeps. If None, the model's timestep is kept and must divide dt.
    state : {"qp", "qv"}
        The reported state: (q, p) with p = M(q) q̇ from MuJoCo's mass matrix (the
        port-Hamiltonian state, default) or (q, q̇). With the rollout engine, an MJCF source and
        the joints being all of the model's degrees of freedom, p is read from sensors added in
        memory (:mod:`philc.plants.mujoco_momentum`), otherwise computed node by node.
    x0 : array_like (2 n,), optional
        Initial state, in the ``state`` coordinates; the rest point by default.
    setpoint : array_like (n,), optional
        The PD setpoint q_r (zeros when None).
    gravity_compensation : bool
        Cancel gravity on the bodies the selected joints move.
    rest_point : array_like (2 n,), optional
        The rest point x*; computed (the closed loop's equilibrium) when None.
    integrator : {None, "RK4", "Euler", "implicit", "implicitfast"}
        MuJoCo's integrator, set on the model in memory; None keeps the model's. RK4 agrees with
        philc's own RK4 simulation to ~1e-7 on the paper's arm; the first-order ones are about
        3× cheaper per physics step and integrate the PD's damping implicitly (stable for light
        links), at a larger discretisation error (``benchmarks/bench_mujoco.py`` prints both).
    engine : {"auto", "rollout", "python"}
        "rollout": the PD pre-feedback becomes MuJoCo's own actuators (on the model in memory)
        and trials run in C through ``mujoco.rollout`` (:mod:`philc.plants.mujoco_rollout`);
        "python": the PD is computed in Python at every physics step, held over the step
        (needed for coupled, non-diagonal gains). "auto": rollout for diagonal gains.

    Examples
    --------
    >>> grid = philc.TimeGrid(L=1.0, dt=0.01)
    >>> plant = MujocoPlant(paper_arm_mjcf(), grid, ["tau1", "tau2"], ["theta1", "theta2"], (20.0, 10.0), (12.0, 3.5))
    >>> trial = plant.run(np.full((grid.n_nodes, 2), 0.5))
    >>> trial.y.shape, trial.x.shape, int(trial.saturated.sum())
    ((101, 2), (101, 4), 0)
    """

    def __init__(
        self,
        model: object,
        grid: TimeGrid,
        actuators: Sequence[str | int],
        joints: Sequence[str | int],
        KP: object,
        KD: object,
        *,
        substeps: int | None = None,
        state: str = "qp",
        x0: object | None = None,
        setpoint: object | None = None,
        gravity_compensation: bool = False,
        rest_point: object | None = None,
        integrator: str | None = None,
        engine: str = "auto",
    ) -> None:
        try:
            import mujoco
        except ImportError as exc:  # pragma: no cover
            raise MissingDependencyError(
                "MuJoCo is not installed: pip install 'philc[mujoco]'"
            ) from exc
        self._mj = mujoco
        if not isinstance(grid, TimeGrid):
            raise InvalidArgumentError(f"`grid` must be a TimeGrid; got {type(grid).__name__}")
        self.model = load_model(mujoco, model)
        m = self.model
        self.grid = grid
        self._act = element_ids(
            mujoco, m, mujoco.mjtObj.mjOBJ_ACTUATOR, list(actuators), "actuator"
        )
        self._jnt = element_ids(mujoco, m, mujoco.mjtObj.mjOBJ_JOINT, list(joints), "joint")
        n = len(self._jnt)
        if n == 0 or len(self._act) != n:
            raise InvalidArgumentError(
                f"`actuators` and `joints` must name one actuator per joint; got {len(self._act)} and {n}"
            )
        for a, j in zip(self._act, self._jnt, strict=True):
            if int(m.jnt_type[j]) not in (
                int(mujoco.mjtJoint.mjJNT_HINGE),
                int(mujoco.mjtJoint.mjJNT_SLIDE),
            ):
                raise InvalidArgumentError(f"`joints`: joint {j} is not a hinge or slide joint")
            if (
                int(m.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT)
                or m.actuator_trnid[a, 0] != j
            ):
                raise InvalidArgumentError(f"`actuators`: actuator {a} does not drive joint {j}")
        if state not in ("qp", "qv"):
            raise InvalidArgumentError(f"`state` must be 'qp' or 'qv'; got {state!r}")
        self.state_kind = state
        self.n_inputs = n
        self._qadr = np.array([m.jnt_qposadr[j] for j in self._jnt])
        self._dadr = np.array([m.jnt_dofadr[j] for j in self._jnt])
        self._gear = np.array([m.actuator_gear[a, 0] for a in self._act])
        self._inv_gear = 1.0 / self._gear
        self._qsel = _as_slice(self._qadr)
        self._dsel = _as_slice(self._dadr)
        self._asel = _as_slice(np.array(self._act))
        limits = np.array([force_limits(mujoco, m, a) for a in self._act])
        self._lo, self._hi = limits[:, 0], limits[:, 1]
        self._limited = bool(np.isfinite(limits).any())
        self.KP = gain_matrix("KP", KP, n)
        self.KD = gain_matrix("KD", KD, n)
        if substeps is None:
            ratio = grid.dt / m.opt.timestep
            if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
                raise InvalidArgumentError(
                    f"the grid step dt = {grid.dt:g} s is not a whole number of the model's physics "
                    f"steps ({m.opt.timestep:g} s); pass `substeps` to override the timestep"
                )
            self.substeps = int(round(ratio))
        else:
            self.substeps = v.positive_int("substeps", substeps)
            m.opt.timestep = grid.dt / self.substeps
        self.setpoint = (
            np.zeros(n) if setpoint is None else v.finite_array("setpoint", setpoint, (n,))
        )
        self.gravity_compensation = bool(gravity_compensation)
        diagonal = all(np.array_equal(g, np.diag(np.diag(g))) for g in (self.KP, self.KD))
        if engine not in ("auto", "rollout", "python"):
            raise InvalidArgumentError(
                f"`engine` must be 'auto', 'rollout' or 'python'; got {engine!r}"
            )
        if engine == "rollout" and not diagonal:
            raise InvalidArgumentError(
                "`engine='rollout'` needs diagonal KP and KD (each joint's PD is one actuator); "
                "use engine='python' for coupled gains"
            )
        self.engine = (
            "rollout"
            if engine == "auto" and diagonal
            else ("python" if engine == "auto" else engine)
        )
        # the rollout reads momenta from sensors when p = M q̇ involves only the selected
        # joints (they are all of the model's degrees of freedom) and the MJCF can be edited
        sensors = (
            self.engine == "rollout"
            and state == "qp"
            and m.nv == n
            and not isinstance(model, mujoco.MjModel)
            and not m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        )
        if self.gravity_compensation or sensors:
            m = self.model = self._recompiled(model, sensors)
            if substeps is not None:
                m.opt.timestep = grid.dt / self.substeps
        if integrator is not None:
            if integrator not in INTEGRATORS:
                raise InvalidArgumentError(
                    f"`integrator` must be one of {list(INTEGRATORS)} or None; got {integrator!r}"
                )
            m.opt.integrator = int(getattr(mujoco.mjtIntegrator, INTEGRATORS[integrator]))
        if constraint_free(m):
            # nothing for the constraint pipeline to do: skip it (the same numbers; about a
            # fifth of an RK4 step of the paper's arm, benchmarks/bench_mujoco.py)
            bits = mujoco.mjtDisableBit
            m.opt.disableflags |= int(bits.mjDSBL_CONTACT | bits.mjDSBL_CONSTRAINT)
        if self.engine == "python":
            as_motors(mujoco, m, self._act)
        self.data = mujoco.MjData(m)
        self._M = np.zeros((m.nv, m.nv))
        self._rollout = None
        if self.engine == "rollout":
            from .mujoco_rollout import RolloutEngine

            self._rollout = RolloutEngine(self)
        self.rest_point = (
            self.equilibrium()
            if rest_point is None
            else v.finite_array("rest_point", rest_point, (2 * n,))
        )
        self.x0 = self.rest_point.copy() if x0 is None else v.finite_array("x0", x0, (2 * n,))
        self.reset()

    def _recompiled(self, source: object, sensors: bool):  # noqa: ANN202 - an MjModel
        """The MJCF rebuilt through MjSpec, in memory: ``body_gravcomp`` = 1 on the arm's bodies
        with gravity compensation (MuJoCo counts gravcomp bodies at compile time), and the
        momentum sensors of :mod:`philc.plants.mujoco_momentum` when ``sensors``."""
        mj = self._mj
        if isinstance(source, mj.MjModel):
            raise InvalidArgumentError(
                "gravity compensation needs the MJCF (a path or XML text), not a compiled "
                "MjModel: philc recompiles it with body_gravcomp = 1 on the arm's bodies"
            )
        text = str(source)
        spec = (
            mj.MjSpec.from_string(text)
            if text.lstrip().startswith("<")
            else mj.MjSpec.from_file(text)
        )
        bodies = list(spec.bodies)
        names = [self.model.body(i).name for i in range(self.model.nbody)]
        if len(bodies) != self.model.nbody or [b.name for b in bodies] != names:
            raise InvalidArgumentError(  # pragma: no cover - MjSpec keeps the compiled order
                "cannot match the MJCF's bodies to the compiled model"
            )
        if self.gravity_compensation:
            for i in self._moved_bodies():
                bodies[i].gravcomp = 1.0
        if sensors:
            from .mujoco_momentum import add_momentum_sensors

            add_momentum_sensors(mj, spec, self.model, self._jnt)
        return spec.compile()

    def _moved_bodies(self) -> np.ndarray:
        """The bodies in the subtrees of the selected joints' bodies."""
        m = self.model
        moved = np.zeros(m.nbody, dtype=bool)
        moved[[int(m.jnt_bodyid[j]) for j in self._jnt]] = True
        for b in range(1, m.nbody):  # parents precede children in MuJoCo's body order
            moved[b] |= moved[int(m.body_parentid[b])]
        return np.flatnonzero(moved)

    @property
    def joint_limits(self) -> np.ndarray:
        """Range of each selected joint, shape (n, 2); ±inf where the joint is not limited."""
        m = self.model
        out = np.tile([-np.inf, np.inf], (self.n_inputs, 1))
        for i, j in enumerate(self._jnt):
            if bool(m.jnt_limited[j]):
                out[i] = m.jnt_range[j]
        return out

    def _static_residual(self, q: np.ndarray) -> np.ndarray:
        d = self.data
        mj = self._mj
        mj.mj_resetData(self.model, d)
        d.qpos[self._qadr] = q
        mj.mj_forward(self.model, d)
        f = d.qfrc_bias[self._dadr] - d.qfrc_passive[self._dadr]
        return self.KP @ (q - self.setpoint) + f

    def equilibrium(self) -> np.ndarray:
        """The closed loop's rest point (q*, 0) from MuJoCo's gravity and passive forces.

        Raises
        ------
        SimulationError
            When no equilibrium is found near the setpoint.
        """
        from scipy.optimize import root

        from ..errors import SimulationError

        q = self.setpoint.copy()
        scale = max(1.0, float(np.max(np.abs(self.KP))))
        if np.max(np.abs(self._static_residual(q))) > 1e-12 * scale:
            sol = root(self._static_residual, q, method="hybr", options={"xtol": 1e-13})
            if not sol.success or np.max(np.abs(self._static_residual(sol.x))) > 1e-8 * scale:
                raise SimulationError(
                    f"could not find the MuJoCo closed loop's rest point near the setpoint "
                    f"{self.setpoint.tolist()} ({sol.message}); raise KP, compensate gravity "
                    f"([feedback] gravity_compensation = true) or give [scheduler] rest_point"
                )
            q = sol.x
        self._mj.mj_resetData(self.model, self.data)
        return np.concatenate([q, np.zeros(self.n_inputs)])

    # -- state ------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._time

    def _mass(self, data=None) -> np.ndarray:  # noqa: ANN001 - an MjData (the plant's by default)
        d = self.data if data is None else data
        if hasattr(d, "qM"):  # MuJoCo < 4: mj_fullM(m, dst, qM)
            self._mj.mj_fullM(self.model, self._M, d.qM)
        else:  # MuJoCo >= 4: mj_fullM(m, d, dst)
            self._mj.mj_fullM(self.model, d, self._M)
        return self._M[np.ix_(self._dadr, self._dadr)]

    def mass_matrix(self, q: object) -> np.ndarray:
        """MuJoCo's mass matrix of the selected joints at angles ``q`` (others unchanged)."""
        qpos = self.data.qpos.copy()
        self.data.qpos[self._qadr] = v.finite_array("q", q, (self.n_inputs,))
        self._mj.mj_forward(self.model, self.data)
        out = self._mass().copy()
        self.data.qpos[:] = qpos
        self._mj.mj_forward(self.model, self.data)
        return out

    @property
    def state(self) -> np.ndarray:
        q = self.data.qpos[self._qadr].copy()
        qd = self.data.qvel[self._dadr].copy()
        second = self._mass() @ qd if self.state_kind == "qp" else qd
        return np.concatenate([q, second])

    def _set_state(self, x: np.ndarray, data=None) -> None:  # noqa: ANN001 - an MjData
        """Put the reported state x = (q, p or q̇) of the joints into ``data`` (the plant's by
        default); every other degree of freedom at ``qpos0`` and rest."""
        n = self.n_inputs
        d = self.data if data is None else data
        d.qpos[:] = self.model.qpos0
        d.qvel[:] = 0.0
        d.qpos[self._qadr] = x[:n]
        self._mj.mj_forward(self.model, d)
        d.qvel[self._dadr] = (
            np.linalg.solve(self._mass(d), x[n:]) if self.state_kind == "qp" else x[n:]
        )
        self._mj.mj_forward(self.model, d)

    def reset(self, x0: object | None = None) -> None:
        """Back to ``x0`` (the initial state when None) at time 0."""
        if x0 is not None:
            self.x0 = v.finite_array("x0", x0, (2 * self.n_inputs,))
        self._mj.mj_resetData(self.model, self.data)
        self._set_state(self.x0)
        self._time = 0.0

    def restore(self, x: object, time: float, trials: int = 0) -> None:
        """Put the plant in state ``x`` at absolute time ``time`` (to resume a stored run)."""
        self._set_state(v.finite_array("x", x, (2 * self.n_inputs,)))
        self._time = v.nonnegative("time", time)

    # -- experiments ------------------------------------------------------------------------
    def _physics_step(self, ubar: np.ndarray, saturated: np.ndarray) -> None:
        # hot loop (every physics step): views and preallocated arrays only
        d = self.data
        tau = ubar - self.KP @ (d.qpos[self._qsel] - self.setpoint) - self.KD @ d.qvel[self._dsel]
        ctrl = tau * self._inv_gear
        clipped = np.minimum(np.maximum(ctrl, self._lo), self._hi)
        if self._limited:
            saturated += clipped != ctrl
        d.ctrl[self._asel] = clipped
        self._mj.mj_step(self.model, d)

    def physics_step(self, ubar: np.ndarray) -> None:
        """One physics step with the input ``ubar`` (m,) held over it (a real-time stand-in
        drives the model with this; trials use :meth:`run`)."""
        if self._rollout is not None:  # the PD is the model's own actuators: ctrl is ū / gear
            self.data.ctrl[self._asel] = ubar * self._inv_gear
            self._mj.mj_step(self.model, self.data)
        else:
            self._physics_step(ubar, np.zeros(self.n_inputs, dtype=int))

    def run(self, u: object) -> Trial:
        """One period under ``u`` (N + 1, m) from the current state."""
        g, n, s = self.grid, self.n_inputs, self.substeps
        ua = g.check("u", u, n)
        if self._rollout is not None:
            xs, sat = self._rollout.run(ua)
        else:
            xs = np.empty((g.n_nodes, 2 * n))
            xs[0] = self.state
            sat = np.zeros(n, dtype=int)
            frac = (np.arange(s) + 0.5) / s
            for k in range(g.n_steps):
                for f in frac:
                    self._physics_step((1.0 - f) * ua[k] + f * ua[k + 1], sat)
                xs[k + 1] = self.state
        if not np.all(np.isfinite(xs)):
            from ..errors import SimulationError

            k = int(np.argmax(~np.all(np.isfinite(xs), axis=1)))
            raise SimulationError(
                f"the MuJoCo state became non-finite at t = {k * g.dt:.6g} s", time=k * g.dt
            )
        trial = Trial(self._time, g.t, ua, xs[:, :n].copy(), xs, saturated=sat)
        self._time += g.L
        return trial

    def rest(self, b: float, max_wait: float, center: object | None = None) -> RestResult:
        """u-bar = 0 (PD on) until the state is within ``b`` of ``center`` (the rest point,
        ``x0`` by default) at a grid node."""
        b = v.positive("b", b)
        c = (
            self.rest_point
            if center is None
            else v.finite_array("center", center, (2 * self.n_inputs,))
        )
        steps_max = max(1, int(round(v.positive("max_wait", max_wait) / self.grid.dt)))
        if self._rollout is not None:
            steps, dist = self._rollout.rest(b, steps_max, c)
            waited = steps * self.grid.dt
            self._time += waited
            return RestResult(waited, dist <= b, self.state, dist)
        zero = np.zeros(self.n_inputs)
        sat = np.zeros(self.n_inputs, dtype=int)
        dist = float(np.linalg.norm(self.state - c))
        steps = 0
        while dist > b and steps < steps_max:
            for _ in range(self.substeps):
                self._physics_step(zero, sat)
            steps += 1
            dist = float(np.linalg.norm(self.state - c))
        waited = steps * self.grid.dt
        self._time += waited
        return RestResult(waited, dist <= b, self.state, dist)

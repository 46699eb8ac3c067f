r"""MuJoCo trials without Python in the physics loop: the PD pre-feedback as MuJoCo actuators.

Each selected joint actuator (gear g) is turned, on the loaded model in memory, into an affine
actuator whose force is :math:`f = \text{ctrl} + b_0 + b_1 \ell + b_2 \dot\ell` with
:math:`\ell = g q`, :math:`\dot\ell = g\dot q` and joint torque :math:`\tau = g f`:

.. math:: b_0 = K_P q_r / g, \quad b_1 = -K_P / g^2, \quad b_2 = -K_D / g^2, \quad
          \text{ctrl} = \bar u / g \;\Rightarrow\; \tau = \bar u - K_P (q - q_r) - K_D \dot q .

MuJoCo then evaluates the PD inside its integrator (at every RK4 stage; with the ``implicit`` and
``implicitfast`` integrators the velocity term is integrated implicitly, which keeps light links
stable), and trials run through :func:`mujoco.rollout.rollout` in C. The actuator's original
limit (``ctrlrange`` × its gain, and ``forcerange``) becomes a ``forcerange`` on the total
force, so the PD part saturates as it would on the motor; saturation is counted at the grid
nodes from the reported state. Diagonal gains only (a coupled K_P is not an actuator).
"""

from __future__ import annotations

import numpy as np

from .mujoco_actuators import as_motors, force_limits

__all__ = ["RolloutEngine"]


class RolloutEngine:
    """The actuator rewrite and the rollout calls of a :class:`~philc.plants.MujocoPlant`."""

    def __init__(self, plant) -> None:  # noqa: ANN001 - a MujocoPlant during its __init__
        mj = plant._mj
        m = plant.model
        self.mj = mj
        self.plant = plant
        act = plant._act
        gear = plant._gear
        kp, kd = np.diag(plant.KP), np.diag(plant.KD)
        lo = np.full(len(act), -np.inf)
        hi = np.full(len(act), np.inf)
        for i, a in enumerate(act):
            lo[i], hi[i] = force_limits(mj, m, a)
            g = float(gear[i])
            as_motors(mj, m, [a])  # then the PD as the motor's affine bias
            m.actuator_biastype[a] = mj.mjtBias.mjBIAS_AFFINE
            m.actuator_biasprm[a, 0] = kp[i] * plant.setpoint[i] / g
            m.actuator_biasprm[a, 1] = -kp[i] / g**2
            m.actuator_biasprm[a, 2] = -kd[i] / g**2
            limited = bool(np.isfinite(lo[i]) or np.isfinite(hi[i]))
            m.actuator_forcelimited[a] = int(limited)
            if limited:
                m.actuator_forcerange[a] = [lo[i], hi[i]]
        self.lo, self.hi = lo, hi
        self.limited = bool(np.isfinite(lo).any() or np.isfinite(hi).any())
        self.spec = int(mj.mjtState.mjSTATE_FULLPHYSICS)
        self.nstate = mj.mj_stateSize(m, self.spec)
        self._scratch = mj.MjData(m)
        self._vel = np.zeros(m.nv)
        self._res = np.zeros(m.nv)
        self._check_layout()
        self.sensors = self._momentum_sensors() if plant.state_kind == "qp" else None

    def _check_layout(self) -> None:
        # FULLPHYSICS = (time, qpos, qvel, ...): checked once rather than assumed
        mj, m, d = self.mj, self.plant.model, self.plant.data
        probe = np.arange(m.nq + m.nv, dtype=float) + 1.5
        d.qpos[:], d.qvel[:] = probe[: m.nq], probe[m.nq :]
        state = np.empty(self.nstate)
        mj.mj_getState(m, d, state, self.spec)
        if not np.array_equal(state[1 : 1 + m.nq + m.nv], probe):  # pragma: no cover
            raise RuntimeError("unexpected MuJoCo state layout; use engine='python'")
        mj.mj_resetData(m, d)

    def _momentum_sensors(self):  # noqa: ANN202 - MomentumSensors or None
        """The model's momentum sensors, checked against M(q) q̇ at a probe state; None when
        the model has none (the momenta are then computed node by node)."""
        from .mujoco_momentum import MomentumSensors

        mj, p = self.mj, self.plant
        m = p.model
        try:
            sensors = MomentumSensors(mj, m, p._jnt)
        except ValueError:
            return None
        if m.nq != m.nv:  # pragma: no cover - only hinge and slide joints reach here
            return None
        rng = np.random.default_rng(0)
        probe = np.zeros(self.nstate)
        probe[1 : 1 + m.nq] = m.qpos0 + 0.3 * rng.standard_normal(m.nq)
        probe[1 + m.nq : 1 + m.nq + m.nv] = rng.standard_normal(m.nv)
        d = self._scratch
        mj.mj_setState(m, d, probe, self.spec)
        mj.mj_forward(m, d)
        v = probe[None, 1 + m.nq + p._dadr]
        got = sensors.momenta(d.sensordata[None], v)
        want = self._states_at(probe[None])[:, p.n_inputs :]
        if not np.allclose(got, want, rtol=1e-9, atol=1e-12):  # pragma: no cover
            return None
        return sensors

    def _sensor_rows(self, states: np.ndarray, sensordata: np.ndarray) -> np.ndarray:
        """Sensor rows of the nodes ``states[s - 1 :: s]`` of one rollout: a row is read at the
        start of the next physics step, so the last node's comes from a forward pass."""
        s = self.plant.substeps
        d = self._scratch
        self.mj.mj_setState(self.plant.model, d, states[-1], self.spec)
        self.mj.mj_forward(self.plant.model, d)
        return np.concatenate([sensordata[s::s], d.sensordata[None]])

    def _state(self) -> np.ndarray:
        s = np.empty(self.nstate)
        self.mj.mj_getState(self.plant.model, self.plant.data, s, self.spec)
        return s

    def _rollout(self, control: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States after each physics step (nstep, nstate) and the sensors at the start of each
        (nstep, nsensordata)."""
        from mujoco import rollout

        p = self.plant
        state, sensordata = rollout.rollout(p.model, p.data, self._state()[None], control[None])
        return state[0], sensordata[0]

    def set_state(self, s: np.ndarray) -> None:
        self.mj.mj_setState(self.plant.model, self.plant.data, s, self.spec)
        self.mj.mj_forward(self.plant.model, self.plant.data)

    def _states_at(self, states: np.ndarray, sensors: np.ndarray | None = None) -> np.ndarray:
        """(q, p or q̇) of the selected joints at each stored state; p from the momentum
        sensors' rows ``sensors`` when given, else M(q) q̇ state by state."""
        p = self.plant
        nq = p.model.nq
        q = states[:, 1 + p._qadr]
        v = states[:, 1 + nq + p._dadr]
        if p.state_kind == "qv":
            return np.concatenate([q, v], axis=1)
        if sensors is not None:
            assert self.sensors is not None  # sensor readings come with their description
            return np.concatenate([q, self.sensors.momenta(sensors, v)], axis=1)
        mj, m = self.mj, p.model
        d = self._scratch
        qpos, vel, res = d.qpos, self._vel, self._res
        kin, com, crb, mulM = mj.mj_kinematics, mj.mj_comPos, mj.mj_crb, mj.mj_mulM
        dadr = p._dadr
        qposes = states[:, 1 : 1 + nq]
        mom = np.empty_like(v)
        for k in range(states.shape[0]):
            qpos[:] = qposes[k]
            kin(m, d)
            com(m, d)
            crb(m, d)
            vel[dadr] = v[k]
            mulM(m, d, res, vel)
            mom[k] = res[dadr]
        out = np.concatenate([q, mom], axis=1)
        return out

    def _controls(self, ubar: np.ndarray) -> np.ndarray:
        """Per-physics-step controls from node inputs: ū at the middle of each step, / gear."""
        p = self.plant
        s = p.substeps
        frac = (np.arange(s) + 0.5) / s
        ua = (
            ubar[:-1, None, :] * (1.0 - frac)[None, :, None]
            + ubar[1:, None, :] * frac[None, :, None]
        )
        ctrl = np.zeros((ua.shape[0] * s, p.model.nu))
        ctrl[:, p._act] = ua.reshape(-1, p.n_inputs) * p._inv_gear
        return ctrl

    def _saturated(self, control: np.ndarray, before: np.ndarray) -> np.ndarray:
        """Physics steps whose actuator force (control + PD bias at the step's start state)
        reached the force range, per channel (as the Python engine counts its clipping)."""
        p = self.plant
        if not self.limited:
            return np.zeros(p.n_inputs, dtype=int)
        nq = p.model.nq
        q = before[:, 1 + p._qadr]
        qd = before[:, 1 + nq + p._dadr]
        bias = p.model.actuator_biasprm[p._act]
        g = p._gear
        force = control[:, p._act] + bias[:, 0] + bias[:, 1] * g * q + bias[:, 2] * g * qd
        return np.sum((force <= self.lo) | (force >= self.hi), axis=0).astype(int)

    def run(self, ubar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One period: the states at the grid nodes and the saturated samples per channel."""
        p = self.plant
        start = self._state()
        control = self._controls(ubar)
        states, sensordata = self._rollout(control)
        nodes = np.concatenate([start[None], states[p.substeps - 1 :: p.substeps]])
        rows = None
        if self.sensors is not None:
            rows = np.concatenate([sensordata[:1], self._sensor_rows(states, sensordata)])
        self.set_state(states[-1])
        before = np.concatenate([start[None], states[:-1]])
        return self._states_at(nodes, rows), self._saturated(control, before)

    def rest(self, b: float, steps_max: int, center: np.ndarray) -> tuple[int, float]:
        """ū = 0 until ‖x − center‖ ≤ b at a node (or ``steps_max`` nodes): nodes waited, distance."""
        p = self.plant
        # an eighth of a period per rollout: a wait ends mid-chunk, and what is simulated past
        # its end is thrown away
        chunk = max(1, p.grid.n_steps // 8)
        zero = np.zeros((chunk * p.substeps, p.model.nu))
        dist = float(np.linalg.norm(p.state - center))
        steps = 0
        while dist > b and steps < steps_max:
            start = self._state()
            states, sensordata = self._rollout(zero)
            rows = None if self.sensors is None else self._sensor_rows(states, sensordata)
            states = states[p.substeps - 1 :: p.substeps]
            if rows is not None:
                rows = rows[: steps_max - steps]
            states = states[: steps_max - steps]
            d = np.linalg.norm(self._states_at(states, rows) - center, axis=1)
            inside = np.flatnonzero(d <= b)
            k = int(inside[0]) + 1 if inside.size else d.size
            self.set_state(states[k - 1] if k else start)
            steps += k
            dist = float(d[k - 1])
        return steps, dist

r"""The MJCF as a model: the linearisation of a MuJoCo plant's trial map, from MuJoCo itself.

A trial of a :class:`~philc.plants.MujocoPlant` is, physics step by physics step,

.. math::

    z_{j+1} = F(z_j, c_j), \qquad c_j = \bar u\big(t_k + (i + \tfrac12)\,\delta\big) / g,
    \qquad y_k = q(z_{ks}),

with z MuJoCo's state in its tangent coordinates (joint positions, velocities, actuator
activations: :math:`2 n_v + n_a` numbers), s physics steps of length δ per grid step,
ū linear between nodes, g the gears. Finite differences of MuJoCo's own step (every
perturbed state and control of a trial in one batched ``mujoco.rollout`` call; MuJoCo's
``mjd_transitionFD`` does the same step by step but refuses the RK4 integrator) give
:math:`A_j = \partial F/\partial z` and :math:`B_j = \partial F/\partial c` of each physics
step, and their products over a grid step give the grid step's Jacobians in the form of
:class:`philc.linearize.StepJacobians`,

.. math::

    \bar A_k = A_{s-1}\cdots A_0, \quad
    \bar B^0_k = \sum_i A_{s-1}\cdots A_{i+1} B_i\,\frac{1 - f_i}{g}, \quad
    \bar B^1_k = \sum_i A_{s-1}\cdots A_{i+1} B_i\,\frac{f_i}{g}, \qquad f_i = \frac{i + 1/2}{s},

:math:`C_k` the selection of the joints' positions and :math:`D_k = 0`. With the rollout
engine the PD pre-feedback is in the actuators' bias, so in :math:`A_j` already; with the
Python engine the PD is added, :math:`A_j + B_j\,\partial c/\partial z`, and a channel clipped at
its force limit has no derivative (:math:`\partial c/\partial\bar u = 0` there).

With ``states``, each grid step starts from the measured node state where the trial reports
MuJoCo's whole state (the driven joints are all of the model's degrees of freedom, no
activations); otherwise, and by default, the model is run from the trial's first state. (On the
paper's arm 20 % heavier than its model both are 2.2 % from the plant's own derivative;
``tests/test_mujoco_model.py``.)

Forward differences with ``eps = 1e-6`` are accurate to 9.6e-8 relative on the paper's arm
(against a central difference of the plant's own trials); centred differences
(``centered=True``, twice the cost) to 2.7e-9. ``benchmarks/bench_mjcf_model.py`` measures
the cost against MJX.
"""

from __future__ import annotations

import os

import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError
from ..linearize import StepJacobians
from ..signals import TimeGrid

__all__ = ["MujocoModel"]


class MujocoModel:
    """A MuJoCo plant's model, for model-based laws: its trial map linearised by MuJoCo.

    Parameters
    ----------
    plant : MujocoPlant
        The model as a plant (its MJCF, actuators, joints, PD and substeps). Its own data is
        never touched: the model keeps a data of its own.
    eps : float
        The finite-difference step, on states and controls.
    centered : bool
        Centred differences (2.7e-9 relative on the paper's arm, twice the cost) instead of
        forward ones (9.6e-8).
    threads : int, optional
        Threads of ``mujoco.rollout`` (the CPU count, at most 4, by default).

    Examples
    --------
    >>> grid = philc.TimeGrid(L=0.2, dt=0.01)
    >>> plant = philc.plants.MujocoPlant(philc.plants.paper_arm_mjcf(), grid, ["tau1", "tau2"], ["theta1", "theta2"], (20.0, 10.0), (12.0, 3.5))
    >>> model = MujocoModel(plant)
    >>> jac = model.jacobians(grid, grid.zeros(2), plant.x0)
    >>> jac.A.shape, jac.B0.shape, jac.C.shape
    ((20, 4, 4), (20, 4, 2), (21, 2, 4))
    """

    def __init__(
        self,
        plant: object,
        *,
        eps: float = 1e-6,
        centered: bool = False,
        threads: int | None = None,
    ) -> None:
        from .mujoco_plant import MujocoPlant

        if not isinstance(plant, MujocoPlant):
            raise InvalidArgumentError(
                f"`plant` must be a philc.MujocoPlant; got {type(plant).__name__}"
            )
        mj = plant._mj
        self.plant = plant
        self.eps = v.positive("eps", eps)
        self.centered = bool(centered)
        m = plant.model
        self._mj, self._m = mj, m
        self.data = mj.MjData(m)
        # one data per thread of mujoco.rollout: the batches of finite differences in parallel
        threads = (
            min(os.cpu_count() or 1, 4) if threads is None else v.positive_int("threads", threads)
        )
        self._threads = [self.data] + [mj.MjData(m) for _ in range(threads - 1)]
        n = plant.n_inputs
        self.n_inputs = n
        #: The reported state's size (the plant's x), 2 n.
        self.n_states = 2 * n
        #: MuJoCo's tangent state size, 2 nv + na.
        self.n_tangent = 2 * m.nv + m.na
        self.x0 = plant.x0.copy()
        self.complete = m.nv == n and m.na == 0 and m.nq == m.nv
        self._act = np.asarray(plant._act)
        self._inv_gear = plant._inv_gear
        nt = self.n_tangent
        self._select_q = np.zeros((n, nt))
        self._select_q[np.arange(n), plant._dadr] = 1.0
        # Python engine: the PD outside MuJoCo, dτ = dū − KP dq − KD dq̇ (ctrl = τ / gear)
        self._feedback = None
        if plant.engine == "python":
            fb = np.zeros((n, nt))
            fb[:, plant._dadr] = -plant.KP
            fb[:, m.nv + plant._dadr] = -plant.KD
            self._feedback = fb
        if m.nq != m.nv:
            raise InvalidArgumentError(
                "MujocoModel: the model has ball or free joints (nq != nv); only hinge and "
                "slide joints are linearised"
            )
        self._spec = int(mj.mjtState.mjSTATE_FULLPHYSICS)
        self._nstate = mj.mj_stateSize(m, self._spec)

    def _state_of(self, x: np.ndarray) -> np.ndarray:
        """MuJoCo's full physics state for the reported state x = (q, p or q̇) of the joints
        (every other degree of freedom at ``qpos0`` and rest; the plant's own conversion)."""
        self._mj.mj_resetData(self._m, self.data)
        self.plant._set_state(x, self.data)
        out = np.empty(self._nstate)
        self._mj.mj_getState(self._m, self.data, out, self._spec)
        return out

    def offset(self, x: object, reference: object) -> np.ndarray:
        """The tangent-space difference of two reported states, x − reference, as a change of
        the first state of :meth:`jacobians` (shape (2 nv + na,))."""
        a = self._state_of(v.finite_array("x", x, (self.n_states,)))
        b = self._state_of(v.finite_array("reference", reference, (self.n_states,)))
        return (a - b)[1 : 1 + self.n_tangent]

    def _rollout(self, states: np.ndarray, controls: np.ndarray) -> np.ndarray:
        from mujoco import rollout

        return rollout.rollout(self._m, self._threads, states, controls)[0]

    def _nominal(self, starts: np.ndarray, ua: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The physics steps' start states (N, s, nstate) and controls (N, s, nu): from each
        node's state in ``starts`` (N, nstate), or from ``starts[0]`` when it is one row."""
        p, m = self.plant, self._m
        s, N = p.substeps, ua.shape[0] - 1
        frac = (np.arange(s) + 0.5) / s
        ubar = (
            ua[:-1, None, :] * (1.0 - frac)[None, :, None] + ua[1:, None, :] * frac[None, :, None]
        )
        if self._feedback is not None:  # the Python engine's PD: step by step
            return self._nominal_python(starts[0], ubar)
        ctrl = np.zeros((N, s, m.nu))
        ctrl[..., self._act] = ubar * self._inv_gear
        if starts.shape[0] == N:
            after = self._rollout(starts, ctrl)  # (N, s, nstate)
            before = np.concatenate([starts[:, None], after[:, :-1]], axis=1)
        else:
            after = self._rollout(starts[:1], ctrl.reshape(1, N * s, m.nu))[0]
            before = np.concatenate([starts[:1], after[:-1]]).reshape(N, s, -1)
        return before, ctrl

    def _nominal_python(self, start: np.ndarray, ubar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p, mj, m, d = self.plant, self._mj, self._m, self.data
        N, s = ubar.shape[:2]
        before = np.empty((N, s, self._nstate))
        ctrl = np.zeros((N, s, m.nu))
        mj.mj_setState(m, d, start, self._spec)
        mj.mj_forward(m, d)
        for k in range(N):
            for j in range(s):
                mj.mj_getState(m, d, before[k, j], self._spec)
                tau = ubar[k, j] - p.KP @ (d.qpos[p._qadr] - p.setpoint) - p.KD @ d.qvel[p._dadr]
                ctrl[k, j, self._act] = np.clip(tau * self._inv_gear, p._lo, p._hi)
                d.ctrl[:] = ctrl[k, j]
                mj.mj_step(m, d)
        return before, ctrl

    def _step_derivatives(
        self, before: np.ndarray, ctrl: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        r"""A_j (T, nt, nt) and B_j (T, nt, m) of every physics step, by finite differences of
        MuJoCo's step: every perturbed state and control of every step in one batched
        ``mujoco.rollout`` call of one step each."""
        m, eps = self._m, self.eps
        T = before.shape[0]
        nt, n = self.n_tangent, self.n_inputs
        cols = nt + n
        # where each tangent coordinate sits in the full state: qpos (nq == nv), qvel, act
        where = 1 + np.arange(nt)
        signs = (1.0, -1.0) if self.centered else (1.0,)
        pert_s = np.repeat(before[:, None], 1 + len(signs) * cols, axis=1)  # (T, 1 + ..., nstate)
        pert_c = np.repeat(ctrl[:, None], 1 + len(signs) * cols, axis=1)
        for i, sign in enumerate(signs):
            base = 1 + i * cols
            pert_s[:, base + np.arange(nt), where] += sign * eps
            pert_c[:, base + nt + np.arange(n), self._act] += sign * eps
        out = self._rollout(pert_s.reshape(-1, self._nstate), pert_c.reshape(-1, 1, m.nu)).reshape(
            T, 1 + len(signs) * cols, self._nstate
        )[..., 1 : 1 + nt]
        if self.centered:
            diff = (out[:, 1 : 1 + cols] - out[:, 1 + cols :]) / (2.0 * eps)
        else:
            diff = (out[:, 1:] - out[:, :1]) / eps
        return diff[:, :nt].transpose(0, 2, 1), diff[:, nt:].transpose(0, 2, 1)

    def jacobians(
        self, grid: TimeGrid, u: object, x0: object, states: object | None = None
    ) -> StepJacobians:
        r"""The grid steps' Jacobians along the trial under ``u`` (module docstring).

        Parameters
        ----------
        grid : TimeGrid
            The plant's grid.
        u : array_like (N + 1, m)
            The trial's input ū.
        x0 : array_like (2 n,)
            The trial's first state (reported coordinates).
        states : array_like (N + 1, 2 n), optional
            The trial's measured node states: each grid step starts from its measured state
            when the model is :attr:`complete`; otherwise only the first is used.

        Returns
        -------
        StepJacobians
            In MuJoCo's tangent state (n = 2 nv + na); C picks the joints' positions.
        """
        p = self.plant
        if grid.dt != p.grid.dt or grid.n_nodes != p.grid.n_nodes:
            raise InvalidArgumentError(
                f"`grid` must be the model's grid (dt = {p.grid.dt:g}, {p.grid.n_nodes} nodes); "
                f"got dt = {grid.dt:g}, {grid.n_nodes} nodes"
            )
        ua = grid.check("u", u, self.n_inputs)
        N, s, n, nt = grid.n_steps, p.substeps, self.n_inputs, self.n_tangent
        if states is not None and self.complete:
            xs = grid.check("states", states, self.n_states)
            starts = np.stack([self._state_of(x) for x in xs[:-1]])
        else:
            first = np.asarray(states)[0] if states is not None else x0
            starts = self._state_of(v.finite_array("x0", first, (self.n_states,)))[None]
        before, ctrl = self._nominal(starts, ua)
        Aj, Bj = self._step_derivatives(before.reshape(N * s, -1), ctrl.reshape(N * s, -1))
        Aj, Bj = Aj.reshape(N, s, nt, nt), Bj.reshape(N, s, nt, n)
        if self._feedback is None:
            Bj = Bj * self._inv_gear
        else:  # dc/dū = 1/gear unless clipped; the PD's dτ/dz through the same columns
            c = ctrl[..., self._act]
            free = (c > p._lo) & (c < p._hi)
            Bj = Bj * np.where(free, self._inv_gear, 0.0)[..., None, :]
            Aj = Aj + Bj @ self._feedback
        frac = (np.arange(s) + 0.5) / s
        A = np.broadcast_to(np.eye(nt), (N, nt, nt)).copy()
        B0 = np.zeros((N, nt, n))
        B1 = np.zeros((N, nt, n))
        for j in range(s):  # the grid step's products, all steps at once
            A = Aj[:, j] @ A
            B0 = Aj[:, j] @ B0 + Bj[:, j] * (1.0 - frac[j])
            B1 = Aj[:, j] @ B1 + Bj[:, j] * frac[j]
        C = np.broadcast_to(self._select_q, (grid.n_nodes, n, nt)).copy()
        D = np.zeros((grid.n_nodes, n, n))
        return StepJacobians(A, B0, B1, C, D)

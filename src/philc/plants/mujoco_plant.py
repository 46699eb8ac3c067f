r"""A MuJoCo model as a :class:`~philc.plants.Plant`: learning on a simulator philc did not write.

Inside every physics step the plant applies the PD pre-feedback from the measured joint
angles and velocities, plus the learning input (linearly interpolated between grid nodes and
sampled at the middle of the physics step):

.. math:: \tau = \bar u(t) - K_P q - K_D \dot q, \qquad \text{ctrl} = \operatorname{clip}(\tau / \text{gear}),

so that the closed loop is the port-Hamiltonian system the method needs. Controls beyond an
actuator's ``ctrlrange`` are clipped and counted (:attr:`Trial.saturated`). Needs the optional
dependency ``mujoco`` (``pip install philc[mujoco]``).
"""

from __future__ import annotations

from collections.abc import Sequence
from importlib import resources
from pathlib import Path

import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError, MissingDependencyError
from ..signals import TimeGrid
from ..systems.feedback import gain_matrix
from .base import RestResult, Trial

__all__ = ["MujocoPlant", "paper_arm_mjcf"]


def paper_arm_mjcf() -> Path:
    """The path of the shipped MJCF of the paper's two-link arm."""
    return Path(str(resources.files("philc.plants").joinpath("assets/two_link_arm.xml")))


def _load(mujoco, model: object):  # noqa: ANN001, ANN202
    if isinstance(model, mujoco.MjModel):
        return model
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


def _ids(mujoco, m, kind, names: Sequence[str | int], what: str) -> list[int]:  # noqa: ANN001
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
        An MJCF path or XML string.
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
        port-Hamiltonian state, default) or (q, q̇).
    x0 : array_like (2 n,), optional
        Initial state (zeros by default), in the ``state`` coordinates; also the default
        centre of the waiting step's ball.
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
        self.model = _load(mujoco, model)
        m = self.model
        self.grid = grid
        self._act = _ids(mujoco, m, mujoco.mjtObj.mjOBJ_ACTUATOR, list(actuators), "actuator")
        self._jnt = _ids(mujoco, m, mujoco.mjtObj.mjOBJ_JOINT, list(joints), "joint")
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
        limited = np.array([bool(m.actuator_ctrllimited[a]) for a in self._act])
        rng = np.array([m.actuator_ctrlrange[a] for a in self._act])
        self._lo = np.where(limited, rng[:, 0], -np.inf)
        self._hi = np.where(limited, rng[:, 1], np.inf)
        self._limited = bool(limited.any())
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
        self.data = mujoco.MjData(m)
        self.x0 = np.zeros(2 * n) if x0 is None else v.finite_array("x0", x0, (2 * n,))
        self.rest_point = self.x0.copy()
        self._M = np.zeros((m.nv, m.nv))
        self.reset()

    # -- state ------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._time

    def _mass(self) -> np.ndarray:
        if hasattr(self.data, "qM"):  # MuJoCo < 4: mj_fullM(m, dst, qM)
            self._mj.mj_fullM(self.model, self._M, self.data.qM)
        else:  # MuJoCo >= 4: mj_fullM(m, d, dst)
            self._mj.mj_fullM(self.model, self.data, self._M)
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

    def _set_state(self, x: np.ndarray) -> None:
        n = self.n_inputs
        d = self.data
        d.qpos[:] = self.model.qpos0
        d.qvel[:] = 0.0
        d.qpos[self._qadr] = x[:n]
        self._mj.mj_forward(self.model, d)
        d.qvel[self._dadr] = (
            np.linalg.solve(self._mass(), x[n:]) if self.state_kind == "qp" else x[n:]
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
        tau = ubar - self.KP @ d.qpos[self._qsel] - self.KD @ d.qvel[self._dsel]
        ctrl = tau * self._inv_gear
        clipped = np.minimum(np.maximum(ctrl, self._lo), self._hi)
        if self._limited:
            saturated += clipped != ctrl
        d.ctrl[self._asel] = clipped
        self._mj.mj_step(self.model, d)

    def run(self, u: object) -> Trial:
        """One period under ``u`` (N + 1, m) from the current state."""
        g, n, s = self.grid, self.n_inputs, self.substeps
        ua = g.check("u", u, n)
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

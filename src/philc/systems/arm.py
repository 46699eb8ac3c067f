r"""The paper's two-link arm on a horizontal plane (Section IV), with PD pre-feedback.

:math:`x = (q, p)`, :math:`q = (\theta_1, \theta_2)`, :math:`p = M(q)\dot q`,

.. math::

    H(x, u) = \tfrac12 p^\top M(q)^{-1} p - q^\top u, \qquad
    M(q) = \begin{pmatrix} b_1 + b_2 + 2 b_3\cos\theta_2 & b_2 + b_3\cos\theta_2 \\
                           b_2 + b_3\cos\theta_2 & b_2 \end{pmatrix},

:math:`J = \begin{pmatrix} 0 & I \\ -I & 0\end{pmatrix}`,
:math:`R = \operatorname{diag}(0, 0, d_1, d_2)`. (The paper prints M as a 4x4 matrix with an
identity block; that is a typesetting artefact, see docs/paper.md.) The closed loop under
:math:`u = \bar u - K_P q - K_D \dot q` is built by :func:`~philc.systems.feedback.pd_feedback`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError
from .arm_parameters import DEFAULT_FRICTION, DEFAULT_KD, DEFAULT_KP, PAPER_B
from .feedback import _closed_loop, gain_matrix
from .porthamiltonian import PortHamiltonianSystem

__all__ = ["TwoLinkArm", "PAPER_B", "DEFAULT_FRICTION", "DEFAULT_KP", "DEFAULT_KD"]


def _pair(name: str, value: object) -> tuple[float, float]:
    arr = v.finite_array(name, value, (2,))
    return float(arr[0]), float(arr[1])


@dataclass(frozen=True)
class TwoLinkArm:
    r"""The two-link arm's parameters and the systems built from them.

    Parameters
    ----------
    b1, b2, b3 : float
        Inertia parameters of M(q); b1, b2 > 0 and :math:`b_3^2 < b_1 b_2` (M positive definite).
    friction : (float, float)
        Joint friction :math:`d_1, d_2 \ge 0` [N m s/rad].
    KP, KD : (float, float)
        Diagonal PD gains of the pre-feedback [N m/rad], [N m s/rad].

    Examples
    --------
    >>> arm = TwoLinkArm()
    >>> system = arm.closed_loop()        # input u-bar, output q, state (q, p)
    """

    b1: float = PAPER_B[0]
    b2: float = PAPER_B[1]
    b3: float = PAPER_B[2]
    friction: tuple[float, float] = DEFAULT_FRICTION
    KP: tuple[float, float] = DEFAULT_KP
    KD: tuple[float, float] = DEFAULT_KD
    _systems: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("b1", "b2"):
            v.positive(name, getattr(self, name))
        v.real_scalar("b3", self.b3)
        if self.b3**2 >= self.b1 * self.b2:
            raise InvalidArgumentError(
                f"M(q) must be positive definite for every q: need b3^2 < b1*b2; "
                f"got b1={self.b1}, b2={self.b2}, b3={self.b3}"
            )
        d = _pair("friction", self.friction)
        if min(d) < 0:
            raise InvalidArgumentError(f"`friction` must be non-negative; got {d}")
        object.__setattr__(self, "friction", d)
        for name in ("KP", "KD"):
            val = _pair(name, getattr(self, name))
            gain_matrix(name, val, 2)
            object.__setattr__(self, name, val)

    def mass_matrix(self, q: jax.Array) -> jax.Array:
        """The 2x2 inertia matrix M(q) (a jax function of q = (theta1, theta2))."""
        c = jnp.cos(q[1])
        m12 = self.b2 + self.b3 * c
        return jnp.array([[self.b1 + self.b2 + 2.0 * self.b3 * c, m12], [m12, self.b2]])

    def _kinetic(self, q: jax.Array, p: jax.Array) -> jax.Array:
        # Scalar form of p^T M(q)^{-1} p / 2: XLA on CPU pays per operation, and small
        # matrix assembly (jnp.array of a 2x2) costs several times more than these scalars.
        c = jnp.cos(q[1])
        m11 = self.b1 + self.b2 + 2.0 * self.b3 * c
        m12 = self.b2 + self.b3 * c
        m22 = self.b2
        det = m11 * m22 - m12 * m12
        return 0.5 * (m22 * p[0] ** 2 - 2.0 * m12 * p[0] * p[1] + m11 * p[1] ** 2) / det

    def _open_parts(self) -> tuple:
        """H(x, u), J and R of the arm itself."""

        def hamiltonian(x: jax.Array, u: jax.Array) -> jax.Array:
            return self._kinetic(x[:2], x[2:]) - (x[0] * u[0] + x[1] * u[1])

        J = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.eye(2), np.zeros((2, 2))]])
        return hamiltonian, J, np.diag([0.0, 0.0, *self.friction])

    def open_loop(self) -> PortHamiltonianSystem:
        r"""The arm itself: :math:`H = \tfrac12 p^\top M^{-1} p - q^\top u`, R = diag(0, 0, d1, d2)."""
        if "open" not in self._systems:
            hamiltonian, J, R = self._open_parts()
            self._systems["open"] = PortHamiltonianSystem(
                hamiltonian, J, R, 4, 2, name="two-link arm"
            )
        return self._systems["open"]

    def closed_loop(self, setpoint: object | None = None) -> PortHamiltonianSystem:
        r"""The arm under PD pre-feedback: :math:`H_{cl} = H + \tfrac12 (q - q_r)^\top K_P
        (q - q_r)`, :math:`R_{cl} = \operatorname{diag}(0, 0, d_1 + K_{D1}, d_2 + K_{D2})`
        (:func:`~philc.systems.pd_feedback` of :meth:`open_loop`), with the PD setpoint
        :math:`q_r` (zero when None)."""
        if setpoint is not None or "closed" not in self._systems:
            hamiltonian, J, R = self._open_parts()
            closed = _closed_loop(
                hamiltonian, J, R, "two-link arm", self.KP, self.KD, None, setpoint
            )
            if setpoint is None:
                self._systems["closed"] = closed
            return closed
        return self._systems["closed"]

    def state(self, q: object, qdot: object) -> np.ndarray:
        """The state x = (q, M(q) q̇) from joint angles and velocities, shape (..., 4)."""
        qa = np.asarray(q, dtype=np.float64)
        qd = np.asarray(qdot, dtype=np.float64)
        if qa.shape != qd.shape or qa.shape[-1:] != (2,):
            raise InvalidArgumentError(
                f"`q` and `qdot` must have one shape (..., 2); got {qa.shape} and {qd.shape}"
            )
        c = np.cos(qa[..., 1])
        m12 = self.b2 + self.b3 * c
        M = np.stack(
            [
                np.stack([self.b1 + self.b2 + 2 * self.b3 * c, m12], -1),
                np.stack([m12, np.full_like(c, self.b2)], -1),
            ],
            -2,
        )
        p = np.einsum("...ij,...j->...i", M, qd)
        return np.concatenate([qa, p], axis=-1)

    def inverse_dynamics(self, q: object, qdot: object, qddot: object) -> np.ndarray:
        r"""The closed-loop input :math:`\bar u` that produces a given joint motion.

        .. math::

            \bar u = M(q)\ddot q + \dot M(q)\dot q - \tfrac12 \partial_q(\dot q^\top M(q)\dot q)
                     + (D + K_D)\dot q + K_P q

        Parameters
        ----------
        q, qdot, qddot : array_like, shape (K, 2)
            Joint angles, velocities and accelerations at K times.

        Returns
        -------
        ndarray, shape (K, 2)
        """
        qa, qd, qdd = (
            v.finite_array(n, a, (None, 2)) for n, a in (("q", q), ("qdot", qdot), ("qddot", qddot))
        )
        if not (qa.shape == qd.shape == qdd.shape):
            raise InvalidArgumentError(
                f"`q`, `qdot`, `qddot` must have one shape; got {qa.shape}, {qd.shape}, {qdd.shape}"
            )
        damping = jnp.asarray(np.array(self.friction) + np.array(self.KD))
        kp = jnp.asarray(self.KP)

        def one(qi: jax.Array, vi: jax.Array, ai: jax.Array) -> jax.Array:
            M = self.mass_matrix(qi)
            Mdot = jax.jvp(self.mass_matrix, (qi,), (vi,))[1]
            dT = jax.grad(lambda qq: 0.5 * vi @ self.mass_matrix(qq) @ vi)(qi)
            return M @ ai + Mdot @ vi - dT + damping * vi + kp * qi

        return np.asarray(jax.jit(jax.vmap(one))(qa, qd, qdd))

r"""A planar arm of n revolute links (serial chain), optionally in a vertical plane with gravity.

Joint angles are relative, :math:`q_i` the angle of link i against link i − 1 (link 1 against
the x axis); the absolute angles are :math:`\varphi = S q` with S the lower-triangular matrix of
ones. Link i has length :math:`l_i`, mass :math:`m_i`, inertia :math:`I_i` about its centre of
mass, which lies :math:`c_i` from its joint along the link. With :math:`r_{ai} = l_a` for
a < i and :math:`r_{ii} = c_i`, the kinetic energy in absolute rates is
:math:`\tfrac12 \dot\varphi^\top A(\varphi) \dot\varphi` with

.. math::

    A_{ab}(\varphi) = W_{ab}\cos(\varphi_a - \varphi_b) + \delta_{ab} I_a, \qquad
    W_{ab} = \sum_{i \ge \max(a, b)} m_i\, r_{ai}\, r_{bi},

so :math:`M(q) = S^\top A(Sq) S`. Gravity g acts along −y of the arm's plane (q = 0 is the arm
stretched along +x), :math:`V(q) = g \sum_a w_a \sin\varphi_a` with
:math:`w_a = \sum_{i \ge a} m_i r_{ai}`. The port-Hamiltonian form, as for the paper's arm:

.. math::

    H(x, u) = \tfrac12 p^\top M(q)^{-1} p + V(q) - q^\top u, \qquad
    J = \begin{pmatrix} 0 & I \\ -I & 0 \end{pmatrix}, \quad R = \operatorname{diag}(0, D).

For n = 2, :math:`b_1 = I_1 + m_1 c_1^2 + m_2 l_1^2`, :math:`b_2 = I_2 + m_2 c_2^2`,
:math:`b_3 = m_2 l_1 c_2` give the paper's parametrisation (:class:`~philc.systems.TwoLinkArm`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError
from .feedback import _closed_loop
from .porthamiltonian import PortHamiltonianSystem

__all__ = ["PlanarArm"]


def _vector(name: str, value: object, n: int | None, *, positive: bool = False) -> np.ndarray:
    arr = v.finite_array(name, value, (None,) if n is None else (n,))
    if arr.size == 0:
        raise InvalidArgumentError(f"`{name}` must have at least one entry (one per link)")
    bad = arr <= 0 if positive else arr < 0
    if np.any(bad):
        want = "positive" if positive else "non-negative"
        raise InvalidArgumentError(f"`{name}` must be {want}; got {arr.tolist()}")
    return arr


def _cholesky(M: jax.Array) -> list[list[jax.Array]]:
    """The lower Cholesky factor of an SPD M, entry by entry (n static and small)."""
    n = M.shape[0]
    L: list[list[jax.Array]] = [[jnp.zeros(())] * n for _ in range(n)]
    for j in range(n):
        L[j][j] = jnp.sqrt(M[j, j] - sum((L[j][k] * L[j][k] for k in range(j)), 0.0))
        inv = 1.0 / L[j][j]
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), 0.0)) * inv
    return L


def _cholesky_solve(L: list[list[jax.Array]], b: jax.Array) -> jax.Array:
    """x with L Lᵀ x = b: forward then back substitution."""
    n = b.shape[0]
    y: list[jax.Array] = []
    for i in range(n):
        y.append((b[i] - sum((L[i][k] * y[k] for k in range(i)), 0.0)) / L[i][i])
    x: list[jax.Array] = [jnp.zeros(())] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), 0.0)) / L[i][i]
    return jnp.stack(x)


def solve_spd(M: jax.Array, b: jax.Array) -> jax.Array:
    r""":math:`M^{-1} b` for a symmetric positive definite M, in scalar operations XLA fuses.

    The Cholesky factor :math:`M = L L^\top` is written out entry by entry and wrapped in
    ``jax.lax.custom_linear_solve`` with the factorisation under ``stop_gradient`` (as
    ``jnp.linalg.solve`` does with its LU factors): derivatives go through the product
    :math:`M x` and further solves with the same factor, :math:`d(M^{-1}b) = M^{-1}(db - dM\,
    M^{-1}b)`, never through the factorisation, so the graphs of the vector field's first and
    second derivatives stay small.
    """
    L = _cholesky(jax.lax.stop_gradient(M))
    return jax.lax.custom_linear_solve(
        lambda x: M @ x, b, solve=lambda _, r: _cholesky_solve(L, r), symmetric=True
    )


def half_inverse_quadratic(M: jax.Array, p: jax.Array) -> jax.Array:
    r""":math:`\tfrac12 p^\top M^{-1} p` for a symmetric positive definite M (n × n).

    For n ≤ 2 in closed form (the adjugate: polynomials in the entries and one division); for
    larger n by :func:`solve_spd` (a Cholesky factorisation written out entry by entry). XLA
    fuses these scalar operations into the trial's loop instead of calling LAPACK at every
    evaluation of the vector field, as ``jnp.linalg.solve`` does: trial and compilation times
    against it are printed by ``benchmarks/bench_batch.py``.
    """
    n = p.shape[0]
    if n == 1:
        return 0.5 * p[0] ** 2 / M[0, 0]
    if n == 2:
        a, b, d = M[0, 0], M[0, 1], M[1, 1]
        return 0.5 * (d * p[0] ** 2 - 2.0 * b * p[0] * p[1] + a * p[1] ** 2) / (a * d - b * b)
    return 0.5 * p @ solve_spd(M, p)


@dataclass(frozen=True, eq=False)
class PlanarArm:
    r"""A planar serial arm of n links (see the module docstring for the model).

    Parameters
    ----------
    lengths : array_like (n,)
        Link lengths :math:`l_i` [m], > 0.
    masses : array_like (n,)
        Link masses :math:`m_i` [kg], > 0.
    inertias : array_like (n,)
        Inertias about each link's centre of mass, about the joint axis [kg m²], ≥ 0.
    com : array_like (n,), optional
        Distance :math:`c_i` of each centre of mass from its joint [m]; half the length by
        default.
    friction : array_like (n,), optional
        Viscous joint friction :math:`d_i \ge 0` [N m s/rad]; zero by default.
    gravity : float
        Gravitational acceleration along −y of the arm's plane [m/s²]; 0 for a horizontal arm.
    limits : array_like (n, 2), optional
        Joint ranges [rad] (not modelled as forces; philc warns when a rest point or a
        reference comes near them).

    Examples
    --------
    >>> arm = PlanarArm([0.5, 0.4, 0.3], [2.0, 1.5, 1.0], [0.04, 0.02, 0.01], gravity=9.81)
    >>> system = arm.closed_loop(KP=[30, 20, 10], KD=[8, 5, 2], gravity_compensation=True)
    """

    lengths: tuple[float, ...]
    masses: tuple[float, ...]
    inertias: tuple[float, ...]
    com: tuple[float, ...] | None = None
    friction: tuple[float, ...] | None = None
    gravity: float = 0.0
    limits: tuple[tuple[float, float], ...] | None = None
    _W: np.ndarray = field(init=False, repr=False, compare=False)
    _w: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lengths = _vector("lengths", self.lengths, None, positive=True)
        n = lengths.size
        masses = _vector("masses", self.masses, n, positive=True)
        inertias = _vector("inertias", self.inertias, n)
        com = lengths / 2 if self.com is None else _vector("com", self.com, n)
        friction = np.zeros(n) if self.friction is None else _vector("friction", self.friction, n)
        gravity = v.real_scalar("gravity", self.gravity)
        limits = None
        if self.limits is not None:
            lim = v.finite_array("limits", self.limits, (n, 2))
            if np.any(lim[:, 0] >= lim[:, 1]):
                raise InvalidArgumentError(
                    f"`limits` must be [low, high] with low < high for each joint; got {lim.tolist()}"
                )
            limits = tuple((float(a), float(b)) for a, b in lim)
        # r[a, i]: lever of joint a's rate in the velocity of link i's centre of mass
        r = np.where(np.arange(n)[:, None] < np.arange(n)[None, :], lengths[:, None], 0.0)
        r[np.diag_indices(n)] = com
        W = np.einsum("i,ai,bi->ab", masses, r, r)
        w = r @ masses
        for name, val in (
            ("lengths", lengths),
            ("masses", masses),
            ("inertias", inertias),
            ("com", com),
            ("friction", friction),
        ):
            object.__setattr__(self, name, tuple(float(x) for x in val))
        object.__setattr__(self, "gravity", gravity)
        object.__setattr__(self, "limits", limits)
        object.__setattr__(self, "_W", W)
        object.__setattr__(self, "_w", w)

    @property
    def n_joints(self) -> int:
        return len(self.lengths)

    @classmethod
    def from_paper(cls, friction: tuple[float, ...] = (0.5, 0.5)) -> PlanarArm:
        """The paper's two-link arm as physical links (those of the shipped MJCF):
        l1 = 1 m, c = 0.5 m, m = (2, 1.5) kg, I = (0.292, 0.225) kg m²."""
        return cls((1.0, 1.0), (2.0, 1.5), (0.292, 0.225), (0.5, 0.5), tuple(friction))

    # -- model ------------------------------------------------------------------------------
    def mass_matrix(self, q: jax.Array) -> jax.Array:
        r""":math:`M(q) = S^\top (W \circ \cos(\varphi_a - \varphi_b) + \operatorname{diag} I) S`,
        with :math:`\cos(\varphi_a - \varphi_b) = \cos\varphi_a \cos\varphi_b + \sin\varphi_a
        \sin\varphi_b` (n sines and cosines instead of n², in the trial and its derivatives)."""
        phi = jnp.cumsum(q)
        c, s = jnp.cos(phi), jnp.sin(phi)
        cos_diff = c[:, None] * c[None, :] + s[:, None] * s[None, :]
        A = self._W * cos_diff + jnp.diag(jnp.asarray(self.inertias))
        # S^T A S with S lower-triangular ones: reverse cumulative sums over both axes
        B = jnp.flip(jnp.cumsum(jnp.flip(A, 0), 0), 0)
        return jnp.flip(jnp.cumsum(jnp.flip(B, 1), 1), 1)

    def potential(self, q: jax.Array) -> jax.Array:
        r"""Gravity's potential :math:`V(q) = g\, w^\top \sin(Sq)` [J]."""
        return self.gravity * jnp.dot(self._w, jnp.sin(jnp.cumsum(q)))

    def gravity_torque(self, q: object) -> np.ndarray:
        r""":math:`\partial V/\partial q^\top` at ``q`` (the torque gravity compensation adds)."""
        qa = v.finite_array("q", q, (self.n_joints,))
        return np.asarray(jax.grad(self.potential)(jnp.asarray(qa)))

    def open_loop(self) -> PortHamiltonianSystem:
        r"""The arm: :math:`H = \tfrac12 p^\top M^{-1} p + V(q) - q^\top u`, R = diag(0, D)."""
        n = self.n_joints
        hamiltonian, J, R = self._open_parts()
        return PortHamiltonianSystem(hamiltonian, J, R, 2 * n, n, name=self._name)

    @property
    def _name(self) -> str:
        return f"planar {self.n_joints}-link arm"

    def _open_parts(self) -> tuple:
        """H(x, u), J and R of the arm itself."""
        n = self.n_joints
        has_gravity = self.gravity != 0.0

        def hamiltonian(x: jax.Array, u: jax.Array) -> jax.Array:
            q, p = x[:n], x[n:]
            kinetic = half_inverse_quadratic(self.mass_matrix(q), p)
            h = kinetic - q @ u
            return h + self.potential(q) if has_gravity else h

        J = np.block([[np.zeros((n, n)), np.eye(n)], [-np.eye(n), np.zeros((n, n))]])
        assert self.friction is not None  # set by __post_init__
        R = np.diag(np.concatenate([np.zeros(n), np.asarray(self.friction, dtype=float)]))
        return hamiltonian, J, R

    def closed_loop(
        self,
        KP: object,
        KD: object,
        setpoint: object | None = None,
        gravity_compensation: bool = False,
    ) -> PortHamiltonianSystem:
        r"""The arm under :math:`u = \bar u - K_P(q - q_r) - K_D\dot q\,[+\,\partial V/\partial q^\top]`
        (:func:`~philc.systems.pd_feedback` of :meth:`open_loop`)."""
        potential = self.potential if gravity_compensation and self.gravity != 0.0 else None
        hamiltonian, J, R = self._open_parts()
        return _closed_loop(hamiltonian, J, R, self._name, KP, KD, potential, setpoint)

    def state(self, q: object, qdot: object) -> np.ndarray:
        """The state x = (q, M(q) q̇) from joint angles and velocities, shape (2 n,)."""
        n = self.n_joints
        qa = v.finite_array("q", q, (n,))
        qd = v.finite_array("qdot", qdot, (n,))
        return np.concatenate([qa, np.asarray(self.mass_matrix(jnp.asarray(qa))) @ qd])

    def points(self, q: object) -> np.ndarray:
        """Joint and tip positions in the arm's plane for angles ``q`` (..., n), shape (..., n + 1, 2)."""
        qa = np.asarray(q, dtype=float)
        phi = np.cumsum(qa, axis=-1)
        steps = np.stack([np.cos(phi), np.sin(phi)], -1) * np.asarray(self.lengths)[:, None]
        zero = np.zeros((*qa.shape[:-1], 1, 2))
        return np.concatenate([zero, np.cumsum(steps, axis=-2)], axis=-2)

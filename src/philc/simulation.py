r"""Fixed-step simulation on a :class:`~philc.signals.TimeGrid`.

Classical fourth-order Runge–Kutta with the input linearly interpolated inside each step
(the convention of :mod:`philc.signals`): with :math:`h = \Delta t`,

.. math::

    k_1 = f(x_k, u_k),\; k_2 = f(x_k + \tfrac h2 k_1, \tfrac{u_k + u_{k+1}}2),\;
    k_3 = f(x_k + \tfrac h2 k_2, \tfrac{u_k + u_{k+1}}2),\; k_4 = f(x_k + h k_3, u_{k+1}),

    x_{k+1} = x_k + \tfrac h6 (k_1 + 2k_2 + 2k_3 + k_4),

and the output is taken at the nodes, :math:`y_k = -\nabla_u H(x_k, u_k)`.

:func:`rollout` is this map as a pure JAX function (a ``jax.lax.scan``): what linearisations
and model-based adjoints differentiate. :func:`simulate` and :func:`simulate_batch` run the
same loop as compiled C when they can: the vector field and output map are translated from the
system's own jaxprs into C (no model is written twice), compiled once per model with the
machine's C compiler and cached on disk (``$PHILC_C_KERNELS``, default ``~/.cache/philc/c``).
A model with an operation the translation does not cover, a machine without a compiler, or
``PHILC_C_KERNELS=0`` runs the scan in XLA instead; :func:`trial_backend` says which. Both
give the same trials to rounding (tested to 1e-12 against each other).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from . import _ckernel
from . import _validate as v
from .errors import InvalidArgumentError, SimulationError
from .signals import TimeGrid
from .systems.porthamiltonian import PortHamiltonianSystem

__all__ = [
    "Trajectory",
    "simulate",
    "simulate_batch",
    "rollout",
    "rollout_batch",
    "rk4_growth",
    "trial_backend",
]

# Unrolling 2 steps per loop iteration: measured best trade-off of run time (per-op dispatch
# dominates on CPU) against compile time (which grows with the unrolled body).
_UNROLL = 2


@dataclass(frozen=True)
class Trajectory:
    """A simulated trial: node times and the state, input and output signals.

    Attributes
    ----------
    t : ndarray (N + 1,)
    x : ndarray (N + 1, n), or (B, N + 1, n) for a batch
    u : ndarray (N + 1, m), or (B, N + 1, m)
    y : ndarray (N + 1, m), or (B, N + 1, m)

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.01)
    >>> traj = simulate(mass_spring_damper(), grid, np.ones((grid.n_nodes, 1)), np.zeros(2))
    >>> traj.t.shape, traj.x.shape, traj.u.shape, traj.y.shape
    ((101,), (101, 2), (101, 1), (101, 1))
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    y: np.ndarray


def rollout(
    system: PortHamiltonianSystem, dt: float, x0: jax.Array, u: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """The discretised map (x0, u) -> (x, y) as a pure JAX function (for jit, vmap, vjp).

    Parameters
    ----------
    system : PortHamiltonianSystem
    dt : float
        Step; ``u`` has N + 1 rows and the result N + 1 nodes.
    x0 : (n,) array
    u : (N + 1, m) array

    Returns
    -------
    x : (N + 1, n) array
    y : (N + 1, m) array
    """
    x = _rk4(jax.jit(system.dynamics), dt, x0, u)
    y = jax.vmap(system.output)(x, u)
    return x, y


def rk4_step(f, h: float, x: jax.Array, u0: jax.Array, u1: jax.Array) -> jax.Array:  # noqa: ANN001
    """One RK4 step of ẋ = f(x, u) from x with u linear from u0 to u1 over the step h."""
    um = 0.5 * (u0 + u1)
    k1 = f(x, u0)
    k2 = f(x + 0.5 * h * k1, um)
    k3 = f(x + 0.5 * h * k2, um)
    k4 = f(x + h * k3, u1)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _rk4(f, h: float, x0: jax.Array, u: jax.Array) -> jax.Array:  # noqa: ANN001
    """RK4 of ẋ = f(x, u) from x0, u linear between nodes (the node axis first): all nodes."""

    def step(x: jax.Array, uu: tuple[jax.Array, jax.Array]) -> tuple[jax.Array, jax.Array]:
        x_next = rk4_step(f, h, x, *uu)
        return x_next, x_next

    _, xs = jax.lax.scan(step, x0, (u[:-1], u[1:]), unroll=_UNROLL)
    return jnp.concatenate([x0[None], xs], axis=0)


def rollout_batch(
    system: PortHamiltonianSystem, dt: float, x0: jax.Array, u: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """:func:`rollout` of B trials, x0 (B, n) and u (B, N + 1, m), to x (B, N + 1, n) and y.

    The same map as ``jax.vmap(rollout)``, but inside the loop the batch is the *last* axis
    (the state is n rows of B values), so every operation of the vector field runs over a
    contiguous B-vector (trials per second of both: ``benchmarks/bench_batch.py``); each
    trial equals :func:`rollout` to rounding (tested).
    """
    f = jax.vmap(system.dynamics, in_axes=(1, 1), out_axes=1)
    output = jax.vmap(jax.vmap(system.output, in_axes=(1, 1), out_axes=1))
    ut = jnp.moveaxis(u, 0, -1)  # (N + 1, m, B)
    x = _rk4(f, dt, x0.T, ut)  # (N + 1, n, B)
    return jnp.moveaxis(x, -1, 0), jnp.moveaxis(output(x, ut), -1, 0)


def _compiled(system: PortHamiltonianSystem, dt: float, batched: bool):  # noqa: ANN202
    key = ("rollout-batch" if batched else "rollout", dt)
    if key not in system._cache:
        kernel = rollout_batch if batched else rollout

        def fn(x0: jax.Array, u: jax.Array) -> tuple[jax.Array, jax.Array]:
            return kernel(system, dt, x0, u)

        system._cache[key] = jax.jit(fn)
    return system._cache[key]


def trial_backend(system: PortHamiltonianSystem) -> str:
    """How :func:`simulate` runs ``system``'s trials: ``"C"``, or ``"XLA: <why not C>"``.

    The first call translates and compiles the model (cached on the system and on disk).

    Examples
    --------
    >>> trial_backend(mass_spring_damper()).split(":")[0] in ("C", "XLA")   # "C" with a compiler
    True
    """
    if not isinstance(system, PortHamiltonianSystem):
        raise InvalidArgumentError(
            f"`system` must be a PortHamiltonianSystem; got {type(system).__name__}"
        )
    return _ckernel.status(system)


def _first_nonfinite(x: np.ndarray, dt: float) -> float | None:
    if np.isfinite(np.sum(x)):  # fast path (a sum that overflows is checked below)
        return None
    bad = ~np.all(np.isfinite(x), axis=-1)
    if not bad.any():
        return None
    return float(np.argmax(bad) * dt)


def simulate(system: PortHamiltonianSystem, grid: TimeGrid, u: object, x0: object) -> Trajectory:
    """Simulate one trial of ``system`` on ``grid`` from ``x0`` under the input ``u``.

    Parameters
    ----------
    system : PortHamiltonianSystem
    grid : TimeGrid
    u : array_like, shape (N + 1, n_inputs)
        The input at the nodes (linearly interpolated in between).
    x0 : array_like, shape (n_states,)

    Returns
    -------
    Trajectory

    Raises
    ------
    InvalidArgumentError
        For a malformed or non-finite ``u`` or ``x0`` (before simulating).
    SimulationError
        If the state becomes non-finite; ``.time`` is the first such node time.

    Examples
    --------
    >>> grid = TimeGrid(L=10.0, dt=0.01)
    >>> traj = simulate(mass_spring_damper(1.0, 4.0, 2.0), grid, np.ones((grid.n_nodes, 1)), np.zeros(2))
    >>> round(float(traj.y[-1, 0]), 4)            # a unit force on k = 4 settles at 1/4
    0.25
    """
    if not isinstance(system, PortHamiltonianSystem):
        raise InvalidArgumentError(
            f"`system` must be a PortHamiltonianSystem; got {type(system).__name__}"
        )
    ua = grid.check("u", u, system.n_inputs)
    xa = v.finite_array("x0", x0, (system.n_states,))
    kernel = _ckernel.kernel_for(system)
    if kernel is not None:
        x, y = (a[0] for a in kernel.rollout(xa[None], ua[None], grid.dt))
    else:
        x, y = (np.asarray(a) for a in _compiled(system, grid.dt, batched=False)(xa, ua))
    t_bad = _first_nonfinite(x, grid.dt)
    if t_bad is not None:
        raise SimulationError(
            f"the state of {system.name} became non-finite at t = {t_bad:.6g} s", time=t_bad
        )
    return Trajectory(grid.t, x, ua, y)


def simulate_batch(
    system: PortHamiltonianSystem,
    grid: TimeGrid,
    u: object,
    x0: object,
    *,
    threads: int | None = None,
) -> Trajectory:
    """Simulate B trials at once, split over threads (compiled C, else :func:`rollout_batch`).

    Parameters
    ----------
    u : array_like, shape (B, N + 1, n_inputs)
    x0 : array_like, shape (n_states,) (shared) or (B, n_states)
    threads : int, optional
        The batch runs as this many equal chunks on as many threads (C and XLA both release
        the GIL, so they use as many cores); default: the cores, at most one chunk per 32
        trials (trials/s on 1 and 2 threads: ``benchmarks/bench_batch.py``). Each trial's
        numbers do not depend on the split (C: identical; XLA: to rounding, tested to 1e-13).

    Returns
    -------
    Trajectory
        With a leading batch axis on x, u and y.

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.01)
    >>> u = np.ones((8, grid.n_nodes, 1)) * np.arange(8)[:, None, None]   # 8 trials at once
    >>> batch = simulate_batch(mass_spring_damper(), grid, u, np.zeros((8, 2)))
    >>> batch.y.shape
    (8, 101, 1)
    >>> one = simulate(mass_spring_damper(), grid, u[3], np.zeros(2))
    >>> bool(np.array_equal(batch.y[3], one.y))
    True
    """
    ua = v.finite_array("u", u, (None, grid.n_nodes, system.n_inputs))
    B = ua.shape[0]
    xa = v.finite_array("x0", x0)
    if xa.shape == (system.n_states,):
        xa = np.broadcast_to(xa, (B, system.n_states))
    elif xa.shape != (B, system.n_states):
        raise InvalidArgumentError(
            f"`x0` must have shape ({system.n_states},) or ({B}, {system.n_states}); got {xa.shape}"
        )
    kernel = _ckernel.kernel_for(system)
    if threads is None:
        import os

        threads = max(1, min(os.cpu_count() or 1, B // 32))
    threads = min(v.positive_int("threads", threads), B)
    if kernel is not None:
        size = -(-B // threads)
        size = -(-size // kernel.lanes) * kernel.lanes  # whole groups of trials stepped together

        def chunk(i: int) -> tuple[np.ndarray, np.ndarray]:
            sl = slice(i * size, (i + 1) * size)
            return kernel.rollout(xa[sl], ua[sl], grid.dt)

    else:
        fn = _compiled(system, grid.dt, batched=True)
        size = -(-B // threads)  # equal chunks (one compilation); the last padded by repeats
        pad = size * threads - B
        xp = np.concatenate([xa, np.repeat(xa[-1:], pad, 0)]) if pad else xa
        up = np.concatenate([ua, np.repeat(ua[-1:], pad, 0)]) if pad else ua

        def chunk(i: int) -> tuple[np.ndarray, np.ndarray]:
            sl = slice(i * size, (i + 1) * size)
            x, y = fn(xp[sl], up[sl])
            return np.asarray(x), np.asarray(y)

    if threads == 1:
        x, y = chunk(0)
    else:
        from concurrent.futures import ThreadPoolExecutor

        n_chunks = -(-B // size)
        with ThreadPoolExecutor(threads) as pool:
            parts = list(pool.map(chunk, range(n_chunks)))
        x = np.concatenate([p[0] for p in parts])[:B]
        y = np.concatenate([p[1] for p in parts])[:B]
    for b in range(B):
        t_bad = _first_nonfinite(x[b], grid.dt)
        if t_bad is not None:
            raise SimulationError(
                f"trial {b} of the batch: the state became non-finite at t = {t_bad:.6g} s",
                time=t_bad,
            )
    return Trajectory(grid.t, x, ua, y)


def rk4_growth(system: PortHamiltonianSystem, x: object, dt: float) -> tuple[float, float]:
    r"""How RK4 at step ``dt`` treats the linearisation at ``x`` (with u = 0).

    With :math:`\lambda_j` the eigenvalues of :math:`\partial f/\partial x` at x, RK4 multiplies
    each mode by :math:`R(\lambda_j h)`, :math:`R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24`; a
    dissipative loop needs :math:`|R| \le 1` for every mode with :math:`\operatorname{Re}\lambda < 0`,
    else the simulated trial blows up although the plant is stable.

    Returns
    -------
    growth : float
        :math:`\max_j |R(\lambda_j h)|` over the decaying modes (≤ 1: stable).
    fastest : float
        :math:`\max_j |\lambda_j|` [1/s].
    """
    xa = v.finite_array("x", x, (system.n_states,))
    h = v.positive("dt", dt)

    def jac_f(s: PortHamiltonianSystem, z: jax.Array) -> jax.Array:
        return jax.jacfwd(lambda zz: s.dynamics(zz, jnp.zeros(s.n_inputs)))(z)

    A = np.asarray(system._program("jac_f", jac_f)(jnp.asarray(xa)))
    lam = np.linalg.eigvals(A)
    z = lam * h
    R = np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)
    decaying = lam.real < -1e-9 * max(1.0, float(np.max(np.abs(lam))))
    growth = float(np.max(R[decaying])) if decaying.any() else 1.0
    return growth, float(np.max(np.abs(lam)))

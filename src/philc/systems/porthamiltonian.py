r"""Port-Hamiltonian systems with dissipation, equation (1) of the paper.

.. math::

    \dot x = (J - R)\,\frac{\partial H(x, u)}{\partial x}^\top, \qquad
    y = -\frac{\partial H(x, u)}{\partial u}^\top,

with :math:`J = -J^\top` and :math:`R = R^\top \succeq 0` constant. The dynamics, the output and
the Hessian :math:`\partial^2 H / \partial (x, u)^2` are derived from ``hamiltonian`` by JAX
automatic differentiation, in float64 (``import philc`` enables ``jax_enable_x64``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from .. import _validate as v
from .._program_cache import persistent
from .._structural import derived, structural_jit, template
from ..errors import InvalidArgumentError, StructureError

__all__ = ["PortHamiltonianSystem", "STRUCTURE_RTOL"]

#: Relative tolerance of the structure checks: ``|J + J^T|_max <= STRUCTURE_RTOL * max(1, |J|_max)``,
#: likewise for the symmetry of R, and ``lambda_min(R) >= -STRUCTURE_RTOL * max(1, |R|_max)``.
#: 1e-10 admits matrices assembled in floating point and rejects any real structural error.
STRUCTURE_RTOL = 1e-10

Hamiltonian = Callable[[jax.Array, jax.Array], jax.Array]


def _scale(a: np.ndarray) -> float:
    return max(1.0, float(np.max(np.abs(a)))) if a.size else 1.0


def _check_structure(J: np.ndarray, R: np.ndarray, n: int) -> None:
    for name, mat in (("J", J), ("R", R)):
        if mat.shape != (n, n):
            raise StructureError(
                f"`{name}` must have shape (n_states, n_states) = ({n}, {n}); got {mat.shape}"
            )
    skew = float(np.max(np.abs(J + J.T)))
    if skew > STRUCTURE_RTOL * _scale(J):
        raise StructureError(f"`J` must be skew-symmetric (J = -J^T); max |J + J^T| = {skew:.3g}")
    asym = float(np.max(np.abs(R - R.T)))
    if asym > STRUCTURE_RTOL * _scale(R):
        raise StructureError(f"`R` must be symmetric (R = R^T); max |R - R^T| = {asym:.3g}")
    lam = float(np.min(np.linalg.eigvalsh(0.5 * (R + R.T))))
    if lam < -STRUCTURE_RTOL * _scale(R):
        raise StructureError(
            f"`R` must be positive semi-definite; its smallest eigenvalue is {lam:.6g}"
        )


@dataclass(frozen=True, eq=False)
class PortHamiltonianSystem:
    r"""A port-Hamiltonian system with dissipation and a controlled Hamiltonian H(x, u).

    Parameters
    ----------
    hamiltonian : callable
        ``hamiltonian(x, u) -> scalar``, a pure function written with ``jax.numpy``;
        ``x`` has shape (n_states,), ``u`` shape (n_inputs,).
    J : array_like, shape (n_states, n_states)
        Constant skew-symmetric structure matrix.
    R : array_like, shape (n_states, n_states)
        Constant symmetric positive semi-definite dissipation matrix.
    n_states, n_inputs : int
        Dimensions of x and u. The output y = -dH/du has n_inputs channels.
    name : str, optional
        A label used in messages and plots.

    Raises
    ------
    StructureError
        If J is not skew-symmetric, R not symmetric or not PSD (tolerance
        :data:`STRUCTURE_RTOL`), or their shapes disagree with n_states.
    InvalidArgumentError
        If ``hamiltonian`` does not map (n_states,), (n_inputs,) arrays to a scalar.

    Notes
    -----
    Instances compare and hash by identity, so compiled simulators can be cached per system.

    Examples
    --------
    >>> import jax.numpy as jnp
    >>> def H(x, u):                       # a pendulum; the torque enters as -q u, so y = q
    ...     q, p = x
    ...     return 0.5 * p**2 + (1.0 - jnp.cos(q)) - q * u[0]
    ...
    >>> pendulum = PortHamiltonianSystem(H, [[0.0, 1.0], [-1.0, 0.0]], np.diag([0.0, 0.1]), 2, 1)
    >>> np.asarray(pendulum.output(np.array([0.3, 0.0]), np.zeros(1)))
    array([0.3])
    >>> np.asarray(pendulum.dynamics(np.array([0.3, 0.0]), np.zeros(1))).round(6)
    array([ 0.     , -0.29552])
    """

    hamiltonian: Hamiltonian
    J: np.ndarray
    R: np.ndarray
    n_states: int
    n_inputs: int
    name: str = "port-Hamiltonian system"
    _cache: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        if not callable(self.hamiltonian):
            raise InvalidArgumentError(
                f"`hamiltonian` must be a callable H(x, u); got {type(self.hamiltonian).__name__}"
            )
        n = v.positive_int("n_states", self.n_states)
        m = v.positive_int("n_inputs", self.n_inputs)
        J = v.finite_array("J", self.J, (None, None))
        R = v.finite_array("R", self.R, (None, None))
        _check_structure(J, R, n)
        J.setflags(write=False)
        R.setflags(write=False)
        object.__setattr__(self, "J", J)
        object.__setattr__(self, "R", R)
        self._check_hamiltonian(n, m)

    def _check_hamiltonian(self, n: int, m: int) -> None:
        x = jax.ShapeDtypeStruct((n,), jnp.float64)
        u = jax.ShapeDtypeStruct((m,), jnp.float64)
        try:
            out = jax.eval_shape(self.hamiltonian, x, u)
        except Exception as exc:  # noqa: BLE001 - any failure means a malformed H
            raise InvalidArgumentError(
                f"`hamiltonian` failed on x of shape ({n},) and u of shape ({m},): {exc}"
            ) from exc
        if getattr(out, "shape", None) != ():
            raise InvalidArgumentError(
                f"`hamiltonian` must return a scalar for x of shape ({n},) and u of shape ({m},);"
                f" got shape {getattr(out, 'shape', type(out))}"
            )

    # -- derived maps (pure JAX; usable inside jit/vmap/grad) ---------------------------------
    def dynamics(self, x: jax.Array, u: jax.Array) -> jax.Array:
        r"""The vector field :math:`(J - R)\,\nabla_x H(x, u)` of (1)."""
        return jnp.dot(jax.grad(self.hamiltonian, argnums=0)(x, u), (self.J - self.R).T)

    def output(self, x: jax.Array, u: jax.Array) -> jax.Array:
        r"""The output :math:`y = -\nabla_u H(x, u)` of (1)."""
        return -jax.grad(self.hamiltonian, argnums=1)(x, u)

    def hessian(self, x: jax.Array, u: jax.Array) -> jax.Array:
        r"""The Hessian :math:`\partial^2 H / \partial (x, u)^2`, shape (n + m, n + m)."""
        n = self.n_states

        def h(z: jax.Array) -> jax.Array:
            return self.hamiltonian(z[:n], z[n:])

        return jax.hessian(h)(jnp.concatenate([x, u]))

    # -- numpy conveniences --------------------------------------------------------------------
    def _program(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        """``lambda *args: fn(self, *args)`` compiled once per *Hamiltonian structure*.

        ``fn(system, *args)`` may use the system's ``hamiltonian``, ``dynamics``, ``output``,
        ``hessian``, ``J``, ``R``, ``n_states`` and ``n_inputs``; ``name`` names what it
        computes (one ``fn`` per name). The Hamiltonian is traced once (first order, cheap)
        and split into its skeleton and its numbers (:func:`philc._structural.template`);
        ``fn`` runs on a stand-in whose Hamiltonian is the skeleton with the numbers, J and R
        as arguments, so systems that differ only in their numbers share one trace and one
        compiled program of ``fn`` (no trace per plant of the derived function). A system
        whose Hamiltonian cannot be split, or a subclass that overrides the derived maps,
        gets ``structural_jit`` of ``fn`` on itself.
        """
        if name in self._cache:
            return self._cache[name]
        shared = self._template()
        if shared is None:
            program = structural_jit(lambda *a: fn(self, *a))
        else:
            key, theta, evaluate = shared
            n, m = self.n_states, self.n_inputs

            def build() -> Callable[..., Any]:
                def run(th: tuple, *a: Any) -> Any:
                    return fn(_Parametric(evaluate, th, n, m), *a)

                return persistent(run, f"{key}\n{name}")

            compiled = derived((key, name), build)

            def program(*a: Any) -> Any:
                return compiled(theta, *a)

        self._cache[name] = program
        return program

    def _trial_jaxprs(self) -> tuple[Any, Any]:
        """The closed jaxprs of ``dynamics`` and ``output`` (for the C translation of trials).

        With a shared structure (:meth:`_program`) they are the structure's jaxprs, traced once,
        with this system's numbers, J and R bound as constants (the C text is then the same
        for every plant of the structure and only the parameter vector differs); otherwise
        traced on this system.
        """
        return self._map_jaxprs(
            {"dynamics": lambda s, x, u: s.dynamics(x, u), "output": lambda s, x, u: s.output(x, u)}
        )

    def _jacobian_jaxprs(self) -> tuple[Any, Any]:
        r"""The closed jaxprs of :math:`(\partial f/\partial x, \partial f/\partial u)` and
        :math:`(\partial y/\partial x, \partial y/\partial u)` (for the C step Jacobians), as
        :meth:`_trial_jaxprs`."""

        def jac(name: str) -> Callable[..., Any]:
            return lambda s, x, u: jax.jacfwd(getattr(s, name), argnums=(0, 1))(x, u)

        return self._map_jaxprs({"jac-dynamics": jac("dynamics"), "jac-output": jac("output")})

    def _map_jaxprs(self, maps: dict[str, Callable[..., Any]]) -> tuple[Any, ...]:
        """The closed jaxprs of ``fn(system, x, u)`` for each named map (see
        :meth:`_trial_jaxprs`)."""
        x, u = jnp.zeros(self.n_states), jnp.zeros(self.n_inputs)
        shared = self._template()
        if shared is not None:
            key, theta, evaluate = shared
            n, m = self.n_states, self.n_inputs
            leaves = self._numbers()

            def traced(name: str, fn: Callable[..., Any]) -> Any:
                def run(th: tuple, x_: jax.Array, u_: jax.Array) -> Any:
                    return fn(_Parametric(evaluate, th, n, m), x_, u_)

                closed = derived((key, f"jaxpr-{name}"), lambda: jax.make_jaxpr(run)(theta, x, u))
                return _bind_leading(closed, leaves)

            found = tuple(traced(name, fn) for name, fn in maps.items())
            if all(j is not None for j in found):
                return found
        return tuple(
            jax.make_jaxpr(lambda x_, u_, f=fn: f(self, x_, u_))(x, u) for fn in maps.values()
        )

    def _numbers(self) -> list[np.ndarray]:
        """The numbers of the shared structure (:meth:`_template`'s theta as arrays, in the
        order :meth:`_map_jaxprs` binds them as the jaxprs' last constants); [] without one."""
        if "numbers" not in self._cache:
            shared = self._template()
            theta = () if shared is None else shared[1]
            self._cache["numbers"] = [np.asarray(a) for a in jax.tree_util.tree_leaves(theta)]
        return self._cache["numbers"]

    def _template(self) -> tuple | None:
        """(key, theta, evaluate) of the Hamiltonian's structure, or None (not splittable,
        sharing off, or a subclass that derives its maps in its own way)."""
        if "template" not in self._cache:
            x = jnp.zeros(self.n_states)
            u = jnp.zeros(self.n_inputs)
            base = _derives_as_base(type(self))
            found = template(self.hamiltonian, x, u) if base else None
            shared: tuple | None = None
            if found is not None:
                key, packed, evaluate = found
                key = f"{key}\nJ{self.J.shape}R{self.R.shape}"
                # (J - R)^T as the base class's dynamics computes it (in NumPy, once)
                theta = (packed, self.J, self.R, np.ascontiguousarray((self.J - self.R).T))
                shared = (key, theta, evaluate)
            self._cache["template"] = shared
        return self._cache["template"]

    def _args(self, x: object, u: object) -> tuple[np.ndarray, np.ndarray]:
        return (
            v.finite_array("x", x, (self.n_states,)),
            v.finite_array("u", u, (self.n_inputs,)),
        )

    def energy_at(self, x: object, u: object) -> float:
        """H(x, u) as a float (validated, compiled)."""
        return float(self._program("H", lambda s, x_, u_: s.hamiltonian(x_, u_))(*self._args(x, u)))

    def dynamics_at(self, x: object, u: object) -> np.ndarray:
        """The vector field at (x, u) as a numpy array."""
        return np.asarray(
            self._program("f", lambda s, x_, u_: s.dynamics(x_, u_))(*self._args(x, u))
        )

    def output_at(self, x: object, u: object) -> np.ndarray:
        """The output y at (x, u) as a numpy array."""
        return np.asarray(self._program("y", lambda s, x_, u_: s.output(x_, u_))(*self._args(x, u)))

    def hessian_at(self, x: object, u: object) -> np.ndarray:
        """The Hessian of H at (x, u) as a numpy array."""
        return np.asarray(
            self._program("hess", lambda s, x_, u_: s.hessian(x_, u_))(*self._args(x, u))
        )

    def __repr__(self) -> str:
        return f"PortHamiltonianSystem(name={self.name!r}, n_states={self.n_states}, n_inputs={self.n_inputs})"


_DERIVED_MAPS = ("dynamics", "output", "hessian")


def _bind_leading(closed: Any, values: list[np.ndarray]) -> Any:
    """``closed`` with its first ``len(values)`` arguments made constants of these values
    (None where this JAX's jaxprs cannot be rebuilt so)."""
    j = closed.jaxpr
    k = len(values)
    try:
        new = j.replace(constvars=[*j.constvars, *j.invars[:k]], invars=list(j.invars[k:]))
        return type(closed)(new, [*closed.consts, *values])
    except (AttributeError, TypeError):
        return None


def _derives_as_base(cls: type) -> bool:
    """Whether ``cls`` derives its maps from H, J and R as the base class does."""
    return all(getattr(cls, k) is getattr(PortHamiltonianSystem, k) for k in _DERIVED_MAPS)


class _Parametric:
    """A stand-in system inside a shared program: the Hamiltonian's skeleton evaluated on
    parameters that are arguments (``theta = (packed numbers, J, R, (J - R)^T)``), the derived
    maps those of :class:`PortHamiltonianSystem`."""

    def __init__(self, evaluate: Callable[..., Any], theta: tuple, n: int, m: int) -> None:
        self._evaluate = evaluate
        self._packed, self.J, self.R, self._jr_t = theta
        self.n_states, self.n_inputs = n, m

    def hamiltonian(self, x: jax.Array, u: jax.Array) -> jax.Array:
        return self._evaluate(self._packed, x, u)[0]

    def dynamics(self, x: jax.Array, u: jax.Array) -> jax.Array:
        # PortHamiltonianSystem.dynamics with (J - R)^T given (the same operations)
        return jnp.dot(jax.grad(self.hamiltonian, argnums=0)(x, u), self._jr_t)

    output = PortHamiltonianSystem.output
    hessian = PortHamiltonianSystem.hessian

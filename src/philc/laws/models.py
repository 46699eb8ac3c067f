r"""A model-based law's model: a JAX port-Hamiltonian system or an MJCF, behind one interface.

What a model-based law needs of its model is the linearisation of the trial map along a trial,
:math:`\delta y = G\,\delta u`, as step Jacobians (:class:`philc.linearize.StepJacobians`):
from the RK4 step of a :class:`~philc.systems.PortHamiltonianSystem`
(:func:`philc.linearize.step_jacobians`) or from MuJoCo's step
(:class:`philc.plants.MujocoModel`). :func:`law_model` wraps either in a :class:`LawModel`.
"""

from __future__ import annotations

from typing import cast

import numpy as np
import scipy.sparse as sp

from .. import _validate as v
from .. import linearize
from ..errors import InvalidArgumentError
from ..linearize import StepJacobians
from ..signals import TimeGrid
from ..simulation import simulate
from ..systems.porthamiltonian import PortHamiltonianSystem

__all__ = ["LawModel", "law_model", "support_penalty", "SUPPORT_PENALTY"]

#: The input change off a law's support (the observation tail) is held at zero in a solve by
#: this penalty relative to the largest trapezoid weight: 1e-8 of it survives, below any
#: tolerance, and the result is then projected.
SUPPORT_PENALTY = 1e8


def support_penalty(grid: TimeGrid, m: int, support: int | None) -> sp.spmatrix | None:
    """The diagonal penalty on the input off the first ``support`` nodes (None: no support)."""
    if support is None or support >= grid.n_nodes:
        return None
    off = np.zeros((grid.n_nodes, m))
    off[support:] = SUPPORT_PENALTY * float(np.max(grid.weights))
    return sp.diags(off.ravel())


class LawModel:
    """A model as a model-based law uses it: sizes, a default start and the linearisation.

    Parameters
    ----------
    model : PortHamiltonianSystem or MujocoModel
    x0 : array_like (n,), optional
        The start when a trial reports none (the model's own ``x0``, else zeros).

    Attributes
    ----------
    model : the wrapped model
    n_inputs, n_states : int
        Its channels and the size of the state a trial reports.
    x0 : ndarray (n_states,)

    Examples
    --------
    >>> grid = philc.TimeGrid(L=1.0, dt=0.01)
    >>> model = law_model(philc.mass_spring_damper(1.0, 4.0, 3.0))
    >>> jac = model.jacobians(grid, grid.zeros(1), None)
    >>> jac.A.shape, model.n_states
    ((100, 2, 2), 2)
    """

    def __init__(self, model: object, x0: object | None = None) -> None:
        from ..plants.mujoco_model import MujocoModel  # no MuJoCo import until one is made

        if not isinstance(model, (PortHamiltonianSystem, MujocoModel)):
            raise InvalidArgumentError(
                "`model` must be a PortHamiltonianSystem or a philc.plants.MujocoModel; got "
                f"{type(model).__name__}"
            )
        self.model = model
        self.n_inputs = int(model.n_inputs)
        self.n_states = int(model.n_states)
        default = getattr(model, "x0", None)
        if x0 is not None:
            self.x0 = v.finite_array("x0", x0, (self.n_states,))
        elif default is not None:
            self.x0 = np.asarray(default, dtype=float).copy()
        else:
            self.x0 = np.zeros(self.n_states)

    @property
    def is_mujoco(self) -> bool:
        return not isinstance(self.model, PortHamiltonianSystem)

    def check_channels(self, u: np.ndarray) -> None:
        """The model must have one input per channel of the law's input."""
        if self.n_inputs != u.shape[1]:
            raise InvalidArgumentError(
                f"`model` has {self.n_inputs} inputs but `u0` has {u.shape[1]} channels"
            )

    def measured_start(self, trial: object) -> np.ndarray | None:
        """The trial's measured first state if it reports one of the model's size, else None."""
        x = getattr(trial, "x", None)
        if x is None or np.shape(x)[-1:] != (self.n_states,):
            return None
        return np.array(x[0], dtype=float)

    def start(self, trial: object) -> np.ndarray:
        """The trial's measured first state (:meth:`measured_start`), else :attr:`x0`."""
        x = self.measured_start(trial)
        return self.x0 if x is None else x

    def offset(self, trial: object, reference: np.ndarray | None = None) -> np.ndarray | None:
        r"""The trial's first state less ``reference`` (:attr:`x0` if None), as a change of the
        linearisation's first state (:meth:`StepJacobians.jvp`'s ``dx0``); None when the trial
        reports no state."""
        x = self.measured_start(trial)
        if x is None:
            return None
        ref = self.x0 if reference is None else reference
        if self.is_mujoco:
            return self.model.offset(x, ref)  # type: ignore[union-attr]
        return x - ref

    def jacobians(
        self,
        grid: TimeGrid,
        u: np.ndarray,
        x0: np.ndarray | None,
        states: np.ndarray | None = None,
    ) -> StepJacobians:
        r"""The step Jacobians along the trial under ``u``: at the measured node ``states``
        where given, else along the model's own trajectory from ``x0`` (:attr:`x0` if None)."""
        start = self.x0 if x0 is None else x0
        if self.is_mujoco:
            return self.model.jacobians(grid, u, start, states)  # type: ignore[union-attr]
        system = cast(PortHamiltonianSystem, self.model)
        x = states if states is not None else simulate(system, grid, u, start).x
        return linearize.step_jacobians(system, grid, x, u)


def law_model(model: object, x0: object | None = None) -> LawModel:
    """``model`` as a :class:`LawModel` (unchanged if it already is one).

    Examples
    --------
    >>> law_model(philc.mass_spring_damper(1.0, 4.0, 3.0)).n_inputs
    1
    """
    return model if isinstance(model, LawModel) else LawModel(model, x0)

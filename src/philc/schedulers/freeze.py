"""The freeze step: once learning stops, repeat the learned input with no probes and no tail."""

from __future__ import annotations

from .. import _validate as v
from ..costs import Cost
from ..laws.fixed import FixedInputLaw
from ..plants.base import Plant
from ._drive import OnRecord, drive
from .history import History
from .step import Repetitive

__all__ = ["run_frozen"]


def run_frozen(
    plant: Plant,
    u: object,
    cost: Cost,
    periods: int,
    b: float,
    max_wait: float = 20.0,
    *,
    rest_point: object | None = None,
    on_record: OnRecord | None = None,
) -> History:
    r"""Apply the learned input ``u`` on the period grid for ``periods`` periods (repetitive waits).

    ``u`` may come from a law with an observation tail: only its first ``plant.grid.n_nodes``
    nodes are used. When the learned motion ends inside the ball, every :math:`\Delta t(i) = 0`
    and the scheme is plain repetitive control with period exactly L.

    Examples
    --------
    >>> grid = TimeGrid(L=2.0, dt=0.01)
    >>> cost = Cost(Tracking(0.25 * np.sin(np.pi * grid.t / 2.0)[:, None] ** 2))  # rest to rest
    >>> plant = SimulatedPlant(mass_spring_damper(1.0, 4.0, 3.0), grid)
    >>> learned = run_repetitive(plant, VariationalSymmetryLaw(cost, grid, 20.0), cost, 30, b=0.01)
    >>> frozen = run_frozen(plant, learned.final_input, cost, periods=3, b=0.01)
    >>> frozen.kinds, f"{frozen.nominal_costs[-1]:.3g}"
    (['nominal', 'nominal', 'nominal'], '3.85e-05')
    """
    ua = v.finite_array("u", u, (None, None))[: plant.grid.n_nodes]
    ua = plant.grid.check("u", ua, plant.n_inputs)
    law = FixedInputLaw(cost, plant.grid)
    return drive(
        plant,
        law,
        cost,
        periods,
        Repetitive(b, max_wait, rest_point),  # type: ignore[arg-type]
        state=law.init(ua),
        on_record=on_record,
        divergence_factor=float("inf"),
    )

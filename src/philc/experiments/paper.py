"""The paper's two problems as data: a :class:`Problem` bundles plant, cost, law and schedule.

Defaults are those of NOTES.md (the paper leaves them unstated); every one can be overridden.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from .. import _validate as v
from ..costs import Cost, InputEnergy, TimeSymmetry, Tracking, ViaPoints
from ..errors import InvalidArgumentError
from ..laws.gradient import VariationalSymmetryLaw
from ..plants.simulated import SimulatedPlant
from ..schedulers import History, run_ilc, run_repetitive
from ..schedulers._drive import OnRecord
from ..signals import TimeGrid
from ..systems.arm import TwoLinkArm
from .references import tracking_reference

__all__ = ["Problem", "tracking_problem", "optimal_problem"]


@dataclass(frozen=True)
class Problem:
    """A learning problem on the two-link arm: everything needed to run it.

    Attributes
    ----------
    name : str
    arm : TwoLinkArm
    grid : TimeGrid
    cost : Cost
    gain : float
        Learning gain K.
    eps : float
        Probe scale.
    b : float
        Ball radius of the waiting step.
    max_wait : float
        Longest wait [s].
    periods : int
        Default number of periods.
    scheduler : {"repetitive", "ilc"}
    x0 : ndarray (4,)
        Initial (stationary) state.
    """

    name: str
    arm: TwoLinkArm
    grid: TimeGrid
    cost: Cost
    gain: float
    eps: float
    b: float
    max_wait: float = 20.0
    periods: int = 200
    scheduler: Literal["repetitive", "ilc"] = "repetitive"
    x0: np.ndarray = field(default_factory=lambda: np.zeros(4))

    def __post_init__(self) -> None:
        v.nonnegative("gain", self.gain)
        v.positive("eps", self.eps)
        v.positive("b", self.b)
        v.positive("max_wait", self.max_wait)
        v.positive_int("periods", self.periods)
        if self.scheduler not in ("repetitive", "ilc"):
            raise InvalidArgumentError(
                f"`scheduler` must be 'repetitive' or 'ilc'; got {self.scheduler!r}"
            )

    def with_(self, **changes: object) -> Problem:
        """A copy with some fields changed."""
        return replace(self, **changes)

    def plant(self) -> SimulatedPlant:
        """A fresh simulated plant at x0."""
        return SimulatedPlant(self.arm.closed_loop(), self.grid, self.x0)

    def law(self, u0: np.ndarray | None = None) -> VariationalSymmetryLaw:
        """A fresh paper law starting from ``u0`` (zero by default)."""
        u = self.grid.zeros(2) if u0 is None else u0
        return VariationalSymmetryLaw(self.cost, self.grid, u, self.gain, self.eps)

    def run(self, periods: int | None = None, on_record: OnRecord | None = None) -> History:
        """Run the problem with the paper's law on a fresh simulated plant."""
        n = self.periods if periods is None else periods
        plant, law = self.plant(), self.law()
        if self.scheduler == "ilc":
            return run_ilc(plant, law, self.cost, n, self.x0, on_record=on_record)
        return run_repetitive(plant, law, self.cost, n, self.b, self.max_wait, on_record=on_record)


def tracking_problem(
    *,
    variant: str = "continuous",
    L: float = 4.0,
    dt: float = 1e-3,
    gain: float = 120.0,
    eps: float = 1.0,
    b: float = 0.05,
    arm: TwoLinkArm | None = None,
    periods: int = 200,
) -> Problem:
    """Section IV.A: track (theta1_d, theta2_d) with law (9) (cost (8), eps = 1)."""
    grid = TimeGrid(L, dt)
    yd = tracking_reference(grid.t, L, variant)
    return Problem(
        f"tracking ({variant})",
        arm or TwoLinkArm(),
        grid,
        Cost(Tracking(yd)),
        gain,
        eps,
        b,
        periods=periods,
    )


def optimal_problem(
    *,
    L: float = 4.0,
    dt: float = 1e-3,
    via_point: tuple[float, float] = (1.0, 1.0),
    half_width: float = 0.1,
    kd: float = 100.0,
    kt: float = 10.0,
    ku: float = 1e-3,
    gain: float = 2.0,
    eps: float = 0.1,
    b: float = 0.02,
    arm: TwoLinkArm | None = None,
    periods: int = 100,
) -> Problem:
    """Section IV.B: via-points (0,0) at t = 0 and L, ``via_point`` at L/2; cost (10), law (12)."""
    grid = TimeGrid(L, dt)
    values = np.array([[0.0, 0.0], list(via_point), [0.0, 0.0]])
    cost = Cost(
        ViaPoints.from_points(grid, [0.0, L / 2, L], values, half_width, kd),
        TimeSymmetry(kt),
        InputEnergy(ku),
    )
    return Problem(
        "optimal control", arm or TwoLinkArm(), grid, cost, gain, eps, b, periods=periods
    )

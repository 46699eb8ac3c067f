"""Build what a spec describes: grid, cost, plant, law, schedule (the only reader of a spec's
kinds besides validation)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .._structural import enabled
from ..costs import Cost
from ..errors import InvalidArgumentError
from ..laws.base import Law
from ..laws.state import LawState
from ..plants.delay import DelayedPlant
from ..plants.noise import NoisyPlant
from ..safety import SafePlant, Safety
from ..schedulers.step import Repetitive, Reset
from ..signals import TimeGrid
from ..simulation import trial_backend
from ..systems.porthamiltonian import PortHamiltonianSystem
from ..tail import ObservationTail, extend
from .kinds import COSTS, LAWS, PLANTS, LawContext
from .plant_kinds import simulated_plant
from .run import RunSpec
from .tables import FEEDBACK_KEYS

__all__ = ["Setup", "build"]

#: JAX models by their table, so that runs of one plant in a process (the points of a sweep
#: that differ in their law, a resume, a law's ``[law.model]``) share the model and every
#: program compiled for it; a table's values are all a model is built from.
_SYSTEMS: dict[str, PortHamiltonianSystem] = {}
MAX_SYSTEMS = 16


@dataclass(frozen=True, eq=False)
class Setup:
    """Everything a run needs, built from a :class:`RunSpec`.

    ``grid`` and ``cost`` are those of one period [0, L]; with an observation tail the trials
    run on ``run_grid`` with ``run_cost`` and the law's updates are zero beyond ``support``.

    Examples
    --------
    >>> setup = build(philc.RunSpec.from_dict({"name": "s", "grid": {"dt": 0.01}, "cost": {"tracking": {}}}))
    >>> setup.grid.n_nodes, type(setup.plant()).__name__, type(setup.law()).__name__
    (401, 'SimulatedPlant', 'VariationalSymmetryLaw')
    """

    spec: RunSpec
    #: The rest point of a black-box plant, when known (stored in run.json at a run's start):
    #: reading a run back then needs no plant — no connection to a device to print a status.
    known_rest: tuple[float, ...] | None = None

    # -- the problem ----------------------------------------------------------------------
    @cached_property
    def grid(self) -> TimeGrid:
        return TimeGrid(self.spec.grid["L"], self.spec.grid["dt"])

    @property
    def n_channels(self) -> int:
        return self.spec.n_channels

    @cached_property
    def cost(self) -> Cost:
        m = self.n_channels
        terms = []
        for t in self.spec.cost:
            kind = COSTS[t.kind]
            # terms that may be written relative to the rest point get its output
            extra = {"y_rest": self.y_rest} if kind.relative else {}
            terms.append(kind.make(t.values(), self.grid, m, **extra))
        return Cost(*terms)

    @cached_property
    def rest_point(self) -> np.ndarray:
        r"""The closed loop's rest point :math:`x_*`: ``[scheduler] rest_point`` when given,
        else :attr:`equilibrium`."""
        given = self.spec.scheduler.get("rest_point")
        return self.equilibrium if given is None else np.asarray(given, dtype=float)

    @cached_property
    def equilibrium(self) -> np.ndarray:
        """Where the closed loop rests: the JAX model's equilibrium
        (:func:`~philc.systems.equilibrium`, Newton from the setpoint), else the plant's own
        (MuJoCo solves it from its forces)."""
        if self.system is None:
            if self.known_rest is not None:
                return np.asarray(self.known_rest, dtype=float)
            return np.asarray(self._probe.rest_point, dtype=float)
        from ..systems.equilibria import equilibrium

        guess = np.zeros(2 * self.n_channels)
        setpoint = self.spec.feedback.get("setpoint")
        if setpoint is not None:
            guess[: self.n_channels] = setpoint
        return equilibrium(self.system, guess)

    @cached_property
    def x0(self) -> np.ndarray:
        """The initial state: ``[plant] x0`` when given, else the rest point."""
        x0 = self.spec.plant.get("x0")
        return self.rest_point.copy() if x0 is None else np.asarray(x0, dtype=float)

    @cached_property
    def y_rest(self) -> np.ndarray:
        """The output at the rest point (the tail's default target)."""
        if self.system is not None:
            return self.system.output_at(self.rest_point, np.zeros(self.n_channels))
        return self.rest_point[: self.n_channels].copy()

    @property
    def joint_limits(self) -> np.ndarray | None:
        """Joint ranges (n, 2), ±inf where unlimited; None when the plant declares none."""
        p = self.spec.plant.values()
        limits = PLANTS[p["model"]].limits
        if limits is not None:
            lim = limits(p)
            return None if lim is None else np.asarray(lim, dtype=float)
        if PLANTS[p["model"]].plant is not None:
            return getattr(self._probe, "joint_limits", None)
        return None

    @cached_property
    def _tail(self) -> tuple[TimeGrid, Cost, int | None]:
        t = self.spec.tail
        if t is None:
            return self.grid, self.cost, None
        y_rest = t.get("y_rest")
        target = tuple(self.y_rest.tolist()) if y_rest is None else tuple(y_rest)
        tail = ObservationTail(t["T"], t["w"], target)
        return extend(self.cost, self.grid, tail)

    @property
    def run_grid(self) -> TimeGrid:
        """The grid of one learning trial (extended by the tail, if any)."""
        return self._tail[0]

    @property
    def run_cost(self) -> Cost:
        """The cost of one learning trial (with the tail term, if any)."""
        return self._tail[1]

    @property
    def support(self) -> int | None:
        """With the tail: the nodes of [0, L]."""
        return self._tail[2]

    # -- models ---------------------------------------------------------------------------
    def _system(self, table: dict) -> PortHamiltonianSystem | None:
        kind = PLANTS[table["model"]]
        make = kind.system
        if make is None:
            return None
        key = json.dumps(table, sort_keys=True, default=repr)
        system = _SYSTEMS.pop(key, None) if enabled() else None
        if system is None:
            system = make(table, {k: table.get(k) for k in FEEDBACK_KEYS})
        if enabled():
            _SYSTEMS[key] = system  # most recently used last
            while len(_SYSTEMS) > MAX_SYSTEMS:
                _SYSTEMS.pop(next(iter(_SYSTEMS)))
        return system

    @cached_property
    def system(self) -> PortHamiltonianSystem | None:
        """The plant's closed-loop JAX model (None for a black-box plant such as MuJoCo)."""
        p = self.spec.plant.values()
        return self._system({**p, **self.spec.feedback.values()})

    @cached_property
    def model(self):  # noqa: ANN201 - a PortHamiltonianSystem, a MujocoModel or None
        """The closed-loop model of a model-based law (``[law.model]``): a JAX system, or the
        MJCF as a :class:`philc.plants.MujocoModel`; None for a model-free law."""
        table = self.spec.law.get("model")
        if table is None:
            return None
        make = PLANTS[table["model"]].law_model
        if make is not None:
            return make(table, {k: table.get(k) for k in FEEDBACK_KEYS}, self.run_grid)
        return self._system(table)

    @property
    def trials(self) -> str:
        """How a simulated plant's trials are computed (:func:`philc.simulation.trial_backend`:
        ``"C"`` or ``"XLA: <why>"``); ``"black box"`` for MuJoCo or a callback."""
        return "black box" if self.system is None else trial_backend(self.system)

    @property
    def arm(self):  # noqa: ANN201 - the TwoLinkArm of a two-link-arm plant, else None
        p = self.spec.plant.to_dict()
        make = PLANTS[p["model"]].arm
        return None if make is None else make(p, self.spec.feedback.values())

    # -- fresh objects --------------------------------------------------------------------
    @cached_property
    def _probe(self):  # noqa: ANN202 - a black-box plant, built once
        # what a black box knows about itself (rest point, joint limits), asked before the tail
        # (and so the run grid) exists: one plant on the period's grid, not one per question
        return self._make_plant(None, None, self.grid)

    def _make_plant(
        self, x0: np.ndarray | None, rest: np.ndarray | None, grid: TimeGrid | None = None
    ):  # noqa: ANN202
        # grid: the run grid, or (to find a black box's rest point before the tail exists)
        # the period's
        p = self.spec.plant.values()
        make = PLANTS[p["model"]].plant
        grid = grid or self.run_grid
        if PLANTS[p["model"]].device:
            from ..plants.realtime import RealtimeDevice

            d = self.spec.device.values()  # type: ignore[union-attr]
            return RealtimeDevice(self.device, grid, self.n_channels, rest_point=rest, **d)
        if make is None:
            return simulated_plant(self.system, grid, x0, rest)
        return make(p, self.spec.feedback.values(), grid, x0, rest)

    @cached_property
    def device(self):  # noqa: ANN201 - the user's device object
        """The device of ``[plant] model = "device"``, made once by its factory."""
        from .device_kind import load_factory

        p = self.spec.plant.values()
        return load_factory(p["factory"])(**(p.get("args") or {}))

    def close(self) -> None:
        """Close the device, if one was made (a simulated plant needs nothing)."""
        device = self.__dict__.get("device")
        close = getattr(device, "close", None)
        if callable(close):
            close()

    def plant(self):  # noqa: ANN201 - a Plant
        """A fresh plant at x0 on the run grid (with an input delay if ``[plant] input_delay``,
        measurement noise if ``[noise]``)."""
        plant = self._make_plant(self.x0, self.rest_point)
        delay = float(self.spec.plant.values().get("input_delay", 0.0))
        if delay > 0:
            plant = DelayedPlant(plant, delay)
        n = self.spec.noise
        if n is not None and any(
            np.any(np.asarray(n.get(k, 0.0)) > 0) for k in ("std", "resolution", "input_std")
        ):
            plant = NoisyPlant(
                plant,
                n["std"],
                n["seed"],
                resolution=n.get("resolution", 0.0),
                input_std=n.get("input_std", 0.0),
            )
        safety = self.safety(plant)
        if safety is not None:
            plant = SafePlant(plant, safety)
        return plant

    def safety(self, plant: object | None = None) -> Safety | None:
        """The ``[safety]`` envelope (None without the table); the output envelope defaults to
        the plant's joint ranges shrunk by ``y_margin`` of their width at both ends."""
        s = self.spec.safety
        if s is None:
            return None
        lo, hi = s.get("y_lower"), s.get("y_upper")
        ranges = getattr(plant, "joint_limits", None) if plant is not None else None
        if ranges is not None and (lo is None or hi is None):
            ranges = np.asarray(ranges, dtype=float)
            width = ranges[:, 1] - ranges[:, 0]
            margin = np.where(np.isfinite(width), s["y_margin"] * width, 0.0)
            if lo is None and np.any(np.isfinite(ranges[:, 0])):
                lo = np.where(np.isfinite(ranges[:, 0]), ranges[:, 0] + margin, -np.inf)
            if hi is None and np.any(np.isfinite(ranges[:, 1])):
                hi = np.where(np.isfinite(ranges[:, 1]), ranges[:, 1] - margin, np.inf)
        return Safety(
            u_max=s.get("u_max"), u_rate=s.get("u_rate"), step=s.get("step"), y_lower=lo, y_upper=hi
        )

    def law(self) -> Law:
        """The law the spec describes (immutable; start it with :meth:`initial_state`)."""
        spec = self.spec.law
        ctx = LawContext(
            self.run_cost, self.run_grid, self.support, self.model, self.x0, self.n_channels
        )
        law = LAWS[spec.kind].make(spec.values(), ctx)
        if not isinstance(law, Law):
            raise InvalidArgumentError(
                f"the builder of law {spec.kind!r} returned {type(law).__name__}, not a philc Law"
            )
        step = None if self.spec.safety is None else self.spec.safety.get("step")
        return law if step is None else law.with_step_limit(step)

    def initial_state(self, law: Law | None = None) -> LawState:
        """The law's state before the first trial (zero input)."""
        law = law or self.law()
        return law.init(self.run_grid.zeros(self.n_channels))

    def schedule(self) -> Repetitive | Reset:
        """What happens between trials."""
        s = self.spec.scheduler
        if s.kind == "repetitive":
            return Repetitive(
                s["b"], s["max_wait"], tuple(self.rest_point.tolist()), s.get("b_stalled")
            )
        return Reset(None)


def build(spec: RunSpec, rest_point: object | None = None) -> Setup:
    """The :class:`Setup` of a spec (objects are built on first use); ``rest_point``: a
    black-box plant's rest point when already known (:attr:`Setup.known_rest`).

    Examples
    --------
    >>> spec = philc.RunSpec.from_dict({"name": "s", "grid": {"dt": 0.01}, "cost": {"tracking": {}}})
    >>> setup = build(spec)                       # plant, cost, law and schedule, built on first use
    >>> np.round(setup.x0, 12), type(setup.schedule()).__name__
    (array([0., 0., 0., 0.]), 'Repetitive')
    """
    if not isinstance(spec, RunSpec):
        raise InvalidArgumentError(f"`spec` must be a RunSpec; got {type(spec).__name__}")
    known = (
        None if rest_point is None else tuple(float(x) for x in np.ravel(np.asarray(rest_point)))
    )
    return Setup(spec, known)

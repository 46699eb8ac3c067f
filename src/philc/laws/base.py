r"""The contract every learning law follows: immutable parameters, explicit state.

A law is a pure function of its state. The driver (a scheduler, :func:`philc.step`, or a person
at a test rig) threads the state through it::

    state = law.init(u0)                       # LawState: input, stage, memory, counters
    while not done:
        request = law.request(state)           # Request(u, kind): what to run next
        trial = plant.run(request.u)           # or: apply request.u on the rig, measure y
        state, outcome = law.update(state, trial)   # Outcome(kind, updated): what it was

``request`` never changes anything, so asking twice gives the same input bit for bit; ``update``
returns a new state and leaves the old one intact. The state is a :class:`LawState`, stored with
every trial of a run, so a run resumes from it without replaying its history.

Writing a law is one subclass: implement :meth:`Law.request` and :meth:`Law.update` (and
:meth:`Law.initial_data` if the law keeps entries of its own). See the README's worked example.
"""

from __future__ import annotations

from abc import ABCMeta, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from .. import _validate as v
from ..errors import InvalidArgumentError
from ..noise_level import noise_std
from .state import LawState

__all__ = ["Request", "Outcome", "Law", "GainSchedule", "as_gain", "LawState"]


@dataclass(frozen=True)
class Request:
    """The input a law asks to be applied next, and what kind of trial it is.

    ``kind`` is "nominal" (the current input), "probe" (an extra experiment that measures a
    gradient) or "candidate" (a trial input the law may still reject).

    Examples
    --------
    >>> request = Request(np.zeros((101, 2)), "nominal")
    >>> request.kind, request.u.shape
    ('nominal', (101, 2))
    """

    u: np.ndarray
    kind: str


@dataclass(frozen=True)
class Outcome:
    """What a trial turned out to be, known once the law has seen it.

    Attributes
    ----------
    kind : str
        "nominal", "probe", "rejected" (a candidate whose cost rose) or "unsafe" (a trial
        that left the output envelope, :meth:`Law.unsafe`).
    updated : bool
        Whether the law's nominal input changed with this trial.
    info : mapping
        Diagnostics of the update (e.g. CG iterations of norm-optimal ILC).

    Examples
    --------
    >>> outcome = Outcome("probe", updated=True)
    >>> outcome.kind, outcome.updated
    ('probe', True)
    """

    kind: str
    updated: bool = False
    info: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))


class GainSchedule:
    r"""A learning gain K(i) >= 0: a constant, one value per channel, or a schedule i -> K.

    Parameters
    ----------
    gain : float, array_like (m,), or callable
        A scalar, a per-channel vector, or ``gain(i)`` returning either for update i
        (i = 0, 1, ...).
    n_channels : int, optional
        m, to check per-channel gains at once; otherwise they are checked against the
        signal they scale.
    decay : float
        :math:`K(i) = K / (1 + i)^{decay}` for a constant K (0: constant).

    Examples
    --------
    >>> K = GainSchedule(120.0, decay=0.5)      # K(i) = 120 / (1 + i)^0.5
    >>> [round(float(K(i)), 3) for i in range(4)]
    [120.0, 84.853, 69.282, 60.0]
    """

    def __init__(
        self,
        gain: float | object | Callable[[int], object],
        n_channels: int | None = None,
        decay: float = 0.0,
    ) -> None:
        self.n_channels = None if n_channels is None else v.positive_int("n_channels", n_channels)
        self.decay = v.nonnegative("gain_decay", decay)
        if callable(gain):
            self._fn: Callable[[int], object] | None = gain
            self._const = None
        else:
            self._fn = None
            self._const = self._check(gain, None, self.n_channels)

    def _check(self, value: object, i: int | None, m: int | None) -> np.ndarray:
        where = "`gain`" if i is None else f"`gain({i})`"
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidArgumentError(
                f"{where} must be a number or an array; got {value!r}"
            ) from None
        if arr.ndim == 1 and arr.size == 1:
            arr = arr.reshape(())
        if arr.ndim > 1 or (arr.ndim == 1 and m is not None and arr.shape != (m,)):
            raise InvalidArgumentError(
                f"{where} must be a scalar or one value per channel ({m}); got shape {arr.shape}"
            )
        if not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise InvalidArgumentError(
                f"{where} must be finite and non-negative; got {arr.tolist()}"
            )
        return arr

    def __call__(self, i: int, n_channels: int | None = None) -> np.ndarray:
        """K(i) as a scalar array or a (m,) array, broadcastable against (N + 1, m) signals."""
        m = n_channels or self.n_channels
        if self._fn is not None:
            return self._check(self._fn(i), i, m)
        k = self._const
        if m is not None and k.ndim == 1 and k.shape != (m,):  # type: ignore[union-attr]
            self._check(k, None, m)
        return k if self.decay == 0.0 else k / (1.0 + i) ** self.decay  # type: ignore[return-value]


def as_gain(gain: object, n_channels: int | None = None) -> GainSchedule:
    """Return ``gain`` as a :class:`GainSchedule` (unchanged if it already is one).

    Examples
    --------
    >>> K = as_gain([120.0, 60.0])        # one gain per channel
    >>> K(0)
    array([120.,  60.])
    """
    return gain if isinstance(gain, GainSchedule) else GainSchedule(gain, n_channels)


class _Immutable(ABCMeta):
    """Freeze a law's attributes once its ``__init__`` has run."""

    def __call__(cls, *args: Any, **kwargs: Any) -> Any:
        obj = super().__call__(*args, **kwargs)
        object.__setattr__(obj, "_frozen", True)
        return obj


class Law(metaclass=_Immutable):
    """Base class of every learning law (immutable parameters, explicit :class:`LawState`).

    Parameters
    ----------
    cost : Cost
        The cost whose gradient the law descends.
    grid : TimeGrid
        The grid of one trial.
    bounds : (lower, upper), optional
        Box limits on the input, each a scalar or one value per channel; every updated
        nominal input is projected onto the box (a projected-gradient step). Probe inputs are
        not projected, so that the measured gradient stays unbiased.
    support : int, optional
        Only the first ``support`` nodes of the input may be nonzero (the observation tail,
        :mod:`philc.tail`): updates are projected onto that subspace.

    Notes
    -----
    Subclasses implement :meth:`request` and :meth:`update`, and may override
    :meth:`initial_data` and :attr:`trials_per_update`. They set their parameters in
    ``__init__`` (after calling ``super().__init__``); afterwards the object is read-only.

    Examples
    --------
    >>> grid = TimeGrid(L=1.0, dt=0.01)
    >>> law = VariationalSymmetryLaw(Cost(Tracking(np.ones((grid.n_nodes, 2)))), grid, gain=10.0)
    >>> isinstance(law, Law), law.trials_per_update
    (True, 2)
    >>> state = law.init(grid.zeros(2))
    >>> law.request(state).kind
    'nominal'
    """

    #: Trials one update takes (for tables and progress; a law with rejections may take more).
    trials_per_update: int = 1
    #: Trust region of the updates, ‖Δū‖∞ ≤ max_step (None: none; :meth:`with_step_limit`).
    max_step: float | None = None
    #: Whether the law's probe trials scale by :meth:`probe_scale` (an unsafe probe is halved).
    scales_probe: bool = False
    #: Its name as ``[law] kind`` in a run description (None: a law registered under the name
    #: given to :func:`philc.config.register_law`).
    config_kind: ClassVar[str | None] = None
    #: Its ``[law]`` keys (:class:`philc.params.Param`), declared once, here: the run
    #: description's schema, checks and ``docs/config.md`` come from them. Empty: every
    #: constructor parameter after ``cost, grid`` is a key (:func:`philc.config.register_law`).
    config_params: ClassVar[Mapping[str, Any]] = MappingProxyType({})

    @classmethod
    def from_config(cls, params: dict, context: Any) -> Law:
        """The law of a validated ``[law]`` table ``params`` in ``context`` (a
        :class:`philc.config.LawContext`: cost, grid, support, model, x0).

        This default passes every key that names a constructor parameter as that keyword
        (``bounds`` as a box; the table's ``kind`` and ``model`` are not parameters), and the
        context's ``support`` where the constructor takes one; a law whose keys differ from
        its constructor's parameters overrides it.

        Raises
        ------
        InvalidArgumentError
            With the observation tail (a ``support``) for a law that cannot take one.
        """
        import inspect

        accepted = inspect.signature(cls.__init__).parameters
        kwargs = {k: v for k, v in params.items() if k in accepted and k not in ("cost", "grid")}
        if kwargs.get("bounds") is not None:
            kwargs["bounds"] = tuple(kwargs["bounds"])
        if "support" in accepted:
            kwargs["support"] = context.support
        elif context.support is not None:
            raise InvalidArgumentError(
                f"{cls.__name__} does not take `support`: it cannot learn with [tail]"
            )
        return cls(context.cost, context.grid, **kwargs)

    def __init__(
        self,
        cost: object,
        grid: object,
        *,
        bounds: tuple | None = None,
        support: int | None = None,
    ) -> None:
        from ..costs import Cost
        from ..signals import TimeGrid

        if not isinstance(cost, Cost):
            raise InvalidArgumentError(f"`cost` must be a philc Cost; got {type(cost).__name__}")
        if not isinstance(grid, TimeGrid):
            raise InvalidArgumentError(f"`grid` must be a TimeGrid; got {type(grid).__name__}")
        self.cost = cost
        self.grid = grid
        self.support = None
        if support is not None:
            self.support = v.positive_int("support", support)
            if self.support > grid.n_nodes:
                raise InvalidArgumentError(
                    f"`support` must be at most the grid's {grid.n_nodes} nodes; got {support}"
                )
        self.bounds = None
        if bounds is not None:
            try:
                lo, hi = bounds
                lo = np.asarray(lo, dtype=float)
                hi = np.asarray(hi, dtype=float)
            except (TypeError, ValueError):
                raise InvalidArgumentError(
                    f"`bounds` must be a pair (lower, upper) of numbers or per-channel lists; "
                    f"got {bounds!r}"
                ) from None
            if lo.ndim > 1 or hi.ndim > 1 or np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
                raise InvalidArgumentError(f"`bounds` must be scalars or vectors; got {bounds!r}")
            self.bounds = (lo, hi)

    def __setattr__(self, name: str, value: Any) -> None:
        if getattr(self, "_frozen", False):
            raise AttributeError(
                f"{type(self).__name__} is immutable (its parameters are fixed at construction; "
                f"the changing part is the LawState)"
            )
        object.__setattr__(self, name, value)

    # -- the contract ---------------------------------------------------------------------
    def init(self, u0: object) -> LawState:
        """The state before the first trial, with nominal input ``u0`` (N + 1, m)."""
        u = v.finite_array("u0", u0, (self.grid.n_nodes, None))
        if u.shape[1] < 1:
            raise InvalidArgumentError("`u0` must have at least one channel; got shape (N+1, 0)")
        if self.bounds is not None:
            m = u.shape[1]
            lo, hi = (
                np.broadcast_to(b, (m,)) if b.ndim == 0 or b.size == m else None
                for b in self.bounds
            )
            if lo is None or hi is None:
                raise InvalidArgumentError(
                    f"`bounds` must be scalars or have one value per channel ({m}) of `u0`; "
                    f"got {[b.tolist() for b in self.bounds]}"
                )
            if np.any(lo > hi):
                raise InvalidArgumentError(
                    f"`bounds` must have lower <= upper; got {lo.tolist()}, {hi.tolist()}"
                )
        u = self.project(u)
        return LawState(u, data=self.initial_data(u))

    def initial_data(self, u0: np.ndarray) -> dict[str, Any]:
        """The law's own state entries before the first trial (none by default)."""
        return {}

    @abstractmethod
    def request(self, state: LawState) -> Request:
        """The input to apply next (pure: the state is not changed)."""

    @abstractmethod
    def update(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        """Take the measured ``trial`` (anything with ``.y``) of the requested input."""

    # -- helpers for subclasses -----------------------------------------------------------
    def project(self, u: np.ndarray) -> np.ndarray:
        """Project onto the input box and the support (identity without either)."""
        if self.bounds is not None:
            u = np.clip(u, self.bounds[0], self.bounds[1])
        if self.support is not None and self.support < u.shape[0]:
            u = u.copy()
            u[self.support :] = 0.0
        return u

    def measured(self, state: LawState, trial: object) -> np.ndarray:
        """The trial's output ``y``, checked against the input's shape."""
        y = getattr(trial, "y", None)
        if y is None:
            raise InvalidArgumentError(
                f"`trial` must have a `.y` output signal; got {type(trial).__name__}"
            )
        return v.finite_array("trial.y", y, state.u.shape)

    def noise_of(self, trial: object, y: np.ndarray) -> np.ndarray:
        """σ per channel: the driver's estimate (``trial.noise_std``), else the trial's own
        pseudo-residuals (:func:`philc.noise_level.noise_std`)."""
        given = getattr(trial, "noise_std", None)
        if given is not None:
            return np.broadcast_to(np.asarray(given, dtype=float), (y.shape[1],))
        return noise_std(y)

    def advance(
        self, state: LawState, outcome: Outcome, **changes: Any
    ) -> tuple[LawState, Outcome]:
        r"""The new state (``trials`` + 1, plus ``changes``) and the outcome, for :meth:`update`.

        A new nominal input ``u`` is held to the trust region (:meth:`step_limit`): the change
        :math:`\Delta = u - \bar u` is scaled, direction kept, to
        :math:`\|\Delta\|_\infty \le` the limit (the box and the support are convex and hold
        :math:`\bar u`, so the scaled input stays in both); the input it replaces is kept as
        ``u_before``, where :meth:`unsafe` goes back to.
        """
        if "u" in changes and not np.array_equal(changes["u"], state.u):
            u = np.asarray(changes["u"], dtype=float)
            du = u - state.u
            size, limit = float(np.max(np.abs(du))), self.step_limit(state)
            if size > limit * (1.0 + 1e-12):
                u = state.u + du * (limit / size)
            changes["u"] = u
            changes["data"] = {**changes.get("data", {}), "u_before": state.u}
        return state.evolve(trials=state.trials + 1, **changes), outcome

    # -- safety ---------------------------------------------------------------------------
    def with_step_limit(self, step: float | None) -> Law:
        r"""This law with a trust region: every update changes the nominal input by at most
        :math:`\|\Delta\bar u\|_\infty \le` ``step`` (None: no limit)."""
        import copy

        law = copy.copy(self)
        object.__setattr__(law, "max_step", None if step is None else v.positive("step", step))
        return law

    def probe_scale(self, state: LawState) -> float:
        """The factor on the law's probe, halved by each unsafe probe (1 before any)."""
        return float(state.get("probe_scale", 1.0))

    def probe_restart_data(self, state: LawState) -> dict[str, Any]:
        """State entries to reset when a probe is run again at a smaller scale (none)."""
        return {}

    def step_limit(self, state: LawState) -> float:
        """The trust region now: ``max_step``, tightened by every unsafe trial (inf: none)."""
        limit = np.inf if self.max_step is None else self.max_step
        cap = state.get("step_cap")
        return float(limit if cap is None else min(limit, cap))

    def unsafe(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        r"""Take a trial that left the output envelope (:mod:`philc.safety`): a failed step.

        An unsafe probe of a law that measures gradients by probes (``scales_probe``) halves
        the probe (``probe_scale``, kept for the rest of the run) and runs it again: the
        nominal trial before it was safe and stays measured. Otherwise the law goes back to
        the input before its last update (``u_before``; its trials were
        safe), forgets what it had measured since, and halves the trust region to
        :math:`\tfrac12\|\bar u - u_{before}\|_\infty`, so the next step is at most half the
        one that led here. Laws may refine this (L-BFGS shortens a candidate's step instead).

        Raises
        ------
        UnsafeTrialError
            When there is no earlier input (the initial input, or its probe, left the envelope).
        """
        from ..safety import UnsafeTrialError

        if state.stage == "probe" and self.scales_probe:
            scale = 0.5 * self.probe_scale(state)
            data = {**self.probe_restart_data(state), "probe_scale": scale}
            return state.evolve(trials=state.trials + 1, data=data), Outcome(
                "unsafe", info={"probe_scale": scale}
            )
        back = state.get("u_before")
        why = getattr(trial, "unsafe", None) or "the output left the envelope"
        if back is None:
            raise UnsafeTrialError(
                f"{why}, in a trial of the initial input (its {state.stage} trial): there is no "
                f"earlier safe input to go back to; start from a smaller input, use a smaller "
                f"probe (eps) or widen the envelope ([safety] y_lower/y_upper)"
            )
        back = np.asarray(back)
        cap = 0.5 * float(np.max(np.abs(state.u - back)))
        cap = min(cap, self.step_limit(state))
        data = {**self.initial_data(back), "u_before": None, "step_cap": cap}
        return state.evolve(trials=state.trials + 1, u=back, stage="nominal", data=data), Outcome(
            "unsafe", info={"step_cap": cap}
        )

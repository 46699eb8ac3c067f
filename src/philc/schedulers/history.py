"""The record of a learning run: one :class:`TrialRecord` per period."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..laws.state import LawState
from ..noise_level import NoiseAccumulator, NoiseEstimate
from ..signals import TimeGrid

__all__ = ["TrialRecord", "History"]


@dataclass(frozen=True)
class TrialRecord:
    r"""One period of a learning run.

    Attributes
    ----------
    index : int
        Period number i, from 1 (as in the paper's figures).
    kind : str
        What the trial turned out to be (:class:`~philc.laws.Outcome`): "nominal", "probe",
        "rejected" or "unsafe".
    t0 : float
        Absolute start time :math:`t_0(i)`.
    cost : float
        The cost Γ of this trial's (u, y).
    parts : dict
        The cost's terms by name.
    delta_t : float
        :math:`\Delta t(i)`, the waiting time after the period (0 for reset-based ILC).
    reached : bool
        Whether the wait ended inside the ball (True for reset-based ILC).
    u, y : ndarray (N + 1, m)
        The applied input and the measured output.
    x_start, x_end : ndarray (n,) or None
        The state at the start and at the end of the period, where observable.
    x_after : ndarray (n,) or None
        The state after the waiting step (or reset), where the next period starts.
    saturated : ndarray (m,) of int or None
        Samples at which each input channel hit its actuator limit, where the plant reports it.
    requested : str
        The kind the law asked for ("nominal", "probe", "candidate").
    iteration : int
        The law's completed updates after this trial; the nominal trials of one input share it.
    updated : bool
        Whether the law's input changed with this trial.
    law_state : LawState or None
        The law's state after this trial (what resume continues from).
    info : dict
        Diagnostics of the law's update (e.g. CG iterations).
    true_cost : float or None
        The cost of this trial's input without measurement noise (:attr:`Trial.y_true`),
        where the plant knows it (simulated noise); None otherwise.
    wait_ss, wait_n : ndarray (3, m) or None, int
        Pseudo-residual sums of the output measured during the wait
        (:func:`philc.noise_level.residual_stats`), where the plant reports it.
    clipped : ndarray (m,) of int or None
        Samples of each channel the safety envelope changed before sending (:mod:`philc.safety`).
    unsafe : str or None
        Why the trial left the output envelope (kind "unsafe"), or None.
    timing : dict or None
        A real-time device's timing of the trial and its wait (:class:`philc.RealtimeDevice`).

    Examples
    --------
    >>> grid = TimeGrid(L=2.0, dt=0.01)
    >>> cost = Cost(Tracking(0.25 * np.sin(np.pi * grid.t / 2.0)[:, None] ** 2))  # rest to rest
    >>> plant = SimulatedPlant(mass_spring_damper(1.0, 4.0, 3.0), grid)
    >>> record = run_repetitive(plant, VariationalSymmetryLaw(cost, grid, 20.0), cost, 2, b=0.01)[0]
    >>> record.index, record.kind, round(record.cost, 6), record.t0, record.u.shape
    (1, 'nominal', 0.023438, 0.0, (201, 1))
    """

    index: int
    kind: str
    t0: float
    cost: float
    parts: dict[str, float]
    delta_t: float
    reached: bool
    u: np.ndarray
    y: np.ndarray
    x_start: np.ndarray | None = None
    x_end: np.ndarray | None = None
    x_after: np.ndarray | None = None
    saturated: np.ndarray | None = None
    requested: str = ""
    iteration: int = 0
    updated: bool = False
    law_state: LawState | None = None
    info: dict = field(default_factory=dict)
    true_cost: float | None = None
    wait_ss: np.ndarray | None = None
    wait_n: int = 0
    clipped: np.ndarray | None = None
    unsafe: str | None = None
    timing: dict | None = None


@dataclass
class History:
    """All periods of a run, in order, and the law's input after the last one.

    Attributes
    ----------
    grid : TimeGrid
    records : list of TrialRecord
    final_state : LawState or None
        The law's state after the last trial.
    channels : tuple of str, optional
        Names of the output channels (for plots and tables).
    cost : Cost, optional
        The cost the trials were scored with (set by the drivers; gives :attr:`noise` its floor).
    stopped : str or None
        Why the run ended before its planned periods without an error (``stop_at_floor``).

    Examples
    --------
    >>> grid = TimeGrid(L=2.0, dt=0.01)
    >>> cost = Cost(Tracking(0.25 * np.sin(np.pi * grid.t / 2.0)[:, None] ** 2))  # rest to rest
    >>> plant = SimulatedPlant(mass_spring_damper(1.0, 4.0, 3.0), grid)
    >>> history = run_repetitive(plant, VariationalSymmetryLaw(cost, grid, 20.0), cost, 6, b=0.01)
    >>> len(history.records), history.kinds[:4], history.monotone
    (6, ['nominal', 'probe', 'nominal', 'probe'], True)
    >>> history.final_input.shape
    (201, 1)
    """

    grid: TimeGrid
    records: list[TrialRecord] = field(default_factory=list)
    final_state: LawState | None = None
    channels: tuple[str, ...] | None = None
    cost: object | None = None
    stopped: str | None = None
    _noise: NoiseAccumulator = field(default_factory=NoiseAccumulator, repr=False)

    def __post_init__(self) -> None:
        for k, r in enumerate(self.records):
            self._add_noise(r, self.records[k - 1] if k else None)

    def _add_noise(self, record: TrialRecord, prev: TrialRecord | None) -> None:
        self._noise.add_wait(record.wait_ss, record.wait_n)
        if record.kind == "unsafe":  # aborted: its output is held after the abort, not measured
            return
        self._noise.add_trial(record.y)
        if (
            prev is not None
            and prev.kind != "unsafe"
            and prev.x_start is not None
            and record.x_start is not None
            and np.array_equal(prev.u, record.u)
            and np.array_equal(prev.x_start, record.x_start)
        ):
            self._noise.add_repeat(prev.y, record.y)

    @property
    def final_input(self) -> np.ndarray | None:
        """The law's nominal input after the last trial (None before the first)."""
        if self.final_state is not None:
            return self.final_state.u.copy()
        return None

    def __len__(self) -> int:
        return len(self.records)

    def __getitem__(self, i: int) -> TrialRecord:
        return self.records[i]

    def append(self, record: TrialRecord) -> None:
        """Add one period's record."""
        prev = self.records[-1] if self.records else None
        self.records.append(record)
        self._add_noise(record, prev)

    def discard_last(self) -> TrialRecord:
        """Remove the last record (a period that could not be committed) and return it; the
        final state goes back to the one stored with the record before it."""
        record = self.records.pop()
        self._noise = NoiseAccumulator()
        for k, r in enumerate(self.records):
            self._add_noise(r, self.records[k - 1] if k else None)
        self.final_state = self.records[-1].law_state if self.records else None
        return record

    @property
    def noise(self) -> NoiseEstimate | None:
        """The measurement noise estimated from every period so far (waits preferred, see
        :mod:`philc.noise_level`), with the floor of :attr:`cost`; None before enough samples
        or without a cost."""
        if self.cost is None:
            return None
        return self._noise.estimate(self.cost, self.grid)

    @property
    def true_costs(self) -> np.ndarray:
        """The noise-free cost of each trial (nan where the plant does not know it)."""
        return np.array([np.nan if r.true_cost is None else r.true_cost for r in self.records])

    @property
    def learned(self) -> TrialRecord | None:
        """The last nominal trial: the input the law has settled on, as measured."""
        return next((r for r in reversed(self.records) if r.kind == "nominal"), None)

    @property
    def costs(self) -> np.ndarray:
        """The cost of every trial, in order."""
        return np.array([r.cost for r in self.records])

    @property
    def kinds(self) -> list[str]:
        """The kind of every trial."""
        return [r.kind for r in self.records]

    @property
    def delta_t(self) -> np.ndarray:
        r""":math:`\Delta t(i)` of every trial."""
        return np.array([r.delta_t for r in self.records])

    @property
    def nominal(self) -> list[TrialRecord]:
        """The nominal trials only."""
        return [r for r in self.records if r.kind == "nominal"]

    @property
    def nominal_costs(self) -> np.ndarray:
        """The cost of each input the law settled on: one value per update.

        The nominal trials of one input (``repeats`` > 1) share an ``iteration``; their costs
        are averaged, so that consecutive values compare updates, not repeated trials.
        """
        groups: dict[int, list[float]] = {}
        for r in self.nominal:
            groups.setdefault(r.iteration, []).append(r.cost)
        return np.array([float(np.mean(c)) if len(c) > 1 else c[0] for c in groups.values()])

    @property
    def nominal_periods(self) -> np.ndarray:
        """The period of the first nominal trial of each update (aligned with nominal_costs)."""
        seen: dict[int, int] = {}
        for r in self.nominal:
            seen.setdefault(r.iteration, r.index)
        return np.array(list(seen.values()), dtype=int)

    @property
    def final_cost(self) -> float:
        """The cost of the last nominal trial (nan if there is none)."""
        c = self.nominal_costs
        return float(c[-1]) if c.size else float("nan")

    def plot(self, title: str = "learning run", ax=None):  # noqa: ANN001, ANN201
        """Cost against period (log); returns the matplotlib Figure (drawn into ``ax`` if given)."""
        from ..plotting.figures import plot_cost

        return plot_cost(self, title, ax=ax)

    def table(self, every: int | None = None) -> str:
        """A Markdown table of the periods (every ``every``-th; all when None)."""
        step = every or 1
        lines = ["| period | kind | cost | Δt [s] | reached |", "| --- | --- | --- | --- | --- |"]
        for r in self.records[::step]:
            lines.append(
                f"| {r.index} | {r.kind} | {r.cost:.6g} | {r.delta_t:.3f} | {'yes' if r.reached else 'no'} |"
            )
        return "\n".join(lines)

    @property
    def saturated_samples(self) -> int:
        """Input samples clipped at an actuator limit, over every trial (0 for plants that
        report none)."""
        return sum(0 if r.saturated is None else int(np.sum(r.saturated)) for r in self.records)

    @property
    def monotone(self) -> bool:
        """Whether the nominal cost never increased from one update to the next."""
        c = self.nominal_costs
        return bool(np.all(np.diff(c) <= 0.0))

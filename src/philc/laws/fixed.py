"""A law that always asks for the same input: replaying a learned input with no learning."""

from __future__ import annotations

from .base import Law, LawState, Outcome, Request

__all__ = ["FixedInputLaw"]


class FixedInputLaw(Law):
    """Every trial is a nominal trial of the input given to :meth:`init`; nothing is updated.

    Used by :func:`philc.run_frozen` (the freeze step after learning) and to replay a stored
    input on a rig. Every trial counts as one iteration, so each is its own entry of
    :attr:`History.nominal_costs`.

    Examples
    --------
    >>> grid = philc.TimeGrid(L=2.0, dt=0.01)
    >>> cost = philc.Cost(philc.Tracking(0.25 * np.sin(np.pi * grid.t / 2.0)[:, None] ** 2))
    >>> plant = philc.SimulatedPlant(philc.mass_spring_damper(1.0, 4.0, 3.0), grid)
    >>> law = FixedInputLaw(cost, grid)            # repeats its input: a baseline, or replay
    >>> history = philc.run_repetitive(plant, law, cost, 3, b=0.01)
    >>> history.kinds, len(set(history.nominal_costs))
    (['nominal', 'nominal', 'nominal'], 1)
    """

    def request(self, state: LawState) -> Request:
        return Request(state.u.copy(), "nominal")

    def update(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        self.measured(state, trial)
        return self.advance(state, Outcome("nominal"), iteration=state.iteration + 1)

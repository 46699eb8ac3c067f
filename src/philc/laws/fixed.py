"""A law that always asks for the same input: replaying a learned input with no learning."""

from __future__ import annotations

from .base import Law, LawState, Outcome, Request

__all__ = ["FixedInputLaw"]


class FixedInputLaw(Law):
    """Every trial is a nominal trial of the input given to :meth:`init`; nothing is updated.

    Used by :func:`philc.run_frozen` (the freeze step after learning) and to replay a stored
    input on a rig. Every trial counts as one iteration, so each is its own entry of
    :attr:`History.nominal_costs`.
    """

    def request(self, state: LawState) -> Request:
        return Request(state.u.copy(), "nominal")

    def update(self, state: LawState, trial: object) -> tuple[LawState, Outcome]:
        self.measured(state, trial)
        return self.advance(state, Outcome("nominal"), iteration=state.iteration + 1)

r"""What stops a run from learning further: the floors it meets, and which one binds.

A measured cost is the true cost plus what the measurement adds, and a law cannot resolve an
improvement smaller than that. Estimated from the run's own trials, each in the cost's units:

* **sensor noise**: :math:`E\,\tfrac12\langle n, \Gamma_{yy} n\rangle`, the noise floor of
  :class:`philc.noise_level.NoiseEstimate` (from the waits, repeats or the trials);
* **the start state**: in the repetitive scheme every trial starts elsewhere in the ball b, so
  one input measured twice gives two costs. Where the run measured an input more than once
  (a law's restart, ``repeats``), the median of :math:`|\Gamma_1 - \Gamma_2|` over those pairs,
  less what the noise explains (:math:`\sqrt2` × the noise's spread);
* **actuator limits**: not a cost but a condition: the share of the last
  :data:`RECENT` trials whose input was clipped at the actuators (``Trial.saturated``), and
  whether the steps point into the limits (each of the last accepted inputs clipped more
  samples than the one before it); a clipped input no longer acts as the law meant, and its
  measured gradient describes the plant at its limit.

The binding floor is the largest cost floor within :data:`FACTOR` (3) of the learned cost (a
law that reaches 3 × a floor has learned what that floor lets it; the noise targets use the
same factor); failing that, actuator limits when most of the recent trials were clipped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .history import History, TrialRecord

__all__ = ["Floor", "floors", "binding_floor", "FACTOR", "RECENT"]

#: A floor binds when the learned cost is within this factor of it.
FACTOR = 3.0
#: The trials whose clipping is counted for the actuator limits.
RECENT = 10


@dataclass(frozen=True)
class Floor:
    """One floor: what it is, its size in the cost's units (None for a condition), what was
    measured, and what a user can do about it."""

    name: str
    value: float | None
    detail: str
    advice: str

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "value": self.value,
            "detail": self.detail,
            "advice": self.advice,
        }

    def sentence(self) -> str:
        """One line for a person: ``limited by <name>: <detail>; <advice>``."""
        return f"limited by {self.name}: {self.detail}; {self.advice}"


def _repeat_pairs(history: History) -> list[tuple[float, float]]:
    """Costs of the nominal trials that measured one input twice in a row of its measurements."""
    seen: dict[bytes, float] = {}
    pairs = []
    for r in history.nominal:
        if r.u is None:  # a record read without its signals (philc watch): no evidence
            continue
        key = np.asarray(r.u).tobytes()
        if key in seen:
            pairs.append((seen[key], float(r.cost)))
        seen[key] = float(r.cost)
    return pairs


def floors(history: History, b: float | None = None) -> list[Floor]:
    """The floors of the module docstring that the run's trials let one estimate."""
    out = []
    noise = history.noise
    first = history.nominal[0].cost if history.nominal else 0.0
    if noise is not None and noise.floor > 0 and not noise.negligible(first):
        std = ", ".join(f"{s:.2g}" for s in np.asarray(noise.std))
        out.append(
            Floor(
                "sensor noise",
                float(noise.floor),
                f"σ = {std} (from the {noise.source}) adds {noise.floor:.3g} to every measured cost",
                "average repeated trials ([law] repeats), filter or use a finer sensor; "
                "[scheduler] stop_at_floor ends the run there",
            )
        )
    pairs = _repeat_pairs(history)
    if pairs:
        diffs = np.array([abs(a - c) for a, c in pairs])
        mean = np.array([0.5 * (a + c) for a, c in pairs])
        explained = np.sqrt(2.0) * (noise.spread if noise is not None else 0.0)
        value = float(max(np.median(diffs) - explained, 0.0))
        share = float(np.median(diffs / np.maximum(mean, 1e-300)))
        ball = "" if b is None else f" b = {b:g}"
        out.append(
            Floor(
                f"the start-state ball{ball}",
                value,
                f"the same input measured twice differs by {100 * share:.2g} % (median of "
                f"{len(pairs)} repeats)",
                "lower [scheduler] b, or add [tail] (it pulls the state back to rest within "
                "each period)",
            )
        )
    recent = _clipped_samples(history)
    clipped = [n for n in recent if n > 0]
    if clipped:
        inward = _steps_into_the_limits(history)
        out.append(
            Floor(
                "actuator limits",
                None,
                f"{len(clipped)} of the last {len(recent)} trials were clipped at the actuators "
                f"({sum(clipped)} samples)"
                + (
                    f"; the last {inward} updates each clipped more than the input before "
                    f"(the steps point into the limits)"
                    if inward
                    else ""
                ),
                "a smaller reference (waypoints), softer PD gains, or [law] bounds inside the "
                "force range",
            )
        )
    return out


def _steps_into_the_limits(history: History) -> int:
    """How many of the last accepted inputs in a row each clipped more samples than the one
    accepted before it (0 when the last did not): learning that walks into the limits."""
    first: dict[int, TrialRecord] = {}  # each accepted input's first measurement
    for r in history.nominal:
        first.setdefault(r.iteration, r)
    counts = [
        int(np.sum(np.asarray(r.saturated))) for r in first.values() if r.saturated is not None
    ]
    tail = counts[-RECENT - 1 :]
    run = 0
    for before, after in zip(tail[:-1], tail[1:], strict=True):
        run = run + 1 if after > before else 0
    return run


def _clipped_samples(history: History) -> list[int]:
    """Clipped input samples of each of the last :data:`RECENT` trials that report them."""
    return [
        int(np.sum(np.asarray(r.saturated)))
        for r in history.records[-RECENT:]
        if r.saturated is not None
    ]


def binding_floor(history: History, b: float | None = None) -> Floor | None:
    """The floor that binds (module docstring), or None while the run is still above all."""
    learned = history.learned
    if learned is None:
        return None
    found = floors(history, b)
    near = [
        (f.value, f)
        for f in found
        if f.value is not None and f.value > 0 and learned.cost <= FACTOR * f.value
    ]
    if near:
        return max(near, key=lambda pair: pair[0])[1]
    limits = [f for f in found if f.value is None]
    recent = _clipped_samples(history)
    if limits and recent and sum(n > 0 for n in recent) > len(recent) / 2:
        return limits[0]
    return None

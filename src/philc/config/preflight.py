r"""Checks of a run that need no experiment, made before the first trial.

- **Integrator stability** (JAX plants): RK4 at the grid's step must damp every decaying mode of
  the closed loop at its rest point (:func:`~philc.simulation.rk4_growth`); a light link with
  a stiff PD otherwise makes the simulated plant blow up although the real one is stable.
- **Joint limits**: where the rest point or the reference comes within
  :data:`LIMIT_MARGIN` of a joint's range, MuJoCo's (or the hardware's) constraint forces act,
  and those are not port-Hamiltonian: the time-reversed experiment no longer gives the
  adjoint. Warned (:class:`~philc.errors.PhilcWarning`), not refused.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..costs import Tracking, ViaPoints
from ..errors import PhilcWarning, SimulationError
from .builder import Setup
from .schema import ConfigError

__all__ = ["preflight", "LIMIT_MARGIN", "max_stable_dt"]

#: Fraction of a joint's range that counts as "near the limit" (5 %).
LIMIT_MARGIN = 0.05


def max_stable_dt(system, x: np.ndarray, dt: float) -> float:  # noqa: ANN001
    """The largest step (to 1 %) at which RK4 damps every decaying mode at ``x``."""
    from ..simulation import rk4_growth

    lo, hi = 0.0, dt
    for _ in range(60):
        if rk4_growth(system, x, hi)[0] > 1.0:
            break
        lo, hi = hi, 2 * hi
    while hi - lo > 0.01 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if rk4_growth(system, x, mid)[0] <= 1.0 else (lo, mid)
    return lo


def _check_step(setup: Setup) -> None:
    from ..simulation import rk4_growth

    if setup.system is None:
        return
    dt = setup.grid.dt
    growth, fastest = rk4_growth(setup.system, setup.rest_point, dt)
    if growth > 1.0 + 1e-9:
        safe = max_stable_dt(setup.system, setup.rest_point, dt)
        raise ConfigError(
            f"[grid] dt = {dt:g} s is too large for this closed loop: its fastest mode at the rest "
            f"point (|λ| = {fastest:.4g} 1/s) grows by {growth:.3g} per RK4 step, so the simulated "
            f"plant would blow up. Use dt ≤ {safe:.3g} s (e.g. {_nice_step(safe, setup.grid.L):g}), "
            f"or lower KD/KP on the lightest links."
        )


def _nice_step(limit: float, L: float) -> float:
    """The largest of 1, 2, 5 × 10^k (k = −6 … 0) below 0.9 × ``limit`` that divides L."""
    for k in range(0, -7, -1):
        for mant in (5, 2, 1):
            step = mant * 10.0**k
            n = L / step
            if step <= 0.9 * limit and abs(n - round(n)) < 1e-9 * n:
                return step
    return limit


def _reference_rows(setup: Setup) -> np.ndarray | None:
    rows = []
    for term in setup.cost.terms:
        if isinstance(term, Tracking):
            rows.append(np.asarray(term.reference))
        elif isinstance(term, ViaPoints):
            rows.append(np.asarray(term.reference)[np.asarray(term.window).reshape(-1) > 0])
    return np.concatenate(rows) if rows else None


def _check_limits(setup: Setup) -> list[str]:
    limits = setup.joint_limits
    if limits is None:
        return []
    names = setup.spec.channel_names
    m = setup.n_channels
    found = []
    q_rest = setup.rest_point[:m]
    ref = _reference_rows(setup)
    for j in range(m):
        lo, hi = limits[j]
        if not (np.isfinite(lo) and np.isfinite(hi)):
            continue
        margin = LIMIT_MARGIN * (hi - lo)

        def near(
            q: np.ndarray, lo: float = lo, hi: float = hi, margin: float = margin
        ) -> np.ndarray:
            return (q <= lo + margin) | (q >= hi - margin)

        if near(q_rest[j]):
            found.append(
                f"the rest point puts joint {names[j]!r} at {q_rest[j]:.4g}, within "
                f"{LIMIT_MARGIN:.0%} of its range [{lo:.4g}, {hi:.4g}]"
            )
        if ref is not None and ref.shape[1] == m and np.any(near(ref[:, j])):
            bad = ref[near(ref[:, j]), j]
            found.append(
                f"the reference takes joint {names[j]!r} to {bad[np.argmax(np.abs(bad - (lo + hi) / 2))]:.4g}, "
                f"within {LIMIT_MARGIN:.0%} of its range [{lo:.4g}, {hi:.4g}]"
            )
    return found


def _check_rest_point(setup: Setup) -> list[str]:
    """A rest point the user gave that the closed loop does not rest at."""
    given = setup.spec.scheduler.get("rest_point")
    if given is None or setup.system is None:
        return []
    x = np.asarray(given, dtype=float)
    xdot = setup.system.dynamics_at(x, np.zeros(setup.n_channels))
    if np.max(np.abs(xdot)) <= 1e-8 * max(1.0, float(np.max(np.abs(x)))):
        return []
    try:
        rests = f"; the closed loop rests at x* = {np.round(setup.equilibrium, 4).tolist()}"
    except SimulationError:  # no stable rest point to name: the message goes without it
        rests = ""
    return [
        f"[scheduler] rest_point = {x.tolist()} is not an equilibrium of the closed loop "
        f"(|ẋ| = {np.max(np.abs(xdot)):.3g} there){rests}: the waits may never reach it. Leave "
        f"rest_point out to use the computed one"
    ]


def preflight(setup: Setup) -> list[str]:
    """Run the checks; raise :class:`ConfigError` on an unstable step, warn on joint limits.

    Returns
    -------
    list of str
        The joint-limit warnings issued (every warning, a given rest point that is not an
        equilibrium included, goes through :mod:`warnings` as :class:`PhilcWarning`).
    """
    _check_step(setup)
    for text in _check_rest_point(setup):
        warnings.warn(text, PhilcWarning, stacklevel=2)
    found = _check_limits(setup)
    for text in found:
        warnings.warn(
            f"{text}: constraint forces at a joint limit break the time-reversal symmetry the "
            f"gradient relies on; place the rest point inside the range with [feedback] setpoint "
            f"and keep the reference away from the limits",
            PhilcWarning,
            stacklevel=2,
        )
    return found

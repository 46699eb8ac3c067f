"""``philc run --confirm``: a person approves every trial before it is sent.

Before each trial :class:`ConfirmPlant` shows what will be sent — per channel the largest
|u|, the largest change against the last trial sent, and a terminal sparkline of u over the
period — and waits for an answer: ``y`` sends it, ``a`` sends it and every later one without
asking, ``n`` or ``q`` sends nothing and ends the run (interrupted: every completed period is on
disk, ``philc resume --confirm`` continues). Without a terminal to answer on it refuses at
once rather than wait for an answer that cannot come.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TextIO

import numpy as np

from ..errors import InvalidArgumentError
from .base import Plant, PlantWrapper, Trial

__all__ = ["ConfirmPlant", "sparkline"]

_BARS = "▁▂▃▄▅▆▇█"


def sparkline(values: np.ndarray, width: int = 48) -> str:
    """``values`` (1-D) as ``width`` block characters from its minimum to its maximum."""
    v = np.asarray(values, dtype=float)
    if v.size > width:  # the extreme of each bin, so a short spike shows
        edges = np.linspace(0, v.size, width + 1).astype(int)
        v = np.array(
            [
                v[a:b][np.argmax(np.abs(v[a:b] - np.mean(v)))] if b > a else v[a]
                for a, b in zip(edges[:-1], edges[1:], strict=True)
            ]
        )
    lo, hi = float(np.min(v)), float(np.max(v))
    if hi - lo <= 1e-300:
        return _BARS[0] * v.size
    idx = np.round((v - lo) / (hi - lo) * (len(_BARS) - 1)).astype(int)
    return "".join(_BARS[i] for i in idx)


class ConfirmPlant(PlantWrapper):
    """Ask before every trial (module docstring).

    Parameters
    ----------
    plant : Plant
    channels : sequence of str, optional
        Channel names for the display.
    ask : callable, optional
        ``ask(prompt) -> answer`` (the terminal by default: refused when stdin is not one).
    out : file, optional
        Where the display goes (stderr).
    """

    def __init__(
        self,
        plant: Plant,
        channels: list[str] | None = None,
        *,
        ask: Callable[[str], str] | None = None,
        out: TextIO | None = None,
    ) -> None:
        super().__init__(plant)
        if ask is None:
            if not sys.stdin.isatty():
                raise InvalidArgumentError(
                    "--confirm needs a terminal to answer on, and stdin is not one; run it "
                    "from a terminal, or leave --confirm out"
                )
            ask = input
        self._ask = ask
        self._out = out or sys.stderr
        self.channels = list(channels or [f"u{i + 1}" for i in range(plant.n_inputs)])
        self._last: np.ndarray | None = None
        self._all = False
        self.count = 0

    def describe(self, u: np.ndarray) -> str:
        """What will be sent: max |u|, max |Δu| against the last trial, a sparkline per channel."""
        u = np.asarray(u, dtype=float)
        width = max(len(c) for c in self.channels)
        rows = [f"trial {self.count + 1}: the input to be sent ({u.shape[0]} samples)"]
        for c, name in enumerate(self.channels):
            du = (
                ""
                if self._last is None
                else f"  max|Δu| {np.max(np.abs(u[:, c] - self._last[:, c])):.4g}"
            )
            rows.append(
                f"  {name:<{width}}  {sparkline(u[:, c])}  max|u| {np.max(np.abs(u[:, c])):.4g}{du}"
            )
        return "\n".join(rows)

    def _confirm(self, u: np.ndarray) -> None:
        if self._all:
            return
        print(self.describe(u), file=self._out, flush=True)
        while True:
            answer = self._ask("send it? [y]es / [a]ll from here / [n]o, stop / [q]uit: ")
            answer = answer.strip().lower()[:1]
            if answer in ("y", "a", "n", "q"):
                break
        if answer in ("n", "q"):
            raise KeyboardInterrupt("the operator (--confirm)")
        self._all = answer == "a"

    def _sent(self, u: np.ndarray, trial: Trial) -> Trial:
        self._last = np.array(u, dtype=float)
        self.count += 1
        return trial

    def run(self, u: np.ndarray) -> Trial:
        self._confirm(u)
        return self._sent(u, self.plant.run(u))

    def run_guarded(self, u: np.ndarray, safety: object) -> Trial:
        """As :meth:`run`, with the inner plant's own abort (a device) where it has one."""
        self._confirm(u)
        if hasattr(type(self.plant), "run_guarded"):
            return self._sent(u, self.plant.run_guarded(u, safety))  # type: ignore[attr-defined]
        return self._sent(u, self.plant.run(u))

"""The result object of a study (compare, Theorem 3): its data, a table, a figure, and files."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

__all__ = ["StudyResult"]


@dataclass
class StudyResult:
    """A study's outcome; ``data`` is the content of ``<stem>.json``.

    Subclasses set :attr:`stem` and implement :meth:`table` and :meth:`plot`.
    """

    data: dict = field(default_factory=dict)
    stem: ClassVar[str] = "study"

    def table(self) -> str:  # pragma: no cover - every study has its own
        raise NotImplementedError

    def plot(self, ax=None):  # noqa: ANN001, ANN201  # pragma: no cover
        raise NotImplementedError

    def save(self, out: str | Path) -> list[Path]:
        """Write ``<stem>.json``, ``<stem>.md`` and ``<stem>.png``/``.pdf`` into ``out``."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        files = [out / f"{self.stem}.json", out / f"{self.stem}.md"]
        files[0].write_text(json.dumps(self.data, indent=1))
        files[1].write_text(self.table() + "\n")
        fig = self.plot()
        for ext in ("png", "pdf"):
            fig.savefig(out / f"{self.stem}.{ext}", dpi=150)
            files.append(out / f"{self.stem}.{ext}")
        return files

    def __getitem__(self, key: str) -> Any:
        return self.data[key]

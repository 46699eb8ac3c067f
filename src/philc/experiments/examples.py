"""The examples the documentation runs, shipped inside the package: ``philc examples DIR``
copies them out, so that an installed wheel has every file the guides name."""

from __future__ import annotations

import shutil
from importlib import resources
from pathlib import Path

from ..errors import InvalidArgumentError

__all__ = ["examples_directory", "copy_examples"]


def examples_directory() -> Path:
    """Where the shipped examples are (``philc/examples`` of the installed package)."""
    return Path(str(resources.files("philc"))) / "examples"


def copy_examples(dest: str | Path, force: bool = False) -> list[Path]:
    """Copy every shipped example (configurations and scripts, ``robots/`` included) into
    ``dest`` and return the files written.

    Raises
    ------
    InvalidArgumentError
        If ``dest`` exists and is not empty (unless ``force``: files of the same name are then
        overwritten, others kept), or is a file.
    """
    dest = Path(dest)
    if dest.is_file():
        raise InvalidArgumentError(
            f"`{dest}` is a file; give a directory to copy the examples into"
        )
    if dest.is_dir() and any(dest.iterdir()) and not force:
        raise InvalidArgumentError(
            f"`{dest}` already holds files; choose an empty directory or pass --force "
            f"(files of the same name are overwritten)"
        )
    src = examples_directory()
    written = []
    for path in sorted(src.rglob("*")):
        if path.is_dir() or "__pycache__" in path.parts or path.suffix not in (".toml", ".py"):
            continue
        target = dest / path.relative_to(src)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, target)
        written.append(target)
    return written

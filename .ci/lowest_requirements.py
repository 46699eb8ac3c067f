"""Print philc's direct requirements (its dependencies and the extras named, default ``test``)
as pyproject.toml states them, one a line, for ``uv pip install --resolution lowest-direct``:
the lowest version each lower bound allows, the newest of everything they pull in.

Used by ``make test-lowest`` (CI's second job). A requirement without a lower bound is refused:
every dependency must state the oldest release it works with.
"""

import re
import sys
import tomllib
from pathlib import Path

pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
project = tomllib.loads(pyproject.read_text())["project"]
requirements = list(project["dependencies"])
for extra in sys.argv[1:] or ["test"]:
    requirements += project["optional-dependencies"][extra]
for req in requirements:
    if req.startswith("philc"):
        continue
    if not re.search(r">=\s*[0-9]", req):
        sys.exit(f"lowest_requirements: {req!r} in {pyproject} has no lower bound (>=)")
    print(req)

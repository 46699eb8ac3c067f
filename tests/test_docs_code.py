"""Every Python block of the documentation runs, so that an example cannot rot.

The blocks of a page run in order in one namespace, in a fresh working directory. A block is
preceded by at most one HTML comment (invisible on the site) that says how:

* ``<!-- not run: REASON -->``: it needs what no test machine has (a fieldbus, a SLURM
  cluster); it is still compiled, and every ``philc.<name>`` it uses must exist;
* ``<!-- after: philc ARGS -->``: it reads what that command writes; the harness runs the
  command first (short: ``--periods 2 --no-figures``).

Where the text after a block says "It prints `...`", the output must contain each quoted
piece ("…" stands for any text).

The README's example is run by ``test_site.py`` (which also checks what it prints).
"""

from __future__ import annotations

import ast
import re
import shlex
import textwrap
from pathlib import Path

import pytest

import philc
from philc.cli import main
from philc.config import COSTS, LAWS, PLANTS

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
BLOCK = re.compile(
    r"(?:^[ \t]*<!--\s*(not run|after):\s*(.*?)\s*-->\n)?^([ \t]*)```python\n(.*?)^\3```",
    re.S | re.M,
)


def _blocks(page: Path) -> list[tuple[str | None, str, str, int, list[str]]]:
    """(how, what, code, first line, what the text after it says it prints)."""
    text = page.read_text()
    out = []
    for m in BLOCK.finditer(text):
        after = text[m.end() :].lstrip("\n").split("\n\n", 1)[0].replace("\n", " ")
        prints: list[str] = []
        if "It prints " in after:  # the quoted pieces up to the sentence's end
            for i, part in enumerate(after.split("It prints ", 1)[1].split("`")):
                if i % 2:
                    prints.append(part)
                elif i and re.search(r"[:.](\s|$)", part):
                    break
        code = textwrap.dedent(m.group(4))  # a block in a list is indented
        out.append((m.group(1), m.group(2), code, text.count("\n", 0, m.start(4)) + 1, prints))
    return out


PAGES = sorted(p for p in DOCS.glob("*.md") if _blocks(p))


def _philc_names(code: str) -> set[str]:
    """``philc.a.b`` chains used in the code (``import philc`` style)."""
    out = set()
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Attribute):
            chain = []
            while isinstance(node, ast.Attribute):
                chain.append(node.attr)
                node = node.value
            if isinstance(node, ast.Name) and node.id == "philc":
                out.add(".".join(reversed(chain)))
    return out


def _resolve(dotted: str) -> None:
    import importlib

    obj: object = philc
    for i, part in enumerate(dotted.split(".")):
        if not hasattr(obj, part):
            importlib.import_module("philc." + ".".join(dotted.split(".")[: i + 1]))
        obj = getattr(obj, part)


def test_the_pages_have_blocks():
    assert {p.name for p in PAGES} >= {"tutorial.md", "laws.md", "hardware.md"}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_block_of_the_page_runs(page, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    registries = (LAWS, PLANTS, COSTS)  # a page may register kinds: undone after it
    kept = [dict(r._kinds) for r in registries]
    namespace: dict = {"__name__": "__docs__"}
    try:
        for how, what, code, line, prints in _blocks(page):
            where = f"{page.name}, block at line {line}"
            compiled = compile("\n" * (line - 1) + code, str(page), "exec")
            if how == "not run":
                assert len(what) > 10, f"{where}: say why it is not run"
                for name in _philc_names(code):
                    _resolve(name)
                continue
            if how == "after":
                argv = shlex.split(what)
                assert argv[0] == "philc", f"{where}: `after:` takes a philc command"
                assert main(argv[1:]) == 0, capsys.readouterr().err
            capsys.readouterr()
            exec(compiled, namespace)  # noqa: S102 - the documentation's own code
            printed = " ".join(capsys.readouterr().out.split())
            for claim in prints:  # "It prints `a…`": each piece, in order, "…" any text
                pattern = ".*?".join(
                    re.escape(" ".join(piece.split())) for piece in claim.split("…")
                )
                assert re.search(pattern, printed), f"{where}: `{claim}` not in {printed!r}"
    finally:
        for registry, kinds in zip(registries, kept, strict=True):
            registry._kinds.clear()
            registry._kinds.update(kinds)

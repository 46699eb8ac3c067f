"""The documentation site (built by ``make docs`` into docs/_build/html): every public name has
an API page, no internal link is broken, and in headless chromium the index and an API page
render without console errors and the search finds "variational symmetry".

The site is built by ``make docs`` (CI builds it before the tests); without a build these
tests are skipped, except under CI where a missing site fails."""

from __future__ import annotations

import os
import re
import threading
import time
from functools import partial
from html.parser import HTMLParser
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

import philc

ROOT = Path(__file__).resolve().parents[1]
SITE = ROOT / "docs" / "_build" / "html"
API = ROOT / "docs" / "api.md"


def test_every_public_name_has_an_api_entry():
    listed = set(re.findall(r"^   ([A-Za-z_][\w.]*)$", API.read_text(), flags=re.M))
    assert set(philc.__all__) - {"errors"} <= listed, set(philc.__all__) - listed
    assert "errors" in listed  # the module of exceptions


@pytest.fixture(scope="module")
def site():
    if not (SITE / "index.html").is_file():
        if os.environ.get("CI"):
            pytest.fail("CI builds the site first (make docs); docs/_build/html is missing")
        pytest.skip("the site is not built (make docs)")
    return SITE


class _Links(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []
        self.ids: set[str] = set()

    def handle_starttag(self, tag, attrs):  # noqa: ANN001
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        for key in ("href", "src"):
            if tag in ("a", "img", "link", "script") and a.get(key):
                self.links.append(a[key])


def test_no_internal_link_is_broken(site):
    pages = {}
    for path in site.rglob("*.html"):
        parser = _Links()
        parser.feed(path.read_text(errors="replace"))
        pages[path] = parser
    broken = []
    for path, parser in pages.items():
        for link in parser.links:
            parts = urlsplit(link)
            if parts.scheme or link.startswith(("//", "mailto:", "javascript:")):
                continue
            target = (path.parent / unquote(parts.path)).resolve() if parts.path else path
            if not target.exists():
                broken.append(f"{path.relative_to(site)} -> {link}")
            elif parts.fragment and target.suffix == ".html" and target in pages:
                if unquote(parts.fragment) not in pages[target].ids:
                    broken.append(f"{path.relative_to(site)} -> {link} (no such anchor)")
    assert not broken, broken[:20]
    assert len(pages) > 50  # the guide, the gallery and one page per public name


@pytest.fixture(scope="module")
def served(site):
    handler = partial(SimpleHTTPRequestHandler, directory=str(site))
    handler.log_message = lambda *a, **k: None  # type: ignore[method-assign]
    server = ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{server.server_address[1]}/"
    server.shutdown()


def _page(browser, url: str) -> list:  # noqa: ANN001
    browser.get("about:blank")
    browser.get_log("browser")
    browser.get(url)
    # the browser asks every server for /favicon.ico by itself; the site has none
    return [
        e
        for e in browser.get_log("browser")
        if e["level"] == "SEVERE" and "favicon.ico" not in e["message"]
    ]


def test_the_site_in_a_browser(served, request):
    browser = request.getfixturevalue("browser")
    assert _page(browser, served + "index.html") == []
    assert "philc" in browser.title
    assert _page(browser, served + "generated/philc.VariationalSymmetryLaw.html") == []
    assert "VariationalSymmetryLaw" in browser.page_source
    assert _page(browser, served + "search.html?q=variational+symmetry") == []
    end = time.monotonic() + 20
    hits = []
    while time.monotonic() < end and not hits:  # the search runs in the page's JavaScript
        hits = browser.find_elements("css selector", "ul.search li")
        time.sleep(0.2)
    assert len(hits) >= 3, browser.page_source[-2000:]
    assert _page(browser, served + "gallery/plot_learn_tracking.html") == []
    assert "sphx-glr-single-img" in browser.page_source  # the executed example's figure


def test_the_readme_example_prints_what_the_readme_says(capsys):
    readme = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", readme, flags=re.S).group(1)
    exec(compile(code, "README.md", "exec"), {})  # noqa: S102 - the README's own example
    out = capsys.readouterr().out
    claimed = re.search(
        r"It prints `(cost [^`]+)` and `(last waits[^`]+)`", readme.replace("\n", " ")
    )
    assert claimed.group(1) in out, out
    assert " ".join(claimed.group(2).split()) in " ".join(out.split()), out

"""Sphinx configuration of philc's documentation (``make docs``)."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import philc

project = "philc"
author = "philc developers"
copyright = "2026, philc developers"  # noqa: A001
release = philc.__version__
version = re.match(r"\d+\.\d+", release).group(0)

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.intersphinx",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
templates_path = ["_templates"]
exclude_patterns = ["_build", "gallery_src/*", "gallery/*.ipynb", "gallery/*.py", "gallery/*.zip"]
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

# The API from the docstrings (numpydoc), one page per public name.
autosummary_generate = True
autodoc_typehints = "none"  # the numpydoc sections say it
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks: set[str] = set()

# Warnings are errors (make docs: -W --keep-going); nitpicky for philc's own names only: a
# reference to numpy, jax, xarray, ... that intersphinx cannot resolve offline is not an error.
nitpicky = True
nitpick_ignore_regex = [(r"py:.*", r"(?!philc\b).*")]
nitpick_ignore = [("py:class", "philc.plants.base.PlantWrapper")]  # a private base class
intersphinx_mapping: dict = {}  # offline build: no inventories are fetched

# The executed examples: every docs/gallery_src/plot_*.py runs at build time.
sphinx_gallery_conf = {
    "examples_dirs": "gallery_src",
    "gallery_dirs": "gallery",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "show_memory": False,
    "within_subsection_order": "FileNameSortKey",
}

# MathJax from Debian's libjs-mathjax (the Makefile installs it), copied into the site: the site
# works offline. Without it, Sphinx's default (a CDN) is left in place.
MATHJAX = Path("/usr/share/javascript/mathjax")
_MATHJAX_PARTS = (
    "MathJax.js",
    "config",
    "extensions",
    "jax/input/TeX",
    "jax/output/SVG",
    "jax/element",
)
if (MATHJAX / "MathJax.js").is_file():
    mathjax_path = "mathjax/MathJax.js?config=TeX-AMS_SVG"
    mathjax2_config = {"showMathMenu": False, "messageStyle": "none"}

html_theme = "furo"
html_title = f"philc {release}"
html_static_path: list[str] = []
html_show_sourcelink = False


def _resolve_reexport(app, env, node, contnode):  # noqa: ANN001, ANN202
    """``philc.laws.Law`` where the page documents ``philc.Law``: a name re-exported by
    ``philc`` (or a subpackage) is documented once, under its shortest public path; a
    reference by a longer path resolves to it."""
    target = node.get("reftarget", "")
    if node.get("refdomain") != "py" or not target.startswith("philc."):
        return None
    domain = env.get_domain("py")
    parts = target.split(".")
    for i in range(1, len(parts) - 1):
        for keep in range(1, len(parts) - i):
            short = ".".join(parts[:keep] + parts[keep + i :])
            if short in domain.objects:
                node["reftarget"] = short
                return domain.resolve_xref(
                    env, node.get("refdoc"), app.builder, node.get("reftype"), short, node, contnode
                )
    return None


def _copy_mathjax(app, exc):  # noqa: ANN001, ANN202
    """The parts of MathJax 2 the pages use, into _static/mathjax."""
    if exc is not None or app.builder.format != "html" or not (MATHJAX / "MathJax.js").is_file():
        return
    out = Path(app.outdir) / "_static" / "mathjax"
    for part in _MATHJAX_PARTS:
        src, dst = MATHJAX / part, out / part
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_dir():
            shutil.copytree(src, dst, dirs_exist_ok=True)
        else:
            shutil.copy2(src, dst)


def _init_signature(app, what, name, obj, options, signature, return_annotation):  # noqa: ANN001, ANN202, PLR0913
    """Classes whose metaclass defines ``__call__`` (the laws) show their ``__init__``'s
    parameters, not ``(*args, **kwargs)``."""
    import inspect

    if what != "class" or signature not in ("(*args, **kwargs)", None):
        return None
    try:
        sig = inspect.signature(obj.__init__)
    except (TypeError, ValueError):
        return None
    params = [p.replace(annotation=inspect.Parameter.empty) for p in sig.parameters.values()][1:]
    return str(sig.replace(parameters=params, return_annotation=inspect.Signature.empty)), None


def setup(app):  # noqa: ANN001, ANN201
    app.connect("autodoc-process-signature", _init_signature)
    app.connect("missing-reference", _resolve_reexport)
    app.connect("build-finished", _copy_mathjax)

"""Sphinx configuration of the skfsi documentation.

Built with ``python -m sphinx -W -b html docs docs/_build`` (warnings are errors). Nothing
is fetched while building or reading: no intersphinx, no remote images, MathJax copied
in. The examples run once per build through sphinx-gallery (about 15 s with numba's cache
warm).
"""

from __future__ import annotations

import importlib
import inspect
import os
import re
import sys
from pathlib import Path

from sphinx.pycode import ModuleAnalyzer

import skfsi

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

project = "skfsi"
author = "skfsi developers"
copyright = "skfsi developers, BSD-3-Clause"
version = release = skfsi.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax in the site (its module's name has dashes)
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "skfsi_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "**.ipynb_checkpoints", "auto_examples/*.ipynb"]
templates_path = ["_templates"]
default_role = "literal"  # `x` in a docstring is code, as on GitHub
pygments_style = "sphinx"

# --- the theme ---------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"skfsi {release}"
html_static_path = ["_static"]
html_css_files = ["skfsi.css"]
html_show_sourcelink = False
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "header_links_before_dropdown": 6,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
# pages without sections of their own get no left sidebar: their tables get the width
html_sidebars = {
    "**": ["sidebar-nav-bs"],
    **{p: [] for p in ("index", "start", "theory", "validation")},
}

# MathJax 3 ships with the site (sphinx-mathjax-offline copies its tex-chtml build and
# fonts into _static/mathjax): the maths reads offline, and nothing is fetched, neither
# while building nor while reading. SKFSI_DOCS_MATHJAX names another copy instead.
if os.environ.get("SKFSI_DOCS_MATHJAX"):
    extensions.remove("sphinx-mathjax-offline")
    mathjax_path = os.environ["SKFSI_DOCS_MATHJAX"]

# --- MyST: the user guide is Markdown (it took over the README's sections) -------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3
myst_update_mathjax = False  # Sphinx's own MathJax set-up renders MyST's math nodes

# --- autodoc, autosummary, numpydoc ------------------------------------------------------
autosummary_generate = True
autosummary_ignore_module_all = False
autodoc_typehints = "none"  # numpydoc's Parameters section carries the types
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()


def _autosummary_blocks(page: str) -> list[tuple[str, ...]]:
    """The module names of each ``autosummary`` block of ``page`` (docs/api.rst), in order."""
    text = (Path(__file__).parent / page).read_text()
    blocks = re.split(r"^\.\. autosummary::$", text, flags=re.M)[1:]
    return [tuple(re.findall(r"^   (skfsi[\w.]*)$", b, re.M)) for b in blocks]


# One list of modules: docs/api.rst's two autosummary blocks. The first holds the public
# modules, in the order of the data flow; the second the modules the public ones are made
# of (their docstrings hold the derivations next to the code: the weak forms, the shell's
# energy, the transfer), where a name a public module exports is only linked.
API_MODULES, IMPLEMENTATION_MODULES = _autosummary_blocks("api.rst")
# Where a name is documented: the public module that defines it, else the first module
# of this order that exports it (skfsi.Scene under skfsi.scene, skfsi.flow.drag under
# skfsi.flow rather than skfsi.flow.scenarios).
_HOMES = (*API_MODULES[1:], API_MODULES[0], *IMPLEMENTATION_MODULES)


def _public(module_name: str) -> list[str]:
    """The module's public names: ``__all__``, else the functions and classes defined in it."""
    mod = importlib.import_module(module_name)
    names = getattr(mod, "__all__", None)
    if names is None:
        names = [
            n
            for n, o in vars(mod).items()
            if not n.startswith("_")
            and (inspect.isfunction(o) or inspect.isclass(o))
            and o.__module__ == module_name
        ]
    return list(names)


def _kind(obj: object) -> str:
    if inspect.isclass(obj):
        return "exceptions" if issubclass(obj, BaseException) else "classes"
    return "functions" if callable(obj) and not inspect.ismodule(obj) else "data"


def _api() -> dict[str, dict]:
    """Per module: its public names by kind, and where each is documented."""
    homes: dict[int, str] = {}  # id of the object -> the full name it is documented under
    for m in _HOMES:
        mod = importlib.import_module(m)
        docs = ModuleAnalyzer.for_module(m).find_attr_docs()
        for n in _public(m):
            obj = getattr(mod, n)
            if _kind(obj) == "data":  # a constant: where its ``#:`` comment is
                if ("", n) in docs:
                    homes.setdefault(id(obj), f"{m}.{n}")
                continue
            defined = getattr(obj, "__module__", None)
            if defined in API_MODULES and n in _public(defined):  # its own public module
                homes.setdefault(id(obj), f"{defined}.{n}")
            homes.setdefault(id(obj), f"{m}.{n}")
    out = {}
    for m in _HOMES:
        mod = importlib.import_module(m)
        kinds: dict[str, list[str]] = {k: [] for k in ("classes", "exceptions", "functions")}
        kinds["data"], link = [], {}
        for n in _public(m):
            obj = getattr(mod, n)
            kinds[_kind(obj)].append(n)
            home = homes.get(id(obj))
            if home is not None and home != f"{m}.{n}":
                link[n] = home[len(m) + 1 :] if home.startswith(m + ".") else home
        out[m] = {**kinds, "link": link}
    return out


autosummary_context = {"api": _api()}

# --- sphinx-gallery: examples/ as the gallery, each run as `python NN.py --plot FILE` ---
sphinx_gallery_conf = {
    "examples_dirs": str(HERE.parent / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/\d\d_",  # run every numbered example
    "within_subsection_order": "FileNameSortKey",
    "reset_argv": "skfsi_docs.gallery_argv",  # the figure is also drawn for the page
    "image_scrapers": ("matplotlib",),
    "download_all_examples": False,
    "remove_config_comments": True,
    "show_memory": False,
    "line_numbers": False,
    "capture_repr": (),
    "matplotlib_animations": False,
}

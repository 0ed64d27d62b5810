"""Sphinx directives of the skfsi documentation.

``.. skfsi-help:: COMMAND`` prints ``skfsi COMMAND --help`` (the flags, their defaults
and ranges, and the output keys with their units) as a literal block, so that the
command-line reference is the command's own text and cannot fall behind it.
``.. skfsi-help::`` without an argument prints ``skfsi --help``. :func:`gallery_argv`
runs the gallery's examples with their ``--plot`` flag.
``.. skfsi-layers::`` draws the layers of ``pyproject.toml``'s import-linter contracts (what
``lint-imports`` checks in CI), each module with the first line of its docstring, so that
the architecture page is the contract itself.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import os
import tempfile
from pathlib import Path

from docutils import nodes
from sphinx.util.docutils import SphinxDirective

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib


class SkfsiHelp(SphinxDirective):
    optional_arguments = 1
    has_content = False

    def run(self) -> list[nodes.Node]:
        from skfsi.cli import main

        argv = [*self.arguments, "--help"]
        out = io.StringIO()
        # argparse wraps to $COLUMNS: fix it so the page does not depend on the terminal
        old = os.environ.get("COLUMNS")
        os.environ["COLUMNS"] = "92"
        try:
            with contextlib.redirect_stdout(out):
                code = main(argv)
        finally:
            if old is None:
                os.environ.pop("COLUMNS")
            else:
                os.environ["COLUMNS"] = old
        if code != 0:
            raise self.error(f"skfsi {' '.join(argv)} exited with {code}")
        block = nodes.literal_block(out.getvalue(), out.getvalue())
        block["language"] = "text"
        return [block]


def _contracts() -> list[dict]:
    path = Path(__file__).resolve().parents[2] / "pyproject.toml"
    with open(path, "rb") as f:
        return tomllib.load(f)["tool"]["importlinter"]["contracts"]


def _summary(module: str) -> str | None:
    """The first line of ``module``'s docstring (None: the module does not exist yet)."""
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError:
        return None
    first = (mod.__doc__ or "").strip().splitlines()[:1]
    return first[0].replace("``", "") if first else ""


class SkfsiLayers(SphinxDirective):
    has_content = False

    def run(self) -> list[nodes.Node]:
        contracts = _contracts()
        layers = next(c for c in contracts if c["type"] == "layers")
        table = nodes.table(classes=["skfsi-layers"])
        group = nodes.tgroup(cols=3)
        table += group
        for width in (6, 22, 72):
            group += nodes.colspec(colwidth=width)
        head = nodes.thead()
        group += head
        body = nodes.tbody()
        group += body

        def row(cells, into):
            r = nodes.row()
            for c in cells:
                entry = nodes.entry()
                entry += c if isinstance(c, nodes.Node) else nodes.paragraph(text=c)
                r += entry
            into += r

        row(["layer", "module", "holds"], head)
        n = len(layers["layers"])
        for i, layer in enumerate(layers["layers"]):
            for name in (m.strip() for m in layer.split("|")):
                optional = name.startswith("(")
                module = name.strip("()")
                doc = _summary(module)
                if doc is None and optional:
                    doc = "(optional in the contract: not in this version yet)"
                elif doc is None:
                    raise self.error(f"layer module {module} not found")
                para = nodes.paragraph()
                para += nodes.literal(text=module)
                row([str(n - i), para, doc], body)
        out: list[nodes.Node] = [table]
        items = nodes.bullet_list()
        for c in contracts:
            item = nodes.list_item()
            text = f"{c['type']}: {c['name']}"
            ignored = c.get("ignored_imports", [])
            if ignored:
                text += " (ignored: " + "; ".join(ignored) + ")"
            item += nodes.paragraph(text=text)
            items += item
        out.append(nodes.paragraph(text="The contracts lint-imports checks (pyproject.toml):"))
        out.append(items)
        return out


_FIGURES = tempfile.mkdtemp(prefix="skfsi-docs-")  # the scripts' --plot files, not kept


def gallery_argv(gallery_conf, script_vars) -> list[str]:
    """sphinx-gallery's ``reset_argv``: each example runs as ``NN.py --plot FILE``.

    The script draws its figure as it does for a user; sphinx-gallery's scraper then
    takes the open figure for the page. The file itself goes to a temporary folder.
    """
    name = Path(script_vars["src_file"]).stem + ".png"
    return ["--plot", os.path.join(_FIGURES, name)]


def _no_type_docstring(app, what, name, obj, options, lines) -> None:
    """A constant without a ``#:`` comment has no docstring (not its type's, a tuple's)."""
    doc = type(obj).__doc__
    if not isinstance(doc, str):  # e.g. a member descriptor of a class with __slots__
        return
    first = next((line.strip() for line in lines if line.strip()), "")
    if what in ("data", "attribute") and first == doc.strip().split("\n")[0].strip():
        lines.clear()


#: Abbreviations the API summaries (autosummary's first sentence) must not end at: the
#: paper's figures and equations ("The paper's Fig. 1c experiment", "eq. 2's series").
ABBREVIATIONS = ("Fig.", "Figs.", "eq.", "eqs.", "Eq.", "Eqs.", "Ref.", "Sec.", "No.")


def setup(app):
    from sphinx.ext import autosummary

    # a module-level tuple that autosummary's extract_summary reads at each call
    autosummary.WELL_KNOWN_ABBREVIATIONS = tuple(
        dict.fromkeys((*autosummary.WELL_KNOWN_ABBREVIATIONS, *ABBREVIATIONS))
    )
    app.add_directive("skfsi-help", SkfsiHelp)
    app.add_directive("skfsi-layers", SkfsiLayers)
    app.connect("autodoc-process-docstring", _no_type_docstring, priority=400)  # before numpydoc
    return {"parallel_read_safe": True, "parallel_write_safe": True}

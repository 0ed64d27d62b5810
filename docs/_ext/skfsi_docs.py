"""Sphinx directives of the skfsi documentation.

``.. skfsi-help:: COMMAND`` prints ``skfsi COMMAND --help`` (the flags, their defaults
and ranges, and the output keys with their units) as a literal block, so that the
command-line reference is the command's own text and cannot fall behind it.
``.. skfsi-help::`` without an argument prints ``skfsi --help``. :func:`gallery_argv`
runs the gallery's examples with their ``--plot`` flag.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
from pathlib import Path

from docutils import nodes
from sphinx.util.docutils import SphinxDirective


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


def setup(app):
    app.add_directive("skfsi-help", SkfsiHelp)
    app.connect("autodoc-process-docstring", _no_type_docstring, priority=400)  # before numpydoc
    return {"parallel_read_safe": True, "parallel_write_safe": True}

"""A subcommand of ``skfsi``: :class:`Command`."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ..result import Output
from .output import Result


@dataclass(frozen=True)
class Command:
    """One subcommand of ``skfsi``.

    Attributes
    ----------
    name, help : str
        ``skfsi NAME``, and its one-line description.
    arguments : callable
        ``arguments(parser)`` adds the command's flags.
    run : callable
        ``run(args) -> dict``: the result, JSON-serialisable.
    outputs : sequence of Output, or a callable returning one
        The result's keys with their unit and meaning: the ``--help`` epilog and the
        report (``tests/test_cli.py`` checks that every key is there). A callable is
        called when they are needed (a result type's metadata, :func:`skfsi.result.outputs`,
        from a module that ``skfsi theory`` need not import).
    report : callable or None
        ``report(title, result, outputs)`` printing the result without ``--json``
        (None: one line per output, :func:`~skfsi.cli.output.print_report`).
    interrupted : str
        What Ctrl-C leaves behind, said after ``skfsi: interrupted`` (exit status 130).
    """

    name: str
    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], Result]
    outputs: Sequence[Output] | Callable[[], Sequence[Output]] = ()
    report: Callable[[str, Result, Sequence[Output]], None] | None = None
    interrupted: str = ""

    def output_list(self) -> tuple[Output, ...]:
        """:attr:`outputs` as Output records (called if it is a callable)."""
        out = self.outputs() if callable(self.outputs) else self.outputs
        return tuple(Output(*o) for o in out)

"""The ``skfsi`` command.

Each subcommand is one :class:`Command` of ``COMMANDS`` (name, help, arguments, run,
outputs, report); ``run(args)`` returns a JSON-serialisable dict. With ``--json`` it is
printed as one strict JSON object (no NaN or Infinity: a non-finite number becomes
``null`` with a warning); without, as a short report with units and a one-line meaning
per quantity, taken from ``outputs`` (:class:`skfsi.result.Output` records: key, unit,
meaning; also listed in the command's ``--help``). A command without ``outputs`` prints
its keys and values.

Every input gets an answer: errors print one line ``skfsi: error: ...`` on stderr and
exit with status 2 (bad input is a ``ValueError`` naming the parameter; a solver that
does not converge is a :class:`~skfsi.checks.ConvergenceError`), warnings print
``skfsi: warning: ...`` and are also listed under ``"warnings"`` in the JSON. Output
files are checked (directory, permission, suffix) while the flags are parsed, before
anything is computed; one that still fails to write (disk full) leaves the result
printed, an error line and exit status 1. Ctrl-C prints one line ``skfsi: interrupted``
and exits with 130. Work that takes more than a few seconds (coupled levels, sweeps,
designs) shows a progress line on stderr where stdout and stderr are terminals, never
with ``--json`` (:mod:`skfsi.progress`). Any other exception is a bug and shows its
traceback.

Flags carry their parameter symbol as ``metavar`` (``--R-mm R``): error messages start
with it, and ``tests/test_cli_fuzz.py`` relies on that to fuzz every flag of every
command in ``COMMANDS``. Path flags use the ``metavar`` ``FILE``.

The package: :mod:`~skfsi.cli.parser` (the parser and ``COMMANDS``),
:mod:`~skfsi.cli.flags` (the scene flags from the schema, the shared numerical flags),
:mod:`~skfsi.cli.output` (the report, JSON values, the epilog), :mod:`~skfsi.cli.files`
(output files), :mod:`~skfsi.cli.command` (:class:`Command`), and one module per command
(:mod:`~skfsi.cli.snap`, :mod:`~skfsi.cli.sweep`, :mod:`~skfsi.cli.theory`,
:mod:`~skfsi.cli.shell`, :mod:`~skfsi.cli.drag`, :mod:`~skfsi.cli.valve`,
:mod:`~skfsi.cli.loop`, :mod:`~skfsi.cli.design`).

A command's module imports the solvers it runs inside its run (and outputs) functions, not
at its top: that is the one place of skfsi where function-local imports are the rule, for
the start-up. Every command's parser is built at each start, so ``skfsi --help``, a bad
flag's error and ``skfsi theory`` start without the coupling, the designer, the plots and
the VTU export: ``import skfsi.cli`` takes 0.47-0.72 s wall, with those four 2.9-3.4 s
(a new process each, 2-core x86_64, load ~2). In the library, a function-local import of
a skfsi module carries its reason on its line.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import warnings
from collections.abc import Sequence

from .. import progress
from ..checks import ConvergenceError, SkfsiWarning
from .command import Command
from .files import _FAILED_WRITES, vtu_names
from .flags import (
    add_scene_arguments,
    coupling_arguments,
    coupling_options,
    scene_from_arguments,
    scene_lab,
)
from .output import _finite, epilog, print_report
from .parser import COMMANDS, _parse, build_parser

__all__ = [
    "COMMANDS",
    "Command",
    "add_scene_arguments",
    "build_parser",
    "coupling_arguments",
    "coupling_options",
    "epilog",
    "main",
    "print_report",
    "scene_from_arguments",
    "scene_lab",
    "vtu_names",
]


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = _parse(argv)
    except SystemExit as exc:  # argparse: --help, --version, or one-line usage errors
        return exc.code if isinstance(exc.code, int) else 2
    _FAILED_WRITES.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with progress.quiet() if args.json else contextlib.nullcontext():
                result = args.command_.run(args)
        except (ValueError, ConvergenceError) as exc:
            # Bad input and solvers that do not converge; anything else is a bug.
            message = " ".join(str(exc).split())
            print(f"skfsi: error: {message}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:  # Ctrl-C: one line, no traceback
            note = args.command_.interrupted
            print(f"skfsi: interrupted{': ' + note if note else ''}", file=sys.stderr)
            return 130
    messages = [str(w.message) for w in caught if issubclass(w.category, SkfsiWarning)]
    notes: list[str] = []
    result = {k: _finite(v, k, notes) for k, v in result.items()}
    messages += notes
    for m in messages:
        print(f"skfsi: warning: {m}", file=sys.stderr)
    try:
        if args.json:
            result["warnings"] = messages + _FAILED_WRITES
            print(json.dumps(result, allow_nan=False))
        else:
            report = args.command_.report or print_report
            title = f"{args.command}: {args.command_.help}"
            report(title, result, args.command_.output_list())
        sys.stdout.flush()
    except BrokenPipeError:  # the reader went away (e.g. `| head`): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    for m in _FAILED_WRITES:  # the result is printed; the file the user asked for is not
        print(f"skfsi: error: {m}", file=sys.stderr)
    return 1 if _FAILED_WRITES else 0

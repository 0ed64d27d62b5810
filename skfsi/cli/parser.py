"""The ``skfsi`` parser: its subcommands (``COMMANDS``), no flag taken by its prefix."""

from __future__ import annotations

import argparse
import re
from collections.abc import Sequence

from .. import __version__
from . import design, drag, loop, shell, snap, sweep, theory, valve
from .command import Command
from .output import epilog


class _Parser(argparse.ArgumentParser):
    #: The subcommand whose outputs the epilog lists, built when help is asked for
    #: (a result type's metadata may live in a module slow to import).
    command: Command | None = None

    def error(self, message: str) -> None:  # one line, no usage dump
        self.exit(2, f"skfsi: error: {message} (see '{self.prog} --help')\n")

    def format_help(self) -> str:
        if self.command is not None and self.epilog is None:
            self.epilog = epilog(self.command.output_list())
        return super().format_help()


#: The subcommands, one module each, in the order ``skfsi --help`` lists them.
COMMANDS: list[Command] = [
    snap.COMMAND,
    sweep.COMMAND,
    theory.COMMAND,
    shell.COMMAND,
    drag.COMMAND,
    valve.COMMAND,
    loop.COMMAND,
    design.COMMAND,
]


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="skfsi",
        allow_abbrev=False,  # a prefix is not a flag: `loop --L 10` is not --L-mm
        description="Flow-induced snap-through of a pole-held spherical shell in Stokes pipe "
        "flow (Ledda et al.). SI inside; lab units (mm, MPa, mL/min, deg) in flag names.",
    )
    parser.add_argument("--version", action="version", version=f"skfsi {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for c in COMMANDS:
        p = sub.add_parser(
            c.name,
            allow_abbrev=False,
            help=c.help,
            description=c.help,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        p.command = c  # its epilog lists the outputs (format_help)
        p.add_argument("--json", action="store_true", help="print one JSON object")
        c.arguments(p)
        p.set_defaults(command_=c, parser_=p)
    return parser


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse; an unknown flag is the command's error, with the flag it resembles."""
    import difflib

    args, extra = build_parser().parse_known_args(argv)
    if extra:
        p = args.parser_
        flags = sorted(set(re.findall(r"(?<![\w-])--?[A-Za-z][\w-]*", p.format_help())))
        unknown = next((a for a in extra if a.startswith("-")), extra[0])
        name = unknown.split("=")[0]
        longer = [f for f in flags if f.startswith(name) and f != name and name.startswith("--")]
        close = difflib.get_close_matches(name, flags, n=1, cutoff=0.75)
        hint = f" (did you mean {close[0]}?)" if close else ""
        if longer:  # argparse's prefix matching is off: say so
            hint = f" (flags are not abbreviated: {', '.join(longer)}?)"
        spec = getattr(args, "scene_", None)
        why = dict(spec.refused if spec else ()).get(unknown.split("=")[0].lstrip("-"))
        if why:
            hint = f": {why}"
        p.error(f"unrecognized arguments: {' '.join(extra)}{hint}")
    return args

"""``python -m skfsi.sweep GRID --out DIR ...``: the ``skfsi sweep`` command on its own.

Prints the result of :func:`skfsi.sweep.run` as one JSON object; an error prints one
line on stderr and exits with status 2, as ``skfsi`` does.
"""

from __future__ import annotations

import argparse
import json
import sys

from ..cli import coupling_arguments  # a command line of its own: it may use the CLI's
from . import HELP, add_arguments, run


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m skfsi.sweep", description=HELP, allow_abbrev=False)
    add_arguments(p)
    coupling_arguments(p)
    args = p.parse_args(argv)
    try:
        result = run(args)
    except ValueError as exc:
        print(f"skfsi sweep: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``python -m skfsi.sweep GRID --out DIR ...``: :func:`skfsi.cli.sweep.main`."""

import sys

from ..cli.sweep import main  # a program, not the library: it may use the CLI's

if __name__ == "__main__":
    sys.exit(main())

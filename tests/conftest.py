"""Test-suite settings that keep a test run from writing into the source tree.

pytest's own cache is off in pyproject.toml (``-p no:cacheprovider``); numba's cache
goes to the user's cache folder (skfsi._numba). Here: Hypothesis keeps no example
database (it would be ``.hypothesis/`` in the working directory; a failing example
is printed with the failure instead), and modules imported from here on leave no
bytecode next to their sources.
"""

import sys

from hypothesis import settings

sys.dont_write_bytecode = True
settings.register_profile("skfsi", database=None)
settings.load_profile("skfsi")

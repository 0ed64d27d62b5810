"""Test-suite settings that keep a test run from writing into the source tree.

pytest's own cache is off in pyproject.toml (``-p no:cacheprovider``); numba's cache
goes to the user's cache folder (skfsi._numba). Here: Hypothesis keeps no example
database (a failing example is printed with the failure instead) and its other
storage (``.hypothesis/`` in the working directory by default, e.g. its constants
cache) goes to a per-user temporary folder; modules imported from here on leave no
bytecode next to their sources.
"""

import os
import sys
import tempfile
from pathlib import Path

from hypothesis import settings
from hypothesis.configuration import set_hypothesis_home_dir

sys.dont_write_bytecode = True
_uid = os.getuid() if hasattr(os, "getuid") else "user"
set_hypothesis_home_dir(Path(tempfile.gettempdir()) / f"skfsi-hypothesis-{_uid}")
settings.register_profile("skfsi", database=None)
settings.load_profile("skfsi")

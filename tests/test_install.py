"""An installed copy of skfsi computes without writing into its own directory.

The copy stands for a site-packages install: a fresh process imports it, compiles the
numba kernels and snaps a shell. CI runs as root, for whom a read-only folder is still
writable, so the test compares the package's file listing (names, sizes, mtimes)
before and after instead of relying on permissions; for other users the copy is also
made read-only, as a system install would be.
"""

import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

import skfsi

SNAP = """
{first}
import math
import skfsi
from skfsi.shell import CapModel, snap
from skfsi.shell.element import assemble
res = snap(CapModel(theta=math.radians(60), h_over_R=0.02, elements=40))
print(skfsi.__file__, res.prefactor, sum(assemble.stats.cache_hits.values()))
"""


def listing(root):
    return {
        str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns) for p in root.rglob("*")
    }


def set_writable(root, writable):
    for p in [root, *root.rglob("*")]:
        mode = p.stat().st_mode
        w = stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH
        p.chmod(mode | stat.S_IWUSR if writable else mode & ~w)


def run_fresh(tmp, first=""):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "PYTHON"))}
    env.update(
        PYTHONPATH=str(tmp / "site"),
        PYTHONDONTWRITEBYTECODE="1",
        HOME=str(tmp / "home"),
        XDG_CACHE_HOME=str(tmp / "xdg"),
        MPLBACKEND="Agg",
    )
    p = subprocess.run(
        [sys.executable, "-c", SNAP.format(first=first)],
        env=env,
        cwd=tmp,  # not the repository: "" on sys.path must not find the source tree
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    where, prefactor, hits = p.stdout.split()
    assert Path(where).is_relative_to(tmp / "site"), where  # the copy, not the repository
    return float(prefactor), int(hits)


@pytest.mark.slow
def test_installed_copy_caches_outside_the_package(tmp_path):
    pkg = tmp_path / "site" / "skfsi"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc")
    shutil.copytree(Path(skfsi.__file__).parent, pkg, ignore=ignore)
    before = listing(pkg)
    read_only = hasattr(os, "geteuid") and os.geteuid() != 0
    if read_only:
        set_writable(pkg, False)
    try:
        prefactor, hits = run_fresh(tmp_path)
        assert prefactor == pytest.approx(0.17656, rel=1e-4)  # test_shell's acceptance case
        assert hits == 0  # an empty cache: the kernels were compiled ...
        cache = tmp_path / "xdg" / "skfsi" / "numba"
        assert list(cache.rglob("*.nbi")) and list(cache.rglob("*.nbc"))  # ... and stored here
        assert listing(pkg) == before
        # not numba's own fallback for unwritable packages ($XDG_CACHE_HOME/numba)
        assert not (tmp_path / "xdg" / "numba").exists()
        # numba imported before skfsi: the kernels still come from (and only from) there
        prefactor2, hits = run_fresh(tmp_path, first="import numba")
        assert hits > 0 and prefactor2 == prefactor
        assert listing(pkg) == before
    finally:
        if read_only:
            set_writable(pkg, True)

"""Test-suite settings that keep a test run from writing into the source tree.

pytest's own cache is off in pyproject.toml (``-p no:cacheprovider``); numba's cache
goes to the user's cache folder (skfsi._numba). Here: Hypothesis keeps no example
database (a failing example is printed with the failure instead) and its other
storage (``.hypothesis/`` in the working directory by default, e.g. its constants
cache) goes to a per-user temporary folder; modules imported from here on leave no
bytecode next to their sources.

:func:`sweep_driver` starts a sweep as a user's command (a process group of its own) and
kills what is left of it after the test: the kill harness of tests/test_sweep.py and
tests/test_friction.py. :func:`coupled` is the coarse Fig. 1c level-3 threshold that
tests/test_flow_stiffness.py and tests/test_coupling_newton.py both read, computed once.
"""

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from hypothesis import settings
from hypothesis.configuration import set_hypothesis_home_dir

sys.dont_write_bytecode = True
_uid = os.getuid() if hasattr(os, "getuid") else "user"
set_hypothesis_home_dir(Path(tempfile.gettempdir()) / f"skfsi-hypothesis-{_uid}")
settings.register_profile("skfsi", database=None)
settings.load_profile("skfsi")


def _default_sigint() -> None:
    """In the child, before exec: SIGINT as a terminal's command has it (see below)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def sweep_driver():
    """``start(args, out, records, sleep) -> (proc, env)``: a sweep driver, running.

    ``python -m *args`` in a new session (its process group: the driver and its
    workers), each case slowed by ``sleep`` s (``SKFSI_SWEEP_TEST_SLEEP``), returned once
    ``out/records`` holds ``records`` finished records (at most 120 s; the driver must
    still run then). ``env`` is the environment it ran in. After the test every process
    of each group started is killed (an orphaned worker of a killed driver too).

    The driver gets SIGINT's default disposition, as a shell gives a command it runs in
    a terminal, whatever the test runner's: a script's background job (``pytest &`` in
    ``.ci/run``, no job control) inherits SIGINT *ignored* from bash, a Python started so
    installs no KeyboardInterrupt handler, and a driver of that runner would ignore the
    test's Ctrl-C, finish its sweep and exit 0.
    """
    started: list[subprocess.Popen] = []

    def start(args, out, records: int, sleep: float):
        import skfsi

        root = Path(skfsi.__file__).resolve().parent.parent  # the skfsi under test
        env = {
            **os.environ,
            "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")]),
            "SKFSI_SWEEP_TEST_SLEEP": str(sleep),
        }
        proc = subprocess.Popen(
            [sys.executable, "-m", *map(str, args)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,
            preexec_fn=_default_sigint,
        )
        started.append(proc)
        deadline = time.monotonic() + 120
        finished = 0
        while time.monotonic() < deadline and proc.poll() is None:
            d = Path(out) / "records"
            finished = sum(not p.name.startswith(".") for p in d.iterdir()) if d.is_dir() else 0
            if finished >= records:
                break
            time.sleep(0.02)
        assert proc.poll() is None, proc.communicate()
        assert finished >= records, f"{finished} of {records} records after 120 s"
        return proc, env

    yield start
    for proc in started:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:  # the group is gone
            pass
        if proc.returncode is None:
            proc.communicate()


#: The coarse coupled problem of the ``coupled`` fixture: shell elements and the flow
#: mesh's size factor.
COARSE_ELEMENTS = 16
COARSE_SIZE = 1.5


@pytest.fixture(scope="session")
def coupled():
    """``(scene, model, domain, threshold)``: the Fig. 1c shell's level-3 threshold on a
    coarse shell (:data:`COARSE_ELEMENTS`) and flow mesh (:data:`COARSE_SIZE`), computed
    once for the test files that read it (tests/test_flow_stiffness.py,
    tests/test_coupling_newton.py; none changes it)."""
    # imported here, after sys.dont_write_bytecode: no bytecode next to skfsi's sources
    from skfsi.coupling import CouplingOptions
    from skfsi.coupling.coupled import coupled_threshold
    from skfsi.flow import FlowDomain
    from skfsi.mesh import GradedSpec
    from skfsi.scene import fig1c_scene
    from skfsi.shell import CapModel

    scene = fig1c_scene()
    model = CapModel.from_shell(scene.shell, COARSE_ELEMENTS)
    domain = FlowDomain.from_scene(scene, GradedSpec(size=COARSE_SIZE))
    res = coupled_threshold(model, scene.scales.R_over_Rc, CouplingOptions(), domain)
    return scene, model, domain, res

"""validation/run_all.py's forked scripts: each one's exit status, log and isolation."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

VALIDATION = Path(__file__).parents[1] / "validation"

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="no os.fork here")

SCRIPT = """
import atexit, os, signal, subprocess, sys, threading, time
import skfsi.progress
atexit.register(lambda: print("exit functions ran"))
threading.Thread(target=lambda: (time.sleep(0.2), print("thread joined"))).start()
print("argv", sys.argv[1:], __name__)
subprocess.run([sys.executable, "-c", "print('grandchild')"], check=True)
skfsi.progress.CHANGED_BY_THE_CHILD = True
what = sys.argv[1]
if what == "exit":
    sys.exit(3)
if what == "message":
    sys.exit("a message")
if what == "raise":
    raise ValueError("boom")
if what == "kill":
    os.kill(os.getpid(), signal.SIGKILL)
"""


@pytest.fixture(scope="module")
def run_all():
    sys.path.insert(0, str(VALIDATION))  # run_all imports _common from its folder
    try:
        spec = importlib.util.spec_from_file_location("run_all", VALIDATION / "run_all.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.path.remove(str(VALIDATION))


def forked(run_all, tmp_path, what: str) -> tuple[int, str]:
    from skfsi.progress import Progress

    script = tmp_path / "script.py"
    script.write_text(SCRIPT)
    log_path = tmp_path / f"{what}.log"
    with open(log_path, "w") as log:
        child = run_all.start([sys.executable, str(script), what], log, Progress(1), True)
        while True:
            try:
                code = child.wait(timeout=1.0)
                break
            except subprocess.TimeoutExpired:
                pass
    return code, log_path.read_text()


@pytest.mark.parametrize(
    "what, status", [("ok", 0), ("exit", 3), ("message", 1), ("raise", 1), ("kill", -9)]
)
def test_exit_status_and_log(run_all, tmp_path, what, status):
    """The child's status is the interpreter's for the same script (a signal: minus its
    number); its output, its subprocesses' and its traceback are in its log; its threads
    are joined and its exit functions run, as at an interpreter's exit."""
    import skfsi.progress

    code, log = forked(run_all, tmp_path, what)
    assert code == status
    assert "grandchild" in log
    assert not hasattr(skfsi.progress, "CHANGED_BY_THE_CHILD")  # the parent's modules
    if what != "kill":  # killed, its buffered output is lost, as an interpreter's would be
        assert f"argv ['{what}'] __main__" in log
        assert "thread joined" in log and log.rstrip().endswith("exit functions ran")
    if what == "message":
        assert "a message" in log
    if what == "raise":
        # from the script's own frame on, as `python script.py` prints it
        assert "ValueError: boom" in log and "runpy" not in log

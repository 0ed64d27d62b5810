"""skfsi.progress: a progress line where someone watches, nothing elsewhere."""

from __future__ import annotations

import io
import os
import pty
import select
import subprocess
import sys

import pytest

from skfsi.progress import Progress, duration, quiet


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_counted_line_on_a_terminal():
    tty = Tty()
    with Progress(4, "sweep", unit="cases", failures=True, stream=tty) as bar:
        bar.update(failed=True)
        bar.update(n=3, note="the rest")
    text = tty.getvalue()
    assert text.startswith("\rsweep: 1/4 done, 1 failed, 3 left, ")
    last = text.rstrip("\n").split("\r")[-1]
    assert last.startswith("sweep: 4/4 done, 1 failed, 0 left, ") and "cases/s" in last
    assert last.rstrip().endswith("- the rest") and text.endswith("\n")  # kept


def test_steps_without_a_total_are_erased_and_messages_go_above():
    tty, out = Tty(), io.StringIO()
    bar = Progress(None, "design", stream=tty, keep=False)
    bar.note("level-1 search")
    bar.write("a line of output", file=out)
    bar.note("confirming at level 2")
    bar.close()
    text = tty.getvalue()
    assert "\rdesign: level-1 search, 0 s" in text and "\rdesign: confirming at level 2" in text
    assert text.endswith("\r") and not text.endswith("\n")  # erased, nothing left behind
    assert out.getvalue() == "a line of output\n"


def test_nothing_off_a_terminal_inside_quiet_or_when_disabled():
    pipe = io.StringIO()  # isatty() is False
    for bar in (
        Progress(3, "x", stream=pipe),
        Progress(3, "x", stream=Tty(), enabled=False),
        Progress(0, "x", stream=Tty()),  # nothing to do
    ):
        bar.update()
        bar.note("n")
        bar.close()
        assert bar.stream.getvalue() == ""
    tty = Tty()
    with quiet():
        bar = Progress(3, "x", stream=tty)
        bar.update()
        bar.close()
    assert tty.getvalue() == ""
    # the default stream is stderr, and it is drawn only if stdout is a terminal too
    assert not Progress(3, "x").enabled  # pytest captures both
    assert duration(42) == "42 s" and duration(210) == "3.5 min" and duration(4320) == "1.2 h"


def _in_a_terminal(argv: list[str]) -> str:
    """Run ``argv`` with stdout and stderr on a pseudo-terminal; what it wrote."""
    master, slave = pty.openpty()
    proc = subprocess.Popen(argv, stdout=slave, stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    chunks = []
    while True:
        ready, _, _ = select.select([master], [], [], 120)
        if not ready:
            break
        try:
            data = os.read(master, 4096)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(60)
    os.close(master)
    return b"".join(chunks).decode(errors="replace")


@pytest.mark.slow
def test_the_command_line_shows_it_on_a_terminal_and_never_with_json():
    cmd = [sys.executable, "-m", "skfsi", "snap", "--level", "0", "1"]
    shown = _in_a_terminal(cmd)
    assert "\rsnap: 0/2 done" in shown and "level 1, shell, uniform FE disk pressure" in shown
    assert "skfsi snap:" in shown  # the report follows
    as_json = _in_a_terminal([*cmd, "--json"])
    assert "snap: 0/2" not in as_json and as_json.lstrip().startswith("{")


def test_a_compile_replaces_the_rate_by_a_notice(monkeypatch):
    """While numba compiles one of skfsi's kernels (a cache miss), the open lines say so
    instead of a rate; after it, the rate is back. Fails before issue 23: the line kept
    its last rate ("398 levels/s, 0 s left") through the compile."""
    import numba

    from skfsi import _numba, progress

    _numba.load()  # numba with skfsi's listener (a kernel's first call does it)

    def kernel(x):
        return x + 1.0

    kernel.__module__ = "skfsi.shell.fake"  # the listener tells skfsi's kernels by module
    stream = io.StringIO()
    seen = []
    real = progress.compiling

    def spy(what, stream=None):
        real(what, stream)
        seen.append((what, bar.line()))

    monkeypatch.setattr(progress, "compiling", spy)
    with progress.Progress(4, "snap", unit="levels", stream=stream, enabled=True) as bar:
        bar.update()
        numba.njit(kernel)(1.0)  # no cache: always compiles
    assert seen[0] == ("shell kernels", seen[0][1])
    assert "compiling the shell kernels (first run only) ..." in seen[0][1]
    assert "levels/s" not in seen[0][1]
    assert seen[-1][0] is None and "levels/s" in seen[-1][1]
    assert "compiling the shell kernels (first run only)" in stream.getvalue()


def test_the_rate_after_a_compile_leaves_the_compile_out(monkeypatch):
    """Kernels compile one by one: between two, the line's rate must not count the
    compile's seconds (a fresh install showed "0.068 levels/s, 44 s left" for a job of
    seconds). Two items in 0.05 s of work around a 1 s "compile" are ~40 items/s, not 2."""
    from skfsi import progress

    clock = [100.0]
    monkeypatch.setattr(progress.time, "perf_counter", lambda: clock[0])
    monkeypatch.setattr(progress, "_COMPILE_SECONDS", 0.0)
    monkeypatch.setattr(progress, "_COMPILE_T0", None)
    stream = io.StringIO()
    with progress.Progress(4, "snap", unit="levels", stream=stream, enabled=True) as bar:
        clock[0] += 0.025
        bar.update()
        progress.compiling("shell kernels")
        clock[0] += 1.0
        progress.compiling(None)
        clock[0] += 0.025
        bar.update()
        line = bar.line()
    rate = float(line.split("levels/s")[0].split()[-1])
    assert rate == pytest.approx(2 / 0.05, rel=1e-9)


def test_a_compile_without_a_line_is_noticed_once(monkeypatch):
    """With no line open, the notice goes to a watched stream once per process, and
    never inside quiet() (--json)."""
    from skfsi import progress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    monkeypatch.setattr(progress, "_NOTICED", False)
    out = Tty()
    with progress.quiet():
        progress.compiling("shell kernels", out)
    progress.compiling(None, out)
    assert out.getvalue() == ""
    for _ in range(2):
        progress.compiling("shell kernels", out)
        progress.compiling(None, out)
    assert out.getvalue() == "skfsi: compiling the shell kernels (first run only) ...\n"

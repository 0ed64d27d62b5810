"""A one-line progress display for work a user waits for (sweeps, designs, coupled snaps).

>>> from skfsi.progress import Progress
>>> with Progress(12, "sweep", unit="cases") as bar:      # doctest: +SKIP
...     for case in cases:
...         bar.update(failed=not run(case))
>>> with Progress(None, "design") as bar:                 # doctest: +SKIP
...     bar.note("level-1 search")                        # what it is doing now
...     ...

The line is drawn on stderr over itself (a carriage return), at most 10 times a second:
``label: done/total done, failed, left, rate, time left`` (with a ``total``) or
``label: note, elapsed`` (without), followed by the current note. It is drawn only
where someone watches: when stderr and stdout are terminals (a stream passed
explicitly: when it is one), and never inside :func:`quiet` (``--json``: the command
line's output is for programs). No dependency; the display never changes a result.

While numba compiles skfsi's kernels (a cold cache: the first run only), the lines say
so instead of a rate that the compile's seconds make meaningless: :func:`compiling`,
called by :mod:`skfsi._numba` around each compile, redraws every open line as
``label: compiling the shell kernels (first run only) ..., elapsed``; with no line
open, a watched stderr gets that notice once per process.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Iterator
from typing import TextIO

__all__ = ["Progress", "compiling", "quiet", "duration"]

_QUIET = 0
#: The open (enabled, not closed) progress lines, which a compile's notice redraws.
_OPEN: list[Progress] = []
#: What is being compiled now (None: nothing), and whether the notice without a line was
#: already written in this process.
_COMPILING: str | None = None
_NOTICED = False
_CALLS = 0  # calls of compiling(): a ticker stops at the next one
#: Seconds spent compiling in this process so far, and when the open compile began: a
#: line's rate leaves them out (kernels compile one by one: between two, a rate over the
#: elapsed time would promise a compile's seconds per item)
_COMPILE_SECONDS = 0.0
_COMPILE_T0: float | None = None


def compiling(what: str | None, stream: TextIO | None = None) -> None:
    """Say that ``what`` (``"shell kernels"``) is being compiled, or (None) that it is done.

    Every open progress line is redrawn with the notice (and, at the end, without it);
    with none open, the notice is written once per process to ``stream`` (stderr) when
    someone watches it (as :class:`Progress` decides) and not inside :func:`quiet`.
    """
    global _COMPILING, _NOTICED, _CALLS, _COMPILE_SECONDS, _COMPILE_T0
    _COMPILING = what
    _CALLS += 1
    now = time.perf_counter()
    if _COMPILE_T0 is not None:
        _COMPILE_SECONDS += now - _COMPILE_T0
    _COMPILE_T0 = now if what is not None else None
    for bar in list(_OPEN):
        bar._draw(force=True)
    if what is not None and _OPEN:
        # a kernel compiles for seconds in one call: the lines' elapsed time goes on
        threading.Thread(target=_tick, args=(_CALLS,), daemon=True).start()
    if what is None or _OPEN or _NOTICED or _QUIET:
        return
    out = sys.stderr if stream is None else stream
    if _watched(out, stream is not None):
        _NOTICED = True
        out.write(f"skfsi: compiling the {what} (first run only) ...\n")
        out.flush()


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """No progress display inside the block (the command line runs ``--json`` in one)."""
    global _QUIET
    _QUIET += 1
    try:
        yield
    finally:
        _QUIET -= 1


def _compile_seconds() -> float:
    """Seconds compiled in this process so far, the open compile included."""
    open_one = 0.0 if _COMPILE_T0 is None else time.perf_counter() - _COMPILE_T0
    return _COMPILE_SECONDS + open_one


def _watched(stream: TextIO, explicit: bool) -> bool:
    try:
        if not stream.isatty():
            return False
        return explicit or sys.stdout.isatty()
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


def _tick(call: int, every: float = 1.0) -> None:
    """Redraw the open lines every ``every`` seconds until the next :func:`compiling`."""
    while True:
        time.sleep(every)
        if _CALLS != call or not _OPEN:
            return
        for bar in list(_OPEN):
            bar._draw(force=True)


class Progress:
    """A progress line on ``stream`` (stderr), or nothing (see the module docstring).

    Parameters
    ----------
    total : int or None
        Items to do; None for work counted in steps of unknown number (only notes).
    label : str
        The line's start (``"sweep"``).
    unit : str
        What an item is, for the rate (``"cases"``: ``1.2 cases/s``).
    stream : file, optional
        Where to draw (default stderr).
    enabled : bool, optional
        Force the display on or off (default: see the module docstring).
    failures : bool
        Count the failed items in the line (``update(failed=True)``).
    keep : bool
        Leave the last line on :meth:`close` (a newline) instead of erasing it.
    """

    def __init__(
        self,
        total: int | None,
        label: str = "",
        *,
        unit: str = "",
        stream: TextIO | None = None,
        enabled: bool | None = None,
        failures: bool = False,
        keep: bool = True,
    ) -> None:
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            enabled = _watched(self.stream, stream is not None)
        self.enabled = bool(enabled) and not _QUIET and (total is None or total > 0)
        self.total, self.label, self.unit, self.keep = total, label, unit, keep
        self.failures = failures
        self.done = self.failed = 0
        self.text = ""
        self.t0 = time.perf_counter()
        self._compiled0 = _compile_seconds()
        self._last = -1.0
        self._width = 0
        if self.enabled:
            _OPEN.append(self)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def update(self, n: int = 1, *, failed: bool = False, note: str | None = None) -> None:
        """``n`` more items done (``failed``: one of them failed); a new note if given."""
        self.done += n
        self.failed += bool(failed)
        if note is not None:
            self.text = note
        self._draw(force=self.total is not None and self.done >= self.total)

    def note(self, text: str) -> None:
        """Say what is being done now (drawn at once)."""
        self.text = text
        self._draw(force=True)

    def line(self) -> str:
        """The line as it is drawn now (without its carriage return)."""
        elapsed = max(time.perf_counter() - self.t0, 1e-9)
        if _COMPILING is not None:
            done = "" if self.total is None else f"{self.done}/{self.total} done, "
            return f"{self.label}: {done}compiling the {_COMPILING} (first run only) ..., " + (
                f"{duration(elapsed)}"
            )
        if self.total is None:
            return f"{self.label}: {self.text or 'working'}, {duration(elapsed)}"
        work = max(elapsed - (_compile_seconds() - self._compiled0), 1e-9)
        rate = self.done / work
        left = self.total - self.done
        eta = "?" if rate <= 0 else duration(left / rate)
        unit = f" {self.unit}" if self.unit else ""
        out = f"{self.label}: {self.done}/{self.total} done, "
        out += f"{self.failed} failed, " if self.failures else ""
        out += f"{left} left, {rate:.3g}{unit}/s, {eta} left"
        return out + (f" - {self.text}" if self.text else "")

    def _draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < 0.1:
            return
        self._last = now
        text = self.line()
        pad = " " * max(self._width - len(text), 0)  # cover a longer previous line
        self._width = len(text)
        self.stream.write(f"\r{text}{pad}   ")
        self.stream.flush()

    def write(self, message: str, file: TextIO | None = None) -> None:
        """Print ``message`` (on stdout) above the progress line, which is then redrawn."""
        drawn = self.enabled and self._last >= 0
        if drawn:
            self.stream.write("\r" + " " * (self._width + 3) + "\r")
            self.stream.flush()
        print(message, file=sys.stdout if file is None else file, flush=True)
        if drawn:
            self._draw(force=True)

    def close(self) -> None:
        """End the line: a newline (``keep``) or erase it."""
        if self in _OPEN:
            _OPEN.remove(self)
        if not self.enabled or self._last < 0:
            return
        if self.keep:
            self.stream.write("\n")
        else:
            self.stream.write("\r" + " " * (self._width + 3) + "\r")
        self.stream.flush()
        self._last = -1.0


def duration(s: float) -> str:
    """A duration for people: ``42 s``, ``3.5 min``, ``1.2 h``."""
    if s < 60:
        return f"{s:.0f} s"
    if s < 3600:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"

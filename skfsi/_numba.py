"""Where numba keeps the compiled shell kernels: outside the package directory.

numba's default for ``@njit(cache=True)`` is a ``__pycache__`` folder next to the
source file, i.e. inside the installed package (site-packages, or the repository for
an editable install). That writes into a source tree, and a read-only install falls
back to numba's own per-user folder only after a failed write attempt. skfsi instead
decorates its kernels with :func:`njit` from this module, which puts the cache in

1. ``$NUMBA_CACHE_DIR`` (or ``numba.config.CACHE_DIR``) when the user has set it:
   numba's own setting always wins;
2. otherwise ``$XDG_CACHE_HOME/skfsi/numba``, or ``~/.cache/skfsi/numba`` when
   ``XDG_CACHE_HOME`` is unset or not absolute, created if needed;
3. otherwise (that folder cannot be written) ``<tempdir>/skfsi-numba-<uid>``;
4. and if none of these can be written, numba's default chain.

numba reads ``numba.config.CACHE_DIR`` once per function, when ``njit(cache=True)``
builds the dispatcher (``FunctionCache`` -> ``UserProvidedCacheLocator.from_function``
in ``numba/core/caching.py``; ``_UserProvidedCacheLocator`` before numba 0.62), and
keeps the path in the locator. So the setting is applied only around skfsi's own
decorations and restored afterwards: it works whether or not numba was imported
first, and numba functions of the user or of other packages keep numba's defaults.
To clear the cache, delete the folder; :func:`cache_dir` names it.

A compile (a kernel not in the cache yet: the first run, or after an upgrade) takes
seconds per kernel: a listener on numba's ``"numba:compile"`` event (fired on a cache
miss only, not on a cache load) tells :func:`skfsi.progress.compiling` while one of
skfsi's kernels compiles, so that the progress display says so ("compiling the shell
kernels (first run only) ...") instead of a rate.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numba
from numba.core import config as _config
from numba.core import errors as _errors
from numba.core import event as _event

from . import progress

__all__ = ["cache_dir", "njit"]


def _kernels_of(module: str) -> str | None:
    """What the kernels of ``module`` are called in the notice (None: not skfsi's)."""
    parts = module.split(".")
    if parts[0] != "skfsi":
        return None
    part = parts[1] if len(parts) > 2 else "geometry"
    return {"shell": "shell kernels", "mesh": "mesh kernels", "flow": "flow kernels"}.get(
        part, "numba kernels"
    )


#: The methods of numba's message highlighting (``numba.core.errors.termcolor()``).
_MARKUP = ("code", "errmsg", "filename", "indicate", "highlight", "reset")


def _plain(msg):
    return msg


def _plain_messages(on: bool) -> None:
    """numba's error-message highlighting off (``on``) or back on, in this process.

    Typing a call, numba tries overload after overload and builds an error message for
    each one it rejects; its highlighting (even in the default "no_color" scheme) wraps
    every message in colorama's terminal state: 6163 messages, 0.23 s of the 5.05 s CPU
    that ``element.assemble``'s cold compile takes (~5 %, as over the main job's ~26 s).
    The instance numba's modules hold is changed in place, only while skfsi's kernels
    compile: an error numba raises there is the same text without the bold markup.
    """
    try:
        scheme = _errors.termcolor()
    except Exception:  # numba changed how it highlights: nothing to turn off
        return
    for name in _MARKUP:
        try:
            if on:
                setattr(scheme, name, _plain)
            else:
                vars(scheme).pop(name, None)
        except (AttributeError, TypeError):  # a scheme without instance attributes
            return


class _CompileNotice(_event.Listener):
    """Tells :func:`skfsi.progress.compiling` while skfsi's kernels compile (nested compiles
    of the kernels a kernel calls count once), with numba's message highlighting off."""

    def __init__(self) -> None:
        self.depth = 0

    def on_start(self, event) -> None:
        what = _kernels_of(getattr(event.data["dispatcher"].py_func, "__module__", "") or "")
        if what is None:
            return
        self.depth += 1
        if self.depth == 1:
            _plain_messages(True)
            progress.compiling(what)

    def on_end(self, event) -> None:
        what = _kernels_of(getattr(event.data["dispatcher"].py_func, "__module__", "") or "")
        if what is None:
            return
        self.depth -= 1
        if self.depth == 0:
            _plain_messages(False)
            progress.compiling(None)


_event.register("numba:compile", _CompileNotice())


#: Folders found writable in this process: the test (a mkdir and a temporary file) is made
#: once, not for each of the ~50 kernels decorated at import (0.4 ms each).
_WRITABLE: set[str] = set()


def _writable(path: Path) -> bool:
    if str(path) in _WRITABLE:
        return True
    try:
        path.mkdir(parents=True, exist_ok=True)
        # the test numba itself makes before it uses a cache folder
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    _WRITABLE.add(str(path))
    return True


def _user_choice() -> str:
    env = os.environ.get("NUMBA_CACHE_DIR", "")
    if env:
        return env
    # set in code, or through numba's .numba_config.yaml
    return _config.CACHE_DIR or ""


def cache_dir() -> str | None:
    """The folder skfsi's kernels are cached in (None: numba's default chain)."""
    chosen = _user_choice()
    if chosen:
        return chosen
    candidates = []
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    try:
        base = Path(xdg) if os.path.isabs(xdg) else Path.home() / ".cache"
        candidates.append(base / "skfsi" / "numba")
    except RuntimeError:  # no home directory to be found
        pass
    user = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    candidates.append(Path(tempfile.gettempdir()) / f"skfsi-numba-{user}")
    for path in candidates:
        if _writable(path):
            return str(path)
    return None


def njit(*args, **kwargs):
    """``numba.njit`` whose ``cache=True`` writes to :func:`cache_dir`, not the package."""
    if not kwargs.get("cache"):
        return numba.njit(*args, **kwargs)
    func = args[0] if args and callable(args[0]) else None
    sigs = args[1:] if func is not None else args

    def decorate(f):
        before, where = _config.CACHE_DIR, cache_dir()
        if where is not None:
            _config.CACHE_DIR = where
        try:
            return numba.njit(*sigs, **kwargs)(f)
        finally:
            _config.CACHE_DIR = before

    return decorate(func) if func is not None else decorate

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

numba is imported when one of skfsi's kernels is first called, not when its module is
imported: :func:`njit` returns a :class:`Kernel` that builds numba's dispatcher on its
first call (the decoration, the listener and ``import numba``, ~0.25 s, then; numba's
registries load on the first call of any dispatcher, another ~0.2 s). A command that
calls no kernel (``skfsi drag``, ``skfsi theory``, ``--help``) never imports numba. A
kernel called by a kernel is resolved by numba from the caller's module globals when the
caller compiles: building a kernel's dispatcher puts the dispatcher of every
:class:`Kernel` in its module's globals in their place first. :func:`load` imports numba
and registers the listener without a kernel.
"""

from __future__ import annotations

import functools
import os
import sys
import tempfile
from pathlib import Path

from . import progress

__all__ = ["Kernel", "cache_dir", "load", "njit"]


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
    from numba.core import errors

    try:
        scheme = errors.termcolor()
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


class _CompileNotice:
    """Tells :func:`skfsi.progress.compiling` while skfsi's kernels compile (nested compiles
    of the kernels a kernel calls count once), with numba's message highlighting off.
    (Made a ``numba.core.event.Listener`` by :func:`load`: numba is not imported here.)"""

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


_LOADED: list = []


def load():
    """numba, imported, with the compile notice's listener registered (once)."""
    if not _LOADED:
        import numba
        from numba.core import event

        listener = type("CompileNotice", (_CompileNotice, event.Listener), {})()
        event.register("numba:compile", listener)
        _LOADED.append(numba)
    return _LOADED[0]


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
    return load().config.CACHE_DIR or ""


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


def _dispatcher(func, sigs: tuple, kwargs: dict):
    """``numba.njit(*sigs, **kwargs)(func)``, with ``cache=True`` in :func:`cache_dir`."""
    numba = load()
    if not kwargs.get("cache"):
        return numba.njit(*sigs, **kwargs)(func)
    from numba.core import config

    before, where = config.CACHE_DIR, cache_dir()
    if where is not None:
        config.CACHE_DIR = where
    try:
        return numba.njit(*sigs, **kwargs)(func)
    finally:
        config.CACHE_DIR = before


class Kernel:
    """A numba kernel whose dispatcher (and numba) is made on its first call.

    Calls, ``py_func`` and every attribute of numba's dispatcher (``signatures``,
    ``compile``, ...) go to :meth:`dispatcher`; the name, docstring and module are the
    function's.
    """

    def __init__(self, func, sigs: tuple = (), kwargs: dict | None = None) -> None:
        functools.update_wrapper(self, func)
        self.py_func = func
        self._sigs, self._kwargs = sigs, dict(kwargs or {})
        self._built = None

    def dispatcher(self):
        """numba's dispatcher of this kernel, made on the first call (numba imported)."""
        if self._built is None:
            self._built = _dispatcher(self.py_func, self._sigs, self._kwargs)
            # numba types a call of another kernel from the caller's module globals when
            # the caller compiles: there it must be a dispatcher, not this wrapper
            names = self.py_func.__globals__
            for name, value in list(names.items()):
                if isinstance(value, Kernel):
                    names[name] = value.dispatcher()
        return self._built

    def __call__(self, *args, **kwargs):
        return self.dispatcher()(*args, **kwargs)

    def __getattr__(self, name: str):
        if name.startswith("__") or name in ("_built", "_sigs", "_kwargs", "py_func"):
            raise AttributeError(name)
        return getattr(self.dispatcher(), name)

    def __reduce__(self):  # by reference, as a function is pickled
        return (_kernel_named, (self.__module__, self.__qualname__))

    def __repr__(self) -> str:
        return f"<skfsi kernel {self.__module__}.{self.__qualname__}>"


def _kernel_named(module: str, qualname: str):
    """The kernel ``module.qualname`` (what a pickled :class:`Kernel` becomes)."""
    obj = sys.modules.get(module) or __import__(module, fromlist=["_"])
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def njit(*args, **kwargs):
    """``numba.njit`` made on the first call (:class:`Kernel`), whose ``cache=True``
    writes to :func:`cache_dir`, not the package."""
    func = args[0] if args and callable(args[0]) else None
    sigs = args[1:] if func is not None else args

    def decorate(f):
        return Kernel(f, sigs, kwargs)

    return decorate(func) if func is not None else decorate

"""What a worker runs: one case from plain data to a plain record.

Workers (a spawned process of the local pool, or a Dask worker) receive a case's
:meth:`~skfsi.sweep.grid.Case.payload` (str, int, float, None) and import skfsi
themselves: numba functions do not pickle well, and unpickling one recompiles it.
Every exception of the computation (``ValueError``, ``ConvergenceError``,
``CouplingError``, ...) is caught and returned as the case's error: only a dead
process escapes :func:`run_case`.

Thread counts: the driver sets ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``,
``MKL_NUM_THREADS`` and ``NUMBA_NUM_THREADS`` to 1 in its own environment before it
starts workers (:data:`THREAD_VARIABLES`), so that each spawned process has them from
its first instruction, before numpy is imported; a ``LocalCluster`` started by the
sweep inherits them the same way. A Dask worker on a remote cluster gets the first
three from its nanny; set ``NUMBA_NUM_THREADS=1`` in its environment yourself (skfsi's
numba kernels are serial, so it only matters for code that is not).

Test hooks (environment variables read by the worker, for ``tests/test_sweep.py``;
they do nothing unless set):

``SKFSI_SWEEP_TEST_CRASH``
    Comma-separated case keys: a worker starting one of them dies at once with
    ``os._exit(1)``, as a segfault or an out-of-memory kill would. The word ``start``
    makes every worker die on its first task (:func:`ping`), as if it could not start.
``SKFSI_SWEEP_TEST_SLEEP``
    Seconds to sleep before each case (to kill a sweep midway).
``SKFSI_SWEEP_TEST_LOG``
    A file to which every case start appends one line, its key (counts the attempts).
"""

from __future__ import annotations

import datetime
import os
import socket
import threading
import time
import warnings

from .. import __version__
from ..scene import fig1c_scene
from .grid import PATH_SETTING, scene_from_si

#: Set to "1" in every worker's environment before numpy is imported.
THREAD_VARIABLES = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "NUMBA_NUM_THREADS",
)

__all__ = ["THREAD_VARIABLES", "ping", "run_case", "task_function", "warm", "record_of"]


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _worker_info() -> dict:
    return {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "threads": {v: os.environ.get(v) for v in THREAD_VARIABLES},
    }


def record_of(payload: dict, **fields) -> dict:
    """A record: the case's inputs and ``fields`` (status, result or error, ...)."""
    rec = {
        "key": payload["key"],
        "status": None,
        "level": payload["level"],
        "inputs": payload["inputs"],
        "scene": payload["si"],
        "settings": payload["settings"],
        "version": payload["version"],
        "result": None,
        "error": None,
        "warnings": [],
        "attempts": 1,
        "seconds": None,
        "finished": _now(),
        "worker": None,
    }
    if payload.get("task") is not None:
        rec["task"] = payload["task"]
    rec.update(fields)
    return rec


def _crash_hook() -> list[str]:
    return [k.strip() for k in os.environ.get("SKFSI_SWEEP_TEST_CRASH", "").split(",")]


def _hooks(key: str) -> None:
    log = os.environ.get("SKFSI_SWEEP_TEST_LOG")
    if log:
        with open(log, "a") as f:
            f.write(key + "\n")
    if key in _crash_hook():
        os._exit(1)
    sleep = os.environ.get("SKFSI_SWEEP_TEST_SLEEP")
    if sleep:
        time.sleep(float(sleep))


def task_function(task: str):
    """The function named ``"module:function"`` (imported here, in the worker).

    It is called as ``function(scene, level, settings)`` with the case's
    :class:`~skfsi.Scene`, its level and its numerical settings, and returns the case's
    result as a dict of plain values. The module must be importable where the case runs
    (a spawned pool's workers have the driver's ``sys.path``).
    """
    import importlib

    module, sep, name = str(task).partition(":")
    if not sep or not module or not name:
        raise ValueError(f"task = {task!r} is not 'module:function'")
    return getattr(importlib.import_module(module), name)


def run_case(payload: dict) -> dict:
    """Compute one case; return its record (plain data), ok or failed.

    Parameters
    ----------
    payload : dict
        ``key``, ``level``, ``inputs`` (lab units), ``si`` (the scene, SI),
        ``settings`` (``elements``, ``acceleration``, ``tol``) and ``version``.
    """
    t0 = time.perf_counter()
    key = payload["key"]
    _hooks(key)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            # lazy: a spawned worker answers ping and watches its parent before it loads
            # the solvers (import skfsi.coupling: ~9 s at load 8, skfsi.sweep 1.3 s)
            from ..coupling import predict_threshold
            from ..coupling.options import options_from_settings

            if __version__ != payload["version"]:
                raise RuntimeError(
                    f"version: the worker has skfsi {__version__}, the case was keyed for "
                    f"{payload['version']}"
                )
            scene = scene_from_si(payload["si"])
            s = payload["settings"]
            if payload.get("task") is not None:
                result = dict(task_function(payload["task"])(scene, payload["level"], s))
                result.setdefault("level", payload["level"])
            else:
                options = options_from_settings(s)
                res = predict_threshold(
                    scene,
                    payload["level"],
                    options=options,
                    elements=s.get("elements"),
                    axisymmetric=s.get(PATH_SETTING, True),
                )
                result = res.as_dict()
            error, status = None, "ok"
        except Exception as exc:  # every failure of the case is its record
            result, status = None, "failed"
            error = {"type": type(exc).__name__, "message": str(exc)}
    said = list(
        dict.fromkeys(str(w.message) for w in caught if w.category.__module__.startswith("skfsi"))
    )
    return record_of(
        payload,
        status=status,
        result=result,
        error=error,
        warnings=said,
        seconds=time.perf_counter() - t0,
        worker=_worker_info(),
    )


def watch_parent(pid: int, period: float = 0.5) -> None:
    """Exit this worker once its driver ``pid`` is gone (the pool's initializer).

    A SIGKILLed driver cannot shut its pool down, and a worker busy with a case would
    compute on, orphaned, until the case ends (it writes nothing: only the driver writes
    records, but it holds a core). A daemon thread polls the parent's pid instead.
    Ctrl-C, which a terminal sends to the whole process group, is ignored here: the
    driver stops the pool (a worker's KeyboardInterrupt would print its traceback).
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == pid:
            time.sleep(period)
        os._exit(1)

    threading.Thread(target=watch, name="skfsi-watch-parent", daemon=True).start()


def ping() -> int:
    """A task that does nothing: whether a new pool's workers start at all."""
    if "start" in _crash_hook():
        os._exit(1)
    return os.getpid()


def warm() -> float:
    """Compile (or load) the numba cache once: one tiny level-1 snap. Returns seconds.

    Run by the driver before workers start, so that they find a complete cache and
    do not all compile and write it at the same time (concurrent writes to one numba
    cache have crashed processes).
    """
    t0 = time.perf_counter()
    from ..coupling import predict_threshold  # lazy, as in run_case

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        predict_threshold(fig1c_scene(), 1, elements=8)
    return time.perf_counter() - t0

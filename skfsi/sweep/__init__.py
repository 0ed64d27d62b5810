"""Sweeps that lose nothing: many scenes at any model level, resumable after a kill.

>>> from skfsi.sweep import sweep                                   # doctest: +SKIP
>>> sweep("grid.csv", levels=[0, 1], out="runs/a")                  # doctest: +SKIP
{'cases': 12, 'computed': 12, 'skipped': 0, 'failed': 0, ...}

or ``skfsi sweep grid.csv --level 0 1 --out runs/a [--scheduler ADDRESS | --local-cluster N]``.

Cases
    A grid file (:func:`~skfsi.sweep.grid.read_grid`: CSV, one scene per row, or TOML)
    whose columns are the scene flags of ``skfsi theory`` without the dashes, in lab
    units (``theta-deg,h-mm,Rc-mm``; a missing column takes the flag's default, the
    paper's Fig. 1c experiment), times the levels (:func:`skfsi.coupling.predict_threshold`).
    A case's key is the sha256 (first 16 hex digits) of its canonical inputs: the full SI
    scene (floats exactly, ``float.hex``), the level, the numerical settings the level
    uses (``elements``; ``acceleration`` and ``tol`` for levels 2, 3) and
    ``skfsi.__version__`` (:func:`~skfsi.sweep.grid.case_key`).
Tasks
    ``sweep(..., task="module:function")`` computes ``function(scene, level, settings)``
    (a dict of plain values) for each case instead of the level's threshold, with the
    same store, resume and executors; the task is part of the keys (a sweep without one
    keeps the keys it always had). :func:`records` gives a grid's cases with their
    records, in the grid's order (the validation scripts plot from them).
Executors
    A local process pool by default (``ProcessPoolExecutor``, spawn start method,
    ``OMP/OPENBLAS/MKL/NUMBA_NUM_THREADS=1`` in each worker's environment from its
    start), Dask distributed with ``scheduler=ADDRESS`` or ``local_cluster=N``, or the
    driver itself with ``workers=0``; the same records either way. Workers get plain
    data and import skfsi themselves; the driver fills the numba cache once (one tiny
    snap) before any worker starts.
Store
    ``DIR/records/<key>.json`` per case, written atomically; ``DIR/summary.jsonl``
    appended per case; ``DIR/results.csv`` rebuilt from all records at the end
    (:mod:`skfsi.sweep.store`, which also says what survives a kill).
Failures
    A case that raises (``ValueError``, ``ConvergenceError``, ``CouplingError``, ...) is
    a record with ``status: "failed"`` and its ``error`` (type, message), and the sweep
    goes on. A worker process that dies breaks the pool: it is rebuilt, the other cases
    go on, and the cases that were in flight are re-run one at a time; a case whose
    worker died twice is a failure record ("WorkerDied"), never retried forever. On
    Dask, ``KilledWorker`` is the case's failure record. Resuming skips failure records
    too, unless ``retry_failed``.
Resume
    Rerunning on the same directory skips every case whose record exists, parses and
    re-hashes to its file name: nothing is recomputed and no record is rewritten.
    A record that is torn or does not re-hash is recomputed.
"""

from __future__ import annotations

import os
import time
import warnings
from typing import Any

from ..checks import SkfsiWarning
from ..limits import ACCELERATION, COUPLING_TOL
from ..progress import Progress
from ..settings import check_settings, setting
from .grid import PATH_SETTING, Case, case_key, grid_row, make_cases, read_grid
from .store import Store, read_summary, valid_record
from .summary import SweepSummary

__all__ = [
    "Case",
    "case_key",
    "make_cases",
    "read_grid",
    "read_summary",
    "records",
    "sweep",
    "valid_record",
    "warning_summary",
]


def _levels(levels) -> list[int]:
    from ..coupling.levels import LEVELS  # lazy: the CLI imports skfsi.sweep at start-up

    if isinstance(levels, int):
        levels = [levels]
    out = []
    for lv in levels:
        if isinstance(lv, bool) or lv not in LEVELS:
            raise ValueError(f"level = {lv!r} is not one of {LEVELS}")
        if lv not in out:
            out.append(int(lv))
    if not out:
        raise ValueError("level: give at least one level")
    return out


def sweep(
    grid: str | os.PathLike | list[dict[str, float]],
    levels=(1,),
    out: str | os.PathLike = "sweep",
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    local_cluster: int | None = None,
    elements: int | None = None,
    acceleration: str = ACCELERATION,
    tol: float = COUPLING_TOL,
    omega: float | None = None,
    flow_size: float | None = None,
    axisymmetric: bool = True,
    retry_failed: bool = False,
    progress: bool | None = None,
    task: str | None = None,
) -> dict[str, Any]:
    """Compute every case of ``grid`` x ``levels`` that ``out`` has no record of.

    Parameters
    ----------
    grid, levels, out
        A CSV/TOML grid file or rows ``{column: value}`` (lab units, the grid columns);
        model levels 0-3; the sweep directory (created; :mod:`skfsi.sweep.store`).
    workers, scheduler, local_cluster
        Where the cases run (module docstring): a pool of ``workers`` (0: this process),
        a Dask scheduler's address or a Dask ``LocalCluster`` of this many workers.
    elements, acceleration, tol, omega, flow_size
        Numerical settings (as ``skfsi snap``), in the keys of the levels using them
        (``omega``, ``flow_size`` only when set).
    axisymmetric : bool
        True (default): levels 1-3 give the axisymmetric fold. False: the threshold along
        the path the shell takes (:func:`skfsi.coupling.predict_threshold` with
        ``axisymmetric=False``; the records' ``snap_n``, ``axisymmetric_Q_cr_ml_min``);
        part of the keys of levels 1-3 only when False.
    retry_failed : bool
        Recompute cases whose record is a failure (default: skip them like the others).
    progress : bool, optional
        Force the progress line on or off (default: on where stdout, stderr are terminals).
    task : str, optional
        ``"module:function"`` computed for each case instead of its threshold (module
        docstring); part of the keys.

    Returns
    -------
    dict
        The counts, paths and ``message`` (:class:`~skfsi.sweep.summary.SweepSummary`'s
        outputs, which ``skfsi sweep --help`` lists); warnings
        and failures summarised as warnings (:func:`warning_summary`). With a pool, guard
        the call by ``if __name__ == "__main__":`` (the workers are spawned).
    """
    t0 = time.perf_counter()
    levels = _levels(levels)
    _check_executor(workers, scheduler, local_cluster)
    settings = _settings(elements, acceleration, tol, omega, flow_size, axisymmetric)
    cases, duplicates = _cases(grid, levels, settings, task)
    with Store(out) as store:
        todo, found = _plan(store, cases, retry_failed)
        where = (workers, scheduler, local_cluster)
        counts, executor, (table, n_rows, _) = _compute(store, todo, progress, where)
    pairs = [(c, store.existing(c.key)) for c in cases]
    for line in warning_summary(pairs):
        warnings.warn(line, SkfsiWarning, stacklevel=2)
    return SweepSummary(
        cases=len(cases),
        computed=counts["computed"],
        failed=counts["failed"],
        **found,
        duplicates=duplicates,
        levels=levels,
        out=store.out,
        results_csv=table,
        records=n_rows,
        executor=executor,
        warned=sum(bool((rec or {}).get("warnings")) for _, rec in pairs),
        seconds=time.perf_counter() - t0,
        message=_message(len(cases), len(todo), counts, found["skipped"]),
    ).as_dict()


def _compute(store: Store, todo: list[Case], progress, where: tuple):
    """Compute ``todo`` where ``(workers, scheduler, local_cluster)`` say (:func:`_execute`),
    each record written as it comes, and rebuild the table: ``(counts, executor,
    write_table())``."""
    bar = Progress(len(todo), "sweep", unit="cases", failures=True, enabled=progress)
    counts = {"computed": 0, "failed": 0}

    def done(rec: dict) -> None:
        store.write(rec)
        counts["computed"] += 1
        counts["failed"] += rec["status"] != "ok"
        bar.update(failed=rec["status"] != "ok")

    executor = "none"
    try:
        if todo:
            executor = _execute(todo, done, *where)
    finally:
        bar.close()
        table = store.write_table()
    return counts, executor, table


def _check_executor(workers, scheduler, local_cluster) -> None:
    """Where the cases run: a pool of ``workers``, a scheduler or a local cluster."""
    if scheduler is not None and local_cluster is not None:
        raise ValueError("scheduler: give either a scheduler address or --local-cluster, not both")
    if local_cluster is not None and (isinstance(local_cluster, bool) or int(local_cluster) < 1):
        raise ValueError(f"local_cluster = {local_cluster!r} must be a positive number of workers")
    if workers is not None and (isinstance(workers, bool) or int(workers) < 0):
        raise ValueError(f"workers = {workers!r} must be >= 0")
    if scheduler is not None:
        _check_address(scheduler)


def _message(n: int, todo: int, counts: dict, skipped: int) -> str:
    """The summary line of a sweep of ``n`` cases, ``todo`` of them to compute."""
    if not todo:
        return f"nothing to compute: all {n} cases have records ({skipped} skipped)"
    return (
        f"computed {counts['computed']} cases ({counts['failed']} failed), skipped {skipped} "
        "with records"
    )


def _plan(store: Store, cases: list[Case], retry_failed: bool):
    """What to compute: ``(todo, found)``, the cases without a valid record (or with a
    failure record, with ``retry_failed``) and the counts ``skipped``, ``skipped_failed``
    and ``invalid``."""
    todo: list[Case] = []
    skipped = skipped_failed = invalid = 0
    for case in cases:
        rec = store.existing(case.key)
        if rec is not None and not (retry_failed and rec["status"] == "failed"):
            skipped += 1
            skipped_failed += rec["status"] == "failed"
            continue
        if rec is None and os.path.exists(store.path(case.key)):
            invalid += 1
        todo.append(case)
    return todo, {"skipped": skipped, "skipped_failed": skipped_failed, "invalid": invalid}


def warning_summary(pairs: list[tuple[Case, dict | None]], most: int = 3) -> list[str]:
    """What the cases' records warned about and why the failed ones failed, grouped.

    One line per kind of message (the same text up to its numbers): how many cases, which
    (their grid row and level, the first ``most``), and the first case's message. The
    sweep prints them at its end (as warnings): the records keep every case's own.
    """
    import re

    groups: dict[str, list[tuple[Case, str]]] = {}
    for case, rec in pairs:
        if rec is None:
            continue
        said = list(rec.get("warnings") or [])
        if rec.get("status") == "failed":
            err = rec.get("error") or {}
            said.append(f"failed: {err.get('type')}: {err.get('message')}")
        for message in said:
            kind = re.sub(r"[-+]?\d[\d.]*(?:e[-+]?\d+)?", "#", message)
            groups.setdefault(kind, []).append((case, message))
    lines = []
    for items in groups.values():
        where = "; ".join(f"{c.source or c.key}, level {c.level}" for c, _ in items[:most])
        more = f"; and {len(items) - most} more" if len(items) > most else ""
        n = len(items)
        first = items[0][1]
        lines.append(f"{n} case{'s' * (n > 1)} ({where}{more}): {first}")
    return lines


def _settings(elements, acceleration, tol, omega, flow_size, axisymmetric=True) -> dict[str, Any]:
    """The settings of a sweep, each checked by its :class:`~skfsi.settings.Setting`;
    those keyed only when set (``omega``, ``flow_size``) left out where None, and the
    path (:data:`~skfsi.sweep.grid.PATH_SETTING`) only when it is the real one."""
    given = dict(elements=elements, acceleration=acceleration, tol=tol, omega=omega)
    checked = check_settings({**given, "flow_size": flow_size})
    out = {
        k: setting(k).key_value(v)
        for k, v in checked.items()
        if v is not None or not setting(k).keyed_if_set
    }
    if not isinstance(axisymmetric, bool):
        raise ValueError(f"axisymmetric = {axisymmetric!r} is not True or False")
    if not axisymmetric:
        out[PATH_SETTING] = False
    return out


def _cases(grid, levels, settings: dict, task: str | None) -> tuple[list[Case], int]:
    if isinstance(grid, str | os.PathLike):
        rows = read_grid(grid)
    else:
        rows = [(grid_row(dict(r), f"row {i}"), f"row {i}") for i, r in enumerate(grid, start=1)]
    return make_cases(rows, levels, settings, task=task)


def records(
    grid: str | os.PathLike | list[dict[str, float]],
    levels=(1,),
    out: str | os.PathLike = "sweep",
    *,
    elements: int | None = None,
    acceleration: str = ACCELERATION,
    tol: float = COUPLING_TOL,
    omega: float | None = None,
    flow_size: float | None = None,
    task: str | None = None,
    axisymmetric: bool = True,
) -> list[tuple[Case, dict | None]]:
    """The cases of a :func:`sweep` (same arguments) with their records in ``out``.

    In the grid's order (scene by scene, each scene's levels in the given order); the
    record is None where ``out`` has no valid one. Reads only: a script plots from the
    records of the cases it swept, not from whatever else the directory holds.
    """
    settings = _settings(elements, acceleration, tol, omega, flow_size, axisymmetric)
    cases, _ = _cases(grid, _levels(levels), settings, task)
    store = Store(out)
    return [(c, store.existing(c.key)) for c in cases]


def _check_address(address: str) -> None:
    """A scheduler address must be ``[scheme://]host:port`` (before anything is built)."""
    import re

    m = re.fullmatch(r"(?:(\w+)://)?(.+)", str(address).strip())
    scheme, loc = m.group(1) or "tcp", m.group(2)
    if scheme in ("tcp", "tls", "ws", "wss"):
        host, _, port = loc.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ValueError(
                f"scheduler = {address!r} is not a scheduler address [tcp://]host:port"
            )


def _execute(todo, done, workers, scheduler, local_cluster) -> str:
    # lazy: multiprocessing and concurrent.futures, 53 ms of the CLI's start-up (-X importtime)
    from . import executors
    from .worker import THREAD_VARIABLES, warm

    if scheduler is None and local_cluster is None:
        n = executors.pool_size(todo, workers)  # a small sweep: in this process
        if n == 0:
            executors.run_inprocess(todo, done)
            return "in-process"
        if any(c.level >= 1 for c in todo):
            warm()  # the numba cache, once, before any worker exists
        executors.run_pool(todo, n, done)
        return f"process pool ({n} workers)"
    if any(c.level >= 1 for c in todo):
        warm()  # the numba cache, once, before any worker exists
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ValueError(
            "scheduler: the Dask executor needs 'pip install \"dask[distributed]\"' "
            "(or skfsi[dask])"
        ) from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="20s")
        except Exception as exc:  # OSError, TimeoutError, and what distributed raises
            raise ValueError(
                f"scheduler = {scheduler!r} cannot be reached: {type(exc).__name__} {exc}"
            ) from None
        with client:
            executors.run_dask(todo, client, done, warm_first=True)
        return f"dask ({scheduler})"
    import dask

    # The nanny sets its pre-spawn environment before it starts (and restarts) a worker
    # process; its default has OMP, MKL and OPENBLAS, not numba's.
    spawn_env = {f"distributed.nanny.pre-spawn-environ.{v}": 1 for v in THREAD_VARIABLES}
    with executors.restored_environment():
        with dask.config.set(spawn_env):
            cluster = LocalCluster(
                n_workers=int(local_cluster),
                processes=True,
                threads_per_worker=1,
                dashboard_address=None,
            )
        with cluster, Client(cluster) as client:
            executors.run_dask(todo, client, done)
    return f"dask LocalCluster ({int(local_cluster)} workers)"

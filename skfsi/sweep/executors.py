"""Where the cases run: in the driver, in a local process pool, or on Dask.

Every executor calls ``done(record)`` in the driver once per case, with the plain
record of :func:`~skfsi.sweep.worker.run_case` (or a failure record the executor
made: a worker that died). The records are the same whichever executor computed
them, apart from ``worker`` (pid, host), ``seconds`` and ``finished``.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import contextlib
import multiprocessing
import os
from collections.abc import Callable, Iterator

from .grid import Case
from .worker import THREAD_VARIABLES, ping, record_of, run_case, warm, watch_parent

__all__ = [
    "CASE_SECONDS",
    "MAX_CRASHES",
    "POOL_START_SECONDS",
    "pool_size",
    "restored_environment",
    "run_dask",
    "run_inprocess",
    "run_pool",
    "worker_environment",
]

#: A case whose worker died this many times is recorded as failed ("worker died").
MAX_CRASHES = 2
#: Seconds a pool's worker takes before its first case: a spawned interpreter importing
#: skfsi (numpy, scipy, scikit-fem, numba) and loading the kernels from the on-disk numba
#: cache (``validation/bench_coupling.py``: the small sweep).
POOL_START_SECONDS = 2.0
#: A case's work by level (s, warm, the Fig. 1c shell on 2 cores): what a pool can spread.
CASE_SECONDS = {0: 1e-3, 1: 0.05, 2: 2.0, 3: 4.0}

Done = Callable[[dict], None]


@contextlib.contextmanager
def worker_environment() -> Iterator[None]:
    """Set :data:`~skfsi.sweep.worker.THREAD_VARIABLES` to 1 for the children started
    inside the block (spawned processes copy the parent's environment when they start,
    before their interpreter imports anything); restore them after."""
    old = {v: os.environ.get(v) for v in THREAD_VARIABLES}
    os.environ.update({v: "1" for v in THREAD_VARIABLES})
    try:
        yield
    finally:
        for v, value in old.items():
            if value is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = value


@contextlib.contextmanager
def restored_environment() -> Iterator[None]:
    """Undo, on exit, what the block changed in ``os.environ`` (a Dask nanny writes its
    pre-spawn variables into the environment of the process running it)."""
    before = dict(os.environ)
    try:
        yield
    finally:
        for k in set(os.environ) - set(before):
            os.environ.pop(k, None)
        for k, v in before.items():
            if os.environ.get(k) != v:
                os.environ[k] = v


def _died(case: Case, crashes: int, how: str) -> dict:
    return record_of(
        case.payload(),
        status="failed",
        error={
            "type": "WorkerDied",
            "message": f"worker died ({how}) running this case, {crashes} times; not retried",
        },
        attempts=crashes,
    )


def pool_size(cases: list[Case], workers: int | None) -> int:
    """The workers worth starting for ``cases``: 0 (in this process) where the work a pool
    could spread is smaller than what its workers cost to start.

    ``workers`` given (> 0) is at most used, up to the number of cases; ``None`` (the
    default, the CPU count) also runs in this process a sweep whose estimated work
    (:data:`CASE_SECONDS` per case) is below ``POOL_START_SECONDS * n / (n - 1)``: with
    ``n`` workers a pool saves ``(1 - 1/n)`` of the work and costs a worker's start.
    """
    if workers is not None:
        return min(int(workers), len(cases))
    n = min(os.cpu_count() or 1, len(cases))
    if n <= 1:
        return 0
    work = sum(CASE_SECONDS.get(c.level, max(CASE_SECONDS.values())) for c in cases)
    return 0 if work * (1.0 - 1.0 / n) < POOL_START_SECONDS else n


def run_inprocess(cases: list[Case], done: Done) -> None:
    """Run the cases one after the other in the driver (no protection from crashes)."""
    for case in cases:
        done(run_case(case.payload()))


def run_pool(
    cases: list[Case], workers: int, done: Done, *, max_crashes: int = MAX_CRASHES
) -> None:
    """Run the cases on a ``ProcessPoolExecutor`` (spawn), surviving dead workers.

    At most ``workers`` cases are in flight. A worker that dies (segfault, OOM kill,
    ``os._exit``) breaks the pool for good (``BrokenProcessPool``) and fails every case
    in flight without saying which one killed it: the pool is rebuilt, and each of those
    suspects is run again *alone* (one in flight), where a death can only be its own.
    A case is so attempted at most ``max_crashes`` times (default 2) before it is
    recorded as failed; the others then continue in parallel. Every new pool first runs
    a no-op task: if its workers die before any case (the driver a script without a
    ``__main__`` guard, skfsi not importable), a ``ValueError`` stops the sweep instead of
    recording every case as failed.
    """
    runner = _CrashSafePool(cases, workers, done, max_crashes)
    ours = set(multiprocessing.active_children())  # children that are not the pool's
    with worker_environment():
        runner.pool = runner.new_pool()
        try:
            while runner.queue or runner.isolate:
                if runner.isolate:
                    runner.run_alone()
                else:
                    runner.run_parallel()
        except KeyboardInterrupt:
            # Ctrl-C (the workers ignore it): do not wait for the cases in flight, whose
            # results would be lost anyway; the finished ones are recorded
            runner.pool.shutdown(wait=False, cancel_futures=True)
            for proc in set(multiprocessing.active_children()) - ours:
                proc.terminate()
                proc.join(5.0)
            raise
        finally:
            runner.pool.shutdown(wait=True, cancel_futures=True)


class _CrashSafePool:
    """The state of :func:`run_pool`: the cases left, the suspects to run alone, each
    case's crashes, and the pool (rebuilt after each break)."""

    def __init__(self, cases: list[Case], workers: int, done: Done, max_crashes: int):
        self.ctx = multiprocessing.get_context("spawn")
        self.queue = collections.deque(cases)
        self.isolate: collections.deque[Case] = collections.deque()
        self.crashes: collections.Counter[str] = collections.Counter()
        self.workers, self.done, self.max_crashes = max(1, workers), done, max_crashes
        self.pool: cf.ProcessPoolExecutor | None = None

    def new_pool(self) -> cf.ProcessPoolExecutor:
        pool = cf.ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=self.ctx,
            initializer=watch_parent,  # a killed driver's workers exit, not compute on
            initargs=(os.getpid(),),
        )
        try:  # a worker that cannot even start is no case's fault: no failure records
            pool.submit(ping).result()
        except cf.process.BrokenProcessPool:
            pool.shutdown(wait=True, cancel_futures=True)
            left = len(self.queue) + len(self.isolate)
            raise ValueError(
                "workers: the process pool's workers die as they start, before any case "
                "(is the driver a script without 'if __name__ == \"__main__\":', or read "
                "from stdin? is skfsi importable in a fresh interpreter?); "
                f"{left} cases left unrecorded; --workers 0 runs them in this process"
            ) from None
        return pool

    def _renew(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)
        self.pool = self.new_pool()

    def finish(self, case: Case, rec: dict) -> None:
        rec["attempts"] = self.crashes[case.key] + 1
        self.done(rec)

    def submit(self, case: Case) -> cf.Future | None:
        try:
            return self.pool.submit(run_case, case.payload())
        except cf.process.BrokenProcessPool:  # broke before this case was sent: not its fault
            return None

    def run_alone(self) -> None:
        """The next suspect, alone in the pool: a death can only be its own."""
        case = self.isolate.popleft()
        fut = self.submit(case)
        try:
            if fut is None:
                raise cf.process.BrokenProcessPool
            rec = fut.result()
        except cf.process.BrokenProcessPool:
            self.crashes[case.key] += fut is not None
            if self.crashes[case.key] >= self.max_crashes:
                self.pool.shutdown(wait=True, cancel_futures=True)
                self.done(_died(case, self.crashes[case.key], "the pool broke"))
                self.pool = self.new_pool()
            else:
                self.isolate.appendleft(case)
                self._renew()
            return
        self.finish(case, rec)

    def run_parallel(self) -> None:
        """The queue, ``workers`` in flight, until it is empty or the pool breaks (those
        in flight then become suspects)."""
        running: dict[cf.Future, Case] = {}
        broken = False
        while (self.queue or running) and not broken:
            while self.queue and len(running) < self.workers and not broken:
                case = self.queue.popleft()
                fut = self.submit(case)
                if fut is None:
                    self.queue.appendleft(case)
                    broken = True
                else:
                    running[fut] = case
            if broken:
                break
            finished, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            for fut in finished:
                broken |= self._collect(fut, running.pop(fut))
        if broken:
            # the rest in flight fail too (or finished just before the break)
            for fut, case in running.items():
                self._collect(fut, case)
            self._renew()

    def _collect(self, fut: cf.Future, case: Case) -> bool:
        """Record ``fut``'s case, or make it a suspect if the pool broke (True)."""
        try:
            rec = fut.result()
        except cf.process.BrokenProcessPool:
            self.crashes[case.key] += 1
            self.isolate.append(case)
            return True
        self.finish(case, rec)
        return False


def run_dask(cases: list[Case], client, done: Done, *, warm_first: bool = False) -> None:
    """Run the cases on a Dask ``distributed.Client``.

    Dask re-runs a task whose worker died on another worker, up to
    ``distributed.scheduler.allowed-failures`` times (3), then raises ``KilledWorker``.
    As a pool's ``BrokenProcessPool``, that does not say which task killed the worker:
    every task *processing* on it (with one thread, the one running and those queued
    behind it) is charged. So a case that ends in ``KilledWorker`` is submitted once
    more, alone, when nothing else runs; ``KilledWorker`` again is its failure record.
    Any other error getting a result (the scheduler gone, the driver interrupted) stops
    the sweep; what finished is stored.
    """
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    if warm_first and any(c.level >= 1 for c in cases):
        client.submit(warm, pure=False).result()  # one worker fills its numba cache first

    def submit(case: Case, tag: str):
        return client.submit(
            run_case, case.payload(), key=f"skfsi-case-{case.key}{tag}", pure=False
        )

    pending = {}
    suspects: list[Case] = []
    try:
        for case in cases:
            fut = submit(case, "")
            pending[fut.key] = (fut, case)
        for fut in as_completed([f for f, _ in pending.values()]):
            case = pending.pop(fut.key)[1]
            try:
                rec = fut.result()
            except KilledWorker:
                suspects.append(case)
                continue
            finally:
                fut.release()
            rec["attempts"] = 1
            done(rec)
        for case in suspects:  # alone: a death now can only be this case's own
            fut = submit(case, "-alone")
            pending[fut.key] = (fut, case)
            try:
                rec = fut.result()
                rec["attempts"] = 2
            except KilledWorker as exc:
                rec = record_of(
                    case.payload(),
                    status="failed",
                    error={
                        "type": "KilledWorker",
                        "message": f"worker died running this case, also alone: {exc}",
                    },
                    attempts=2,
                )
            finally:
                pending.pop(fut.key, None)
                fut.release()
            done(rec)
    finally:
        for fut, _ in pending.values():  # interrupted: do not leave work on the cluster
            with contextlib.suppress(Exception):
                fut.cancel()

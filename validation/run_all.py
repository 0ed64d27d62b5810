"""Run every validation script: ``--quick`` (CI-sized) or full, resumable.

One script per figure of the paper (``FIGURES``), then the other checks. The scripts
that sweep many cases (fig1c, fig2c, fig4, fig5, figS2a) keep one record per case in
``OUT/sweeps/<name>`` (:mod:`skfsi.sweep`): a script killed midway recomputes only the
cases without a record when it is run again, with or without ``--force``.

Each script runs in its own process with the same ``--quick``/``--out``; its output goes
to ``OUT/logs/<script>.log``. Where the system can fork, this process imports skfsi (every
module, matplotlib, and the kernels numba has cached) once and each script runs in a
forked child of it (``runpy``, as ``python script.py`` would): the ~2.5 s CPU of imports
and cache loads a new interpreter costs is paid once, not per script, and a crash or an
exit of one script still ends only its own process. ``NEW_PROCESS`` (and every script
with ``--no-fork``, or where there is no fork) runs in a new interpreter instead. In full
mode a script that finished before (its marker ``OUT/logs/<script>.done`` exists) is
skipped unless ``--force``, so a killed run resumes where it stopped. Exits non-zero if
any script failed, after running the others.

    python run_all.py [--quick] [--out DIR] [--force] [--only NAME ...] [--no-fork]
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from _common import machine, parser

from skfsi.progress import Progress, duration

HERE = Path(__file__).parent
#: The paper's figures in its order (one script each), then the checks against exact
#: solutions, benchmarks and converged references, the timings last. Not here:
#: ``prefactor_table.py``, whose full run rewrites the package's data table
#: ``skfsi/data/snap_prefactor.csv`` (run it deliberately).
FIGURES = ("fig1b", "fig1c", "fig2a", "fig2b", "fig2c", "fig4", "fig5", "figS2a", "figS2b")
SCRIPTS = FIGURES + (
    "design_valve",
    "valve_threshold",
    "valve_loop",
    "valve_face",
    "shell_convergence",
    "shell_benchmarks",
    "shell_limit_points",
    "flow_disks",
    "flow_convergence",
    "flow_fourier",
    "coupling_convergence",
    "coupling_acceleration",
    "coupling_search",
    "harmonic_sphere",
    "harmonic_clamped",
    "harmonic_convergence",
    "harmonic_koiter",
    "harmonic_map",
    "ovalised_convergence",
    "ovalised_map",
    "ovalised_imperfection",
    "ovalised_map_coupled",
    "coupled_ovalised",
    "ovalised_shape",
    "harmonic_flow",
    "harmonic_tilt",
    "bench_shell",
    "bench_flow",
    "bench_coupling",
    "bench_harmonic",
    "bench_ovalised",
    "valve_bench",
    "bench_design",
    "bench_compile",
)
#: Scripts that need an interpreter of their own: bench_flow sets the BLAS threads to 1
#: before it imports numpy (its timings' condition), which a fork of a process whose
#: numpy is loaded could not honour. (bench_compile may fork: every run it measures is a
#: new process of its own with a fresh, empty ``NUMBA_CACHE_DIR``.)
NEW_PROCESS = ("bench_flow",)


def preload() -> None:
    """Import every skfsi module and matplotlib (Agg), and load from numba's on-disk
    cache every kernel signature it holds for this source and machine, so that the
    forked scripts start with them.

    Only a head start: a kernel missing from the cache (or a numba whose cache is laid
    out otherwise) is compiled or loaded by the script that calls it, as in a new
    interpreter.
    """
    import importlib
    import pkgutil

    import matplotlib

    import skfsi

    matplotlib.use("Agg")  # what _common.pyplot() selects
    import matplotlib.pyplot  # noqa: F401

    for m in pkgutil.walk_packages(skfsi.__path__, "skfsi."):
        if m.name.endswith("__main__"):  # skfsi.__main__ would run the CLI
            continue
        try:
            importlib.import_module(m.name)
        except ImportError:  # an optional dependency (dask, ...): the script imports it
            pass
    try:
        from numba.core.dispatcher import Dispatcher

        from skfsi._numba import Kernel

        for name, module in list(sys.modules.items()):
            if not name.startswith("skfsi"):
                continue
            for f in list(vars(module).values()):
                if isinstance(f, Kernel):  # skfsi's kernels make their dispatcher on demand
                    f = f.dispatcher()
                if not isinstance(f, Dispatcher) or f.__module__ != name:
                    continue
                index = getattr(getattr(f, "_cache", None), "_cache_file", None)
                if index is None:  # not cached (cache=False)
                    continue
                codegen = f.targetctx.codegen()
                for key in index._load_index():
                    # this source's and this CPU's entries only: each loads, none compiles
                    if f._cache._index_key(key[0], codegen) == key:
                        f.compile(key[0])
    except Exception as exc:  # numba's private cache layout changed: no head start
        print(f"run_all: numba's cache not preloaded ({type(exc).__name__}: {exc})")


def exit_status(code) -> int:
    """The exit status of ``sys.exit(code)``, as the interpreter maps it."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code & 0xFF
    print(code, file=sys.stderr)
    return 1


def run_script(path: Path) -> int:
    """Run ``path`` as ``__main__`` here, then shut down as the interpreter would (its
    non-daemon threads joined, its exit functions run, its streams flushed): the status."""
    import atexit
    import runpy
    import threading
    import traceback

    try:
        runpy.run_path(str(path), run_name="__main__")
        code = 0
    except SystemExit as exc:
        code = exit_status(exc.code)
    except BaseException as exc:
        tb = exc.__traceback__  # from the script's own frame on, as python script.py shows
        while tb is not None and tb.tb_frame.f_code.co_filename != str(path):
            tb = tb.tb_next
        traceback.print_exception(type(exc), exc, tb or exc.__traceback__)
        code = 1
    try:
        getattr(threading, "_shutdown", lambda: None)()
        atexit._run_exitfuncs()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:
                pass
    return code


def start(argv: list[str], log, bar: Progress, fork: bool):
    """Start one script (``argv``: the interpreter, the script, its flags) with its output
    in ``log``: ``wait()`` gives its exit status (negative: killed by that signal)."""
    if not fork:
        return subprocess.Popen(argv, cwd=HERE, stdout=log, stderr=subprocess.STDOUT)
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the child: never returns into the parent's loop
        code = 1
        try:
            bar.enabled = False
            bar.close()  # the parent's line is not the child's to redraw
            os.dup2(log.fileno(), 1)
            os.dup2(log.fileno(), 2)
            # new streams on the log (those inherited may not be on fds 1 and 2)
            sys.stdout = open(1, "w", closefd=False)  # noqa: SIM115
            sys.stderr = open(2, "w", buffering=1, errors="backslashreplace", closefd=False)  # noqa: SIM115
            os.chdir(HERE)
            sys.argv = argv[1:]
            code = run_script(Path(argv[1]))
        finally:
            os._exit(code)
    return Child(pid)


class Child:
    """A forked script, waited for like a ``subprocess.Popen``."""

    def __init__(self, pid: int) -> None:
        self.pid = pid

    def wait(self, timeout: float) -> int:
        t_end = time.perf_counter() + timeout
        while True:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                return os.waitstatus_to_exitcode(status)
            if time.perf_counter() > t_end:
                raise subprocess.TimeoutExpired(f"pid {self.pid}", timeout)
            time.sleep(0.05)


def children_cpu() -> float:
    """CPU seconds (user + system) of this process's waited-for children so far (their
    own children included; NaN without ``resource``)."""
    try:
        import resource
    except ImportError:
        return float("nan")
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def main() -> int:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--force", action="store_true", help="rerun scripts that finished before")
    p.add_argument("--only", nargs="+", choices=SCRIPTS, help="run only these scripts")
    p.add_argument(
        "--no-fork", action="store_true", help="every script in a new interpreter (no preload)"
    )
    args = p.parse_args()
    logs = args.out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    failed = []
    t_all = time.perf_counter()
    names = args.only or SCRIPTS
    can_fork = hasattr(os, "fork") and not args.no_fork
    if can_fork and set(names) - set(NEW_PROCESS):
        t0 = time.perf_counter()
        preload()
        print(f"preloaded skfsi and numba's cache ({time.perf_counter() - t0:.1f} s)", flush=True)
    # a progress line on a terminal (skfsi.progress: nothing in CI's logs)
    bar = Progress(len(names), "validation", unit="scripts", keep=False)
    for name in names:
        done = logs / f"{name}.done"
        if not args.quick and done.exists() and not args.force:
            bar.write(f"{name}: done before, skipped")
            bar.update()
            continue
        argv = [sys.executable, str(HERE / f"{name}.py"), "--out", str(args.out)]
        argv += ["--quick"] if args.quick else []
        t0, c0 = time.perf_counter(), children_cpu()
        with open(logs / f"{name}.log", "w") as log:
            proc = start(argv, log, bar, can_fork and name not in NEW_PROCESS)
            while True:
                try:
                    code = proc.wait(timeout=1.0)
                    break
                except subprocess.TimeoutExpired:
                    bar.note(f"{name} ({duration(time.perf_counter() - t0)})")
        seconds, cpu = time.perf_counter() - t0, children_cpu() - c0
        if code == 0:
            if not args.quick:
                done.write_text(f"{seconds:.1f} s\n")
            bar.write(f"{name}: ok ({seconds:.1f} s, {cpu:.1f} s CPU)")
        else:
            failed.append(name)
            bar.write(
                f"{name}: FAILED with exit status {code} ({seconds:.1f} s, {cpu:.1f} s CPU); "
                "the end of its log:"
            )
            bar.write("".join((logs / f"{name}.log").read_text().splitlines(True)[-15:]))
        bar.update()
    bar.close()
    print(
        f"{'quick' if args.quick else 'full'} run: {time.perf_counter() - t_all:.0f} s "
        f"({children_cpu() + time.process_time():.0f} s CPU) on {machine()}; "
        f"failed: {', '.join(failed) or 'none'}"
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

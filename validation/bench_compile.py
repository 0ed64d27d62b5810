"""The first run: numba's cold compile against a warm cache, in new processes (issue 23, 3).

Each command runs in a new process with ``NUMBA_CACHE_DIR`` a fresh empty folder (cold:
every kernel it calls compiles) and then again with that folder (warm: every kernel
loads from the cache); the warm process runs the command a second time, in the same
process (``in-process``: no imports, no cache loads, no first-call set-up), the time a
new process is measured against (issue 23, 2: within 2x). Per run: wall time, CPU time
(user + sys of the child, which depends much less on the load than the wall time on 2
shared cores), the seconds numba compiled skfsi's kernels (CPU, from numba's
``numba:compile`` event in the child), the number of signatures compiled (skfsi's
kernels and numba's own overloads they call) and the load average. A warm run must
compile nothing (``cache=True`` keeps working).

Commands: the README's main job ``skfsi snap --plot snap.png`` and ``skfsi shell
--theta-deg 60 --R-over-h 50 --modes 12`` (the harmonic scan). Medians of 3 cold and 3
warm runs each; ``--quick`` (CI): the main job only, one cold run (it fails if the job
fails); ``--main-only``: the main job's rows. Writes ``bench_compile.csv`` (medians,
the machine and load beside them) and ``bench_compile_kernels.csv`` (the first cold
run's compile CPU per kernel: inclusive of the kernels and overloads it compiles first,
and exclusive).

    OPENBLAS_NUM_THREADS=1 python validation/bench_compile.py [--quick] [--main-only] [--out DIR]
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

COMMANDS = {
    "snap --plot snap.png": ["snap", "--plot", "{tmp}/snap.png"],
    "shell --theta-deg 60 --R-over-h 50 --modes 12": [
        "shell",
        "--theta-deg",
        "60",
        "--R-over-h",
        "50",
        "--modes",
        "12",
    ],
}


def _child(out: str, argv: list[str], calls: int) -> None:
    """Run ``skfsi argv`` here ``calls`` times, timing each numba compile and each call;
    write the record to ``out``."""
    import resource

    from numba.core import event

    compiles = []  # (depth, kernel, cpu seconds inclusive)
    stack = []

    class Timer(event.Listener):
        def on_start(self, e):
            stack.append(time.process_time())

        def on_end(self, e):
            f = e.data["dispatcher"].py_func
            kernel = f"{f.__module__}.{f.__qualname__}"
            compiles.append((len(stack) - 1, kernel, time.process_time() - stack.pop()))

    event.register("numba:compile", Timer())
    from skfsi.cli import main

    code, times = 0, []
    for k in range(calls):
        t, c = time.perf_counter(), time.process_time()
        code = code or main(argv)
        times.append((time.perf_counter() - t, time.process_time() - c))
        if k == 0:
            ru = resource.getrusage(resource.RUSAGE_SELF)
            cpu = ru.ru_utime + ru.ru_stime  # the process up to its first call's end
            first = list(compiles)
    record = {"code": code, "cpu": cpu, "compiles": first, "calls": times}
    record["later_compiles"] = len(compiles) - len(first)
    with open(out, "w") as f:
        json.dump(record, f)


def _exclusive(compiles: list) -> list[tuple[str, float, float]]:
    """Per compile (in the order they end): kernel, inclusive and exclusive CPU seconds."""
    out, children = [], {}
    for depth, kernel, cpu in compiles:  # a compile ends after those it started
        inner = children.pop(depth + 1, 0.0)
        children[depth] = children.get(depth, 0.0) + cpu
        out.append((depth, kernel, cpu, cpu - inner))
    return out


def run(argv: list[str], cache: str, tmp: str, calls: int = 1) -> dict:
    """One new process of ``skfsi argv`` with the cache folder ``cache`` (``calls`` calls
    in it: the process's wall and CPU time are up to the first call's end)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, OPENBLAS_NUM_THREADS="1")
    record = Path(tmp) / "record.json"
    cmd = [sys.executable, __file__, "--child", str(record), str(calls), "--"]
    cmd += [a.format(tmp=tmp) for a in argv]
    load = os.getloadavg()[0]
    t = time.perf_counter()
    done = subprocess.run(cmd, env=env, cwd=tmp, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed:\n{done.stderr[-2000:]}")
    r = json.loads(record.read_text())
    if r["code"]:
        raise RuntimeError(f"{' '.join(argv)} exited with {r['code']}")
    # the process's wall time up to its first call's end: the later calls' off
    wall -= sum(w for w, _ in r["calls"][1:])
    top = [c for c in r["compiles"] if c[0] == 0]
    return {
        "wall": wall,
        "cpu": r["cpu"],
        "compile_cpu": sum(c[2] for c in top),
        "signatures": len(r["compiles"]),
        "skfsi_signatures": sum(c[1].startswith("skfsi.") for c in r["compiles"]),
        "load": 0.5 * (load + os.getloadavg()[0]),
        "compiles": r["compiles"],
        "calls": r["calls"],
        "later_compiles": r["later_compiles"],
    }


def _row(name: str, state: str, rs: list[dict]) -> dict:
    from _common import machine

    med = {k: statistics.median(r[k] for r in rs) for k in ("wall", "cpu", "compile_cpu")}
    return {
        "command": f"skfsi {name}",
        "cache": state,
        "runs": len(rs),
        "wall_s": round(med["wall"], 2),
        "cpu_s": round(med["cpu"], 2),
        "compile_cpu_s": round(med["compile_cpu"], 2),
        "wall_s_all": " ".join(f"{r['wall']:.2f}" for r in rs),
        "cpu_s_all": " ".join(f"{r['cpu']:.2f}" for r in rs),
        "signatures": max(r["signatures"] for r in rs),
        "skfsi_signatures": max(r["skfsi_signatures"] for r in rs),
        "load": f"{min(r['load'] for r in rs):.2f}-{max(r['load'] for r in rs):.2f}",
        "machine": machine(),
    }


def main() -> int:
    from _common import parser, write_csv

    p = parser(__doc__.splitlines()[0])
    p.add_argument("--main-only", action="store_true", help="the main job's rows only")
    args = p.parse_args()
    repeat = 1 if args.quick else 3
    names = list(COMMANDS)[:1] if args.quick or args.main_only else list(COMMANDS)
    rows, kernel_rows = [], []
    for name in names:
        runs = {"cold": [], "warm": [], "in-process": []}
        for k in range(repeat):
            tmp = tempfile.mkdtemp(prefix="skfsi-bench-compile-")
            cache = os.path.join(tmp, "numba")
            try:
                runs["cold"].append(run(COMMANDS[name], cache, tmp))
                if not args.quick:
                    warm = run(COMMANDS[name], cache, tmp, calls=2)
                    runs["warm"].append(warm)
                    (w, c), sigs = warm["calls"][1], warm["later_compiles"]
                    runs["in-process"].append(
                        dict(warm, wall=w, cpu=c, compile_cpu=0.0, signatures=sigs)
                        | {"skfsi_signatures": sigs}
                    )
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
            if k == 0:
                for depth, kernel, cpu, own in _exclusive(runs["cold"][0]["compiles"]):
                    kernel_rows.append(
                        {
                            "command": f"skfsi {name}",
                            "kernel": kernel,
                            "depth": depth,
                            "compile_cpu_s": round(cpu, 3),
                            "exclusive_cpu_s": round(own, 3),
                        }
                    )
        for state, rs in runs.items():
            if not rs:
                continue
            row = _row(name, state, rs)
            if state == "warm":
                inproc = statistics.median(r["calls"][1][0] for r in rs)
                row["over_in_process"] = round(row["wall_s"] / inproc, 2)
            rows.append(row)
            extra = f", {row['over_in_process']}x in-process" if "over_in_process" in row else ""
            print(
                f"skfsi {name}: {state} {row['wall_s']} s wall, {row['cpu_s']} s CPU "
                f"(compile {row['compile_cpu_s']} s, {row['signatures']} signatures{extra}), "
                f"load {row['load']}",
                flush=True,
            )
        if any(r["signatures"] for r in runs["warm"] + runs["in-process"]):
            print(f"skfsi {name}: a warm run compiled (the cache does not load)")
            return 1
    write_csv(args.out / "bench_compile.csv", rows)
    write_csv(args.out / "bench_compile_kernels.csv", kernel_rows)
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 3 and sys.argv[1] == "--child":
        _child(sys.argv[2], sys.argv[5:], int(sys.argv[3]))
        sys.exit(0)
    sys.exit(main())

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
compile nothing (``cache=True`` keeps working: the script fails if one does); a skfsi
kernel compiled for two signatures (C and A layouts, readonly arrays, int32 and int64
are separate compiles) is listed.

A compile's seconds are the CPU of the thread that compiles (numba compiles in the
calling thread; the progress line's ticker and BLAS threads are left out), from numba's
``numba:compile`` event, which fires on a cache miss only. Each compile is charged to the
nearest skfsi kernel it was compiled for (numba's overloads, ``np.zeros`` and the like,
compile once per process and signature: to the first kernel that needs them); the
command's summary gives the exclusive seconds per skfsi module.

Commands: the README's main job ``skfsi snap --plot snap.png`` and ``skfsi shell
--theta-deg 60 --R-over-h 50 --modes 12`` (the harmonic scan). Medians of 3 cold and 3
warm runs each; ``--quick`` (CI): the main job only, one cold run (it fails if the job
fails); ``--main-only``: the main job's rows; ``--repeat N``: N runs of each (3).
Writes ``bench_compile.csv`` (medians, the machine and load beside them) and
``bench_compile_kernels.csv`` (the first cold run's compiles in the order they end:
kernel, signature, the skfsi kernel it is charged to, compile CPU inclusive of the
kernels and overloads it compiles first, and exclusive).

    OPENBLAS_NUM_THREADS=1 python validation/bench_compile.py [--quick] [--main-only]
        [--repeat N] [--out DIR]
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

    compiles = []  # (depth, kernel, cpu seconds inclusive, signature, charged to)
    stack = []  # (thread CPU at the start, kernel) of the open compiles

    class Timer(event.Listener):
        def on_start(self, e):
            f = e.data["dispatcher"].py_func
            stack.append((time.thread_time(), f"{f.__module__}.{f.__qualname__}"))

        def on_end(self, e):
            t0, kernel = stack.pop()
            sig = ", ".join(str(a) for a in e.data["args"])
            owner = next(
                (k for _, k in reversed(stack + [(t0, kernel)]) if k.startswith("skfsi.")),
                kernel,
            )
            compiles.append((len(stack), kernel, time.thread_time() - t0, sig, owner))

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


def _exclusive(compiles: list) -> list[tuple]:
    """Per compile (in the order they end): depth, kernel, inclusive and exclusive CPU
    seconds, signature, the skfsi kernel it is charged to."""
    out, children = [], {}
    for depth, kernel, cpu, sig, owner in compiles:  # a compile ends after those it started
        inner = children.pop(depth + 1, 0.0)
        children[depth] = children.get(depth, 0.0) + cpu
        out.append((depth, kernel, cpu, cpu - inner, sig, owner))
    return out


def _by_module(compiles: list) -> dict[str, float]:
    """Exclusive compile CPU per skfsi module (of the kernel each compile is charged to)."""
    out: dict[str, float] = {}
    for _, _, _, own, _, owner in _exclusive(compiles):
        module = owner.rsplit(".", 1)[0]
        out[module] = out.get(module, 0.0) + own
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def _twice(compiles: list) -> dict[str, list[str]]:
    """The skfsi kernels compiled for more than one signature, with their signatures."""
    sigs: dict[str, list[str]] = {}
    for _, kernel, _, sig, _ in compiles:
        if kernel.startswith("skfsi."):
            sigs.setdefault(kernel, []).append(sig)
    return {k: v for k, v in sigs.items() if len(v) > 1}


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
    p.add_argument("--repeat", type=int, default=3, help="runs of each command (3)")
    args = p.parse_args()
    repeat = 1 if args.quick else args.repeat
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
                first = runs["cold"][0]["compiles"]
                for depth, kernel, cpu, own, sig, owner in _exclusive(first):
                    kernel_rows.append(
                        {
                            "command": f"skfsi {name}",
                            "kernel": kernel,
                            "signature": sig,
                            "charged_to": owner,
                            "depth": depth,
                            "compile_cpu_s": round(cpu, 3),
                            "exclusive_cpu_s": round(own, 3),
                        }
                    )
                modules = ", ".join(f"{m} {t:.2f}" for m, t in _by_module(first).items())
                print(f"skfsi {name}: first cold run's compile CPU by module: {modules}")
                twice = _twice(first)
                if twice:
                    print(f"skfsi {name}: kernels compiled for several signatures: {twice}")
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

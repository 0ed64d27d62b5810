"""The first run: numba's cold compile against a warm cache, in new processes (issue 23, 3).

Each command runs in a new process with ``NUMBA_CACHE_DIR`` a fresh empty folder (cold:
every kernel it calls compiles) and then again with that folder (warm: every kernel
loads from the cache). Per run: wall time, CPU time (user + sys of the child, which
depends much less on the load than the wall time on 2 shared cores), the seconds numba
compiled skfsi's kernels (CPU, from numba's ``numba:compile`` event in the child), the
number of signatures compiled (skfsi's kernels and numba's own overloads they call) and
the load average. A warm run must compile nothing (``cache=True`` keeps working).

Commands: the README's main job ``skfsi snap --plot snap.png`` and ``skfsi shell
--theta-deg 60 --R-over-h 50 --modes 12`` (the harmonic scan). Medians of 3 cold and 3
warm runs each; ``--quick``: the main job only, one cold and one warm run. Writes
``bench_compile.csv`` (medians, the machine and load beside them) and
``bench_compile_kernels.csv`` (the first cold run's compile CPU per kernel: inclusive of
the kernels and overloads it compiles first, and exclusive).

    OPENBLAS_NUM_THREADS=1 python validation/bench_compile.py [--quick] [--out DIR]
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


def _child(out: str, argv: list[str]) -> None:
    """Run ``skfsi argv`` here, timing each numba compile; write the record to ``out``."""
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

    code = main(argv)
    ru = resource.getrusage(resource.RUSAGE_SELF)
    with open(out, "w") as f:
        json.dump({"code": code, "cpu": ru.ru_utime + ru.ru_stime, "compiles": compiles}, f)


def _exclusive(compiles: list) -> list[tuple[str, float, float]]:
    """Per compile (in the order they end): kernel, inclusive and exclusive CPU seconds."""
    out, children = [], {}
    for depth, kernel, cpu in compiles:  # a compile ends after those it started
        inner = children.pop(depth + 1, 0.0)
        children[depth] = children.get(depth, 0.0) + cpu
        out.append((depth, kernel, cpu, cpu - inner))
    return out


def run(argv: list[str], cache: str, tmp: str) -> dict:
    """One new process of ``skfsi argv`` with the cache folder ``cache``."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, OPENBLAS_NUM_THREADS="1")
    record = Path(tmp) / "record.json"
    cmd = [sys.executable, __file__, "--child", str(record), "--"]
    cmd += [a.format(tmp=tmp) for a in argv]
    load = os.getloadavg()[0]
    t = time.perf_counter()
    done = subprocess.run(cmd, env=env, cwd=tmp, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed:\n{done.stderr[-2000:]}")
    r = json.loads(record.read_text())
    top = [c for c in r["compiles"] if c[0] == 0]
    return {
        "wall": wall,
        "cpu": r["cpu"],
        "compile_cpu": sum(c[2] for c in top),
        "signatures": len(r["compiles"]),
        "skfsi_signatures": sum(c[1].startswith("skfsi.") for c in r["compiles"]),
        "load": 0.5 * (load + os.getloadavg()[0]),
        "compiles": r["compiles"],
    }


def main() -> int:
    from _common import machine, parser, write_csv

    p = parser(__doc__.splitlines()[0])
    args = p.parse_args()
    repeat = 1 if args.quick else 3
    names = list(COMMANDS)[:1] if args.quick else list(COMMANDS)
    rows, kernel_rows = [], []
    for name in names:
        runs = {"cold": [], "warm": []}
        for k in range(repeat):
            tmp = tempfile.mkdtemp(prefix="skfsi-bench-compile-")
            cache = os.path.join(tmp, "numba")
            try:
                runs["cold"].append(run(COMMANDS[name], cache, tmp))
                runs["warm"].append(run(COMMANDS[name], cache, tmp))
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
            med = {k: statistics.median(r[k] for r in rs) for k in ("wall", "cpu", "compile_cpu")}
            row = {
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
            rows.append(row)
            print(
                f"skfsi {name}: {state} {row['wall_s']} s wall, {row['cpu_s']} s CPU "
                f"(compile {row['compile_cpu_s']} s, {row['signatures']} signatures), "
                f"load {row['load']}",
                flush=True,
            )
        if any(r["signatures"] for r in runs["warm"]):
            print(f"skfsi {name}: the warm run compiled (the cache does not load)")
            return 1
    write_csv(args.out / "bench_compile.csv", rows)
    write_csv(args.out / "bench_compile_kernels.csv", kernel_rows)
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--child":
        _child(sys.argv[2], sys.argv[4:])
        sys.exit(0)
    sys.exit(main())

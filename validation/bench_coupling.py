"""What a user waits for: the snapping threshold per level, warm and in a new process.

Warm: ``predict_threshold`` repeated in one process (median). New process: the wall time
of ``skfsi snap --json --level L`` from the shell, imports and the numba cache load
included (median). The paper's ramp-and-bisect protocol is timed in
``coupling_convergence.py``.

The small sweep (issue 15): ``skfsi sweep`` of 4 level-1 cases (theta 25, 30, 35, 40 deg
at h = 0.2 mm) into a fresh directory with the default executor, from a new process,
against one ``skfsi snap --level 1`` from a new process in the same run (the ratio is the
goal: within 3x). Each row records the 1-minute load average when it was taken
(``bench_coupling.csv``, ``bench_sweep.csv``).

The BLAS threads (``bench_coupling_blas.csv``; ``--blas-only``: only these): the warm
level-3 threshold in new interpreters with OpenBLAS on its default threads and on one,
alternating.

The main job in a new process (``bench_new_process.csv``; ``--new-process-only``: only
these, e.g. ``PYTHONPATH=OLD_TREE python bench_coupling.py --new-process-only --out DIR``
to compare two versions): ``skfsi snap --json`` (all levels), ``skfsi shell --modes
--json`` and ``skfsi drag --delta 0.6 --rtol 1e-3 --json`` from the shell against the
same command warm in this process (``skfsi.cli.main``, after a first call); medians of 5
(one run with ``--quick``), the 1-minute load before each run.

``--quick`` (CI: a check that every new process runs, not a benchmark): one run of each,
the per-level new process for level 3 only, the BLAS rows one call after the warm-up, no
cache-filling first run nor first warm call before the main job's rows (``shell --modes``
costs ~7 s CPU a call).

    python bench_coupling.py [--quick] [--out DIR] [--blas-only] [--new-process-only]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import machine, parser, timed, write_csv

from skfsi import fig1c_scene
from skfsi.coupling import predict_threshold


def load() -> float:
    """The 1-minute load average (NaN where /proc is missing)."""
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except OSError:
        return float("nan")


def wall(cmd: list[str]) -> tuple[float, str]:
    """Wall time of ``skfsi cmd`` in a new process, and its stdout."""
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "skfsi", *cmd], check=True, capture_output=True)
    return time.perf_counter() - t0, run.stdout.decode()


def small_sweep(repeat: int) -> dict:
    """The 4-case level-1 sweep and one level-1 snap, each from a new process (medians)."""
    sweeps, snaps, executor = [], [], ""
    with tempfile.TemporaryDirectory() as tmp:
        grid = Path(tmp) / "grid.csv"
        grid.write_text("theta-deg,h-mm\n25,0.2\n30,0.2\n35,0.2\n40,0.2\n")
        for k in range(repeat):
            snaps.append(wall(["snap", "--json", "--level", "1"])[0])
            seconds, stdout = wall(["sweep", str(grid), "--out", f"{tmp}/sweep{k}", "--json"])
            sweeps.append(seconds)
            executor = json.loads(stdout)["executor"]
    sweeps.sort()
    snaps.sort()
    row = dict(
        sweep_seconds=sweeps[len(sweeps) // 2],
        snap_seconds=snaps[len(snaps) // 2],
        executor=executor,
        cpus=os.cpu_count(),
        load_1min=load(),
    )
    row["ratio"] = row["sweep_seconds"] / row["snap_seconds"]
    return row


#: The warm level-3 threshold in a fresh interpreter (a median of ``{repeat}``, 5 or with
#: ``--quick`` 1, after one warm-up).
WARM_SNIPPET = """
import time, statistics
from skfsi import fig1c_scene
from skfsi.coupling import predict_threshold
scene = fig1c_scene()
predict_threshold(scene, 3)
ts = []
for _ in range({repeat}):
    t0 = time.perf_counter()
    predict_threshold(scene, 3)
    ts.append(time.perf_counter() - t0)
print(statistics.median(ts))
"""


def warm_by_blas_threads(repeat: int, calls: int = 5) -> list[dict]:
    """The warm level-3 threshold (median of ``calls``) with OpenBLAS on its default
    threads and on one, in alternating new interpreters (the sparse LU's small dense
    blocks call the BLAS: on 2 loaded cores its threads only contend)."""
    rows = []
    for k in range(repeat):
        for threads in ("default", "1"):
            env = dict(os.environ)
            if threads == "1":
                for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
                    env[v] = "1"
            out = subprocess.run(
                [sys.executable, "-c", WARM_SNIPPET.format(repeat=calls)],
                env=env,
                check=True,
                capture_output=True,
            )
            rows.append(
                dict(
                    run=k,
                    blas_threads=threads,
                    warm_seconds=float(out.stdout.split()[-1]),
                    load_1min=load(),
                )
            )
            print(f"level 3 warm, BLAS threads {threads}: {rows[-1]['warm_seconds']:.3f} s")
    return rows


def new_process_rows(repeat: int, fill: bool = True) -> list[dict]:
    """The main job and ``shell --modes``: a new process against the same work warm
    (``fill``: after a first new process that fills numba's cache and the page cache, and
    a first call in this process; without, ``warm`` includes the first call's set-up)."""
    import contextlib
    import io
    import statistics

    from skfsi.cli import main as skfsi_main

    def in_process(cmd):
        with contextlib.redirect_stdout(io.StringIO()):
            skfsi_main(cmd)

    rows = []
    jobs = {
        "snap --json (levels 0-3)": ["snap", "--json"],
        "shell --modes --json": ["shell", "--modes", "--json"],
        "drag --delta 0.6 --rtol 1e-3 --json": [
            "drag",
            "--delta",
            "0.6",
            "--rtol",
            "1e-3",
            "--json",
        ],
    }
    for name, cmd in jobs.items():
        if fill:
            wall(cmd)  # the numba cache filled, the files in the page cache
        if fill:
            in_process(cmd)  # warm: the same command in this process, after a first call
        warm = timed(in_process, cmd, repeat=repeat)[0]
        walls, loads = [], []
        for _ in range(repeat):
            loads.append(load())
            walls.append(wall(cmd)[0])
        rows.append(
            dict(
                job=name,
                new_process_seconds=statistics.median(walls),
                new_process_min=min(walls),
                warm_seconds=warm,
                ratio=statistics.median(walls) / warm,
                load_1min=f"{min(loads):.2f}-{max(loads):.2f}",
                repeat=repeat,
                machine=machine(),
            )
        )
        print(
            f"{name}: new process {rows[-1]['new_process_seconds']:.2f} s, warm {warm:.2f} s "
            f"(median of {repeat}; load {rows[-1]['load_1min']})",
            flush=True,
        )
    return rows


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--blas-only", action="store_true", help="only the BLAS threads' comparison")
    p.add_argument(
        "--new-process-only", action="store_true", help="only the main job's new-process rows"
    )
    args = p.parse_args()
    if args.blas_only:
        write_csv(args.out / "bench_coupling_blas.csv", warm_by_blas_threads(3))
        return
    if args.new_process_only:
        write_csv(args.out / "bench_new_process.csv", new_process_rows(3 if args.quick else 5))
        return
    scene = fig1c_scene()
    repeat = 1 if args.quick else 3
    rows = []
    for level in (0, 1, 2, 3):
        predict_threshold(scene, level)  # compile / warm the caches once
        warm, r = timed(predict_threshold, scene, level, repeat=repeat)
        walls = []
        # --quick: the new process of level 3 alone (the same command as the others')
        for _ in range(repeat if level == 3 or not args.quick else 0):
            t0 = time.perf_counter()
            subprocess.run(
                [sys.executable, "-m", "skfsi", "snap", "--json", "--level", str(level)],
                check=True,
                capture_output=True,
            )
            walls.append(time.perf_counter() - t0)
        walls = sorted(walls) or [float("nan")]
        rows.append(
            dict(
                level=level,
                Q_cr_ml_min=r.Q_cr_ml_min,
                warm_seconds=warm,
                new_process_seconds=walls[len(walls) // 2],
                flow_solves=r.iterations if level >= 2 else 0,
                load_1min=load(),
            )
        )
        print(
            f"level {level}: Q_cr = {r.Q_cr_ml_min:.2f} mL/min, warm {warm:.3f} s, "
            f"new process {rows[-1]['new_process_seconds']:.2f} s (median of {repeat})"
        )
    write_csv(args.out / "bench_coupling.csv", rows)
    sw = small_sweep(repeat)
    print(
        f"4-case level-1 sweep ({sw['executor']}): {sw['sweep_seconds']:.2f} s, one snap "
        f"--level 1 {sw['snap_seconds']:.2f} s: {sw['ratio']:.2f}x (new processes, median of "
        f"{repeat}; load {sw['load_1min']:.2f})"
    )
    write_csv(args.out / "bench_sweep.csv", [sw])
    # --quick (CI): one run of each new process, a check that they run, not a median (the
    # numba cache is filled by then: CI's main job and the scripts before this one)
    blas = warm_by_blas_threads(1, 1) if args.quick else warm_by_blas_threads(3)
    write_csv(args.out / "bench_coupling_blas.csv", blas)
    write_csv(
        args.out / "bench_new_process.csv",
        new_process_rows(1, fill=False) if args.quick else new_process_rows(5),
    )
    print(f"machine: {machine()}")


if __name__ == "__main__":
    main()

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

The stages (``bench_coupling_stages.csv``; ``--stages-only``: only these, and with
``--ngsolve-python PYTHON`` the peer): the level-2 and level-3 thresholds, warm, under
cProfile on CPU time (``time.process_time``): flow solves, LU factorisations (scipy's
``splu``), back-substitutions, shell solves (``equilibrium_at_w``, ``newton_to_load``,
``snap``), remeshes and the CPU seconds of each stage (mesh: made, moved, checked;
assembly and the flow's post-processing; LU; back-substitutions; shell; transfer), then
the median CPU and wall seconds of 5 calls (``--quick``: 1) without the profiler against
NGSolve's fastest 0.1 % drag solve of ``bench_flow_side_by_side.csv`` (``_ngsolve_drag.py``, its
median of 7 after a warm-up, run just before and just after: the median of the two),
the ratio in NGSolve solves (goal: level 3 within 6) and the load.

``--quick`` (CI: a check that every new process runs, not a benchmark): one run of each,
the per-level new process for level 3 only, the BLAS rows one call after the warm-up, no
cache-filling first run nor first warm call before the main job's rows (``shell --modes``
costs ~7 s CPU a call).

    python bench_coupling.py [--quick] [--out DIR] [--blas-only] [--new-process-only]
        [--stages-only] [--ngsolve-python PYTHON]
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


#: The stages of a threshold: (name, functions whose cumulative CPU time it sums: file
#: suffix and function name). They do not nest in one another; "other" is the rest.
STAGES = (
    ("mesh", (("flow/domain.py", "mesh"), ("flow/domain.py", "move"))),
    ("lu", (("linsolve.py", "splu"),)),
    ("back_substitution", (("~", "<method 'solve' of 'SuperLU' objects>"),)),
    (
        "shell",
        (
            ("numerics/equilibrium.py", "equilibrium_at_w"),
            ("numerics/continuation.py", "newton_to_load"),
            ("shell/snapping.py", "snap"),
        ),
    ),
    (
        "transfer",
        (
            ("coupling/transfer.py", "traction_from_forces"),
            ("coupling/transfer.py", "meridian"),
            ("coupling/transfer.py", "material_coordinates"),
        ),
    ),
)


def _cumulative(stats, suffix: str, name: str) -> tuple[int, float]:
    """Calls and cumulative seconds of the function ``name`` in a file ending ``suffix``."""
    calls, seconds = 0, 0.0
    for (file, _, fn), (_, nc, _, ct, _) in stats.stats.items():
        if fn == name and file.endswith(suffix):
            calls, seconds = calls + nc, seconds + ct
    return calls, seconds


def ngsolve_cpu(python: str, out: Path, repeat: int = 7) -> dict:
    """NGSolve's fastest 0.1 % drag solve (``bench_flow_side_by_side.csv``'s verdict, or
    P2 hrim 3e-3 grading 0.5): its median CPU and wall seconds of ``repeat`` after a
    warm-up, in a new interpreter with one BLAS thread."""
    import csv
    import re

    cfg = dict(hrim=3e-3, maxh=1.0, grading=0.5, order=2)
    verdict = out / "bench_flow_side_by_side.csv"
    if verdict.exists():
        with open(verdict) as f:
            for r in csv.DictReader(f):
                c = re.match(r"P(\d) hrim=(\S+) grading=(\S+) maxh=(\S+)", r["config"])
                if c and r["target"] == "0.001" and "fastest reaching" in r["tool"]:
                    cfg = dict(hrim=float(c[2]), maxh=float(c[4]), grading=float(c[3]))
                    cfg["order"] = int(c[1])
    script = (Path(__file__).parent / "_ngsolve_drag.py").read_text()
    arg = json.dumps({"configs": [cfg], "repeat": repeat, "R": 0.6})
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    run = subprocess.run([python, "-c", script, arg], capture_output=True, text=True, env=env)
    d = json.loads(run.stdout.splitlines()[-1])
    return dict(config=cfg, cpu=d["cpu_seconds"], wall=d["seconds"], version=d["version"])


def _stage_row(scene, level: int, factorised: list[int], repeat: int = 5) -> dict:
    """One level's threshold, warm: profiled on CPU time (counts, stages), then the
    median CPU and wall seconds of ``repeat`` calls without the profiler."""
    import cProfile
    import pstats
    import statistics

    predict_threshold(scene, level)  # warm
    factorised[0] = 0
    prof = cProfile.Profile(time.process_time)
    c0 = time.process_time()
    prof.enable()
    r = predict_threshold(scene, level)
    prof.disable()
    profiled = time.process_time() - c0
    stats = pstats.Stats(prof)
    row = dict(level=level, Q_cr_ml_min=r.Q_cr_ml_min, flow_solves=r.iterations)
    row["lu_factorisations"] = factorised[0]
    row["back_substitutions"] = _cumulative(stats, *STAGES[2][1][0])[0]
    row["shell_solves"] = sum(_cumulative(stats, *f)[0] for f in STAGES[3][1])
    row["remeshes"] = r.remeshes
    row["profiled_cpu_seconds"] = profiled
    for name, fns in STAGES:
        row[f"cpu_{name}"] = sum(_cumulative(stats, *f)[1] for f in fns)
    row["cpu_other"] = profiled - sum(row[f"cpu_{name}"] for name, _ in STAGES)
    cpu, walls = [], []
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        predict_threshold(scene, level)
        cpu.append(time.process_time() - c0)
        walls.append(time.perf_counter() - t0)
    row["cpu_seconds"] = statistics.median(cpu)
    row["wall_seconds"] = statistics.median(walls)
    row["load_1min"] = load()
    return row


def stage_rows(
    levels=(2, 3), ngsolve: str | None = None, out: Path | None = None, repeat: int = 5
) -> list[dict]:
    """The thresholds' stages, counts and CPU seconds (:func:`_stage_row`), and the ratio
    to NGSolve's 0.1 % solve (``ngsolve``: its interpreter) measured just before and after."""
    import statistics

    import skfsi.flow.system as flow_system

    factorised = [0]
    splu = flow_system.splu

    def counted(*args, **kw):
        factorised[0] += 1
        return splu(*args, **kw)

    scene = fig1c_scene()
    peer = [ngsolve_cpu(ngsolve, out)] if ngsolve else []
    flow_system.splu = counted
    try:
        rows = [_stage_row(scene, level, factorised, repeat) for level in levels]
    finally:
        flow_system.splu = splu
    if ngsolve:
        peer.append(ngsolve_cpu(ngsolve, out))
        cpu = statistics.median(p["cpu"] for p in peer)
        wall = statistics.median(p["wall"] for p in peer)
        for row in rows:
            row["ngsolve_cpu_seconds"] = cpu
            row["ngsolve_wall_seconds"] = wall
            row["ngsolve_solves_cpu"] = row["cpu_seconds"] / cpu
            row["ngsolve_solves_wall"] = row["wall_seconds"] / wall
            row["ngsolve"] = f"NGSolve {peer[0]['version']} {peer[0]['config']}"
    for row in rows:
        row["machine"] = machine()
        ratio = ""
        if ngsolve:
            ratio = (
                f" = {row['ngsolve_solves_cpu']:.2f} NGSolve 0.1 % solves "
                f"({row['ngsolve_cpu_seconds']:.3f} s CPU each; "
                f"wall {row['ngsolve_solves_wall']:.2f})"
            )
        print(
            f"level {row['level']}: {row['flow_solves']} flow solves, "
            f"{row['lu_factorisations']} LU, {row['back_substitutions']} back-substitutions, "
            f"{row['shell_solves']} shell solves, {row['remeshes']} remeshes; CPU "
            + ", ".join(f"{n} {row[f'cpu_{n}']:.3f}" for n, _ in STAGES)
            + f", other {row['cpu_other']:.3f} s (profiled); {row['cpu_seconds']:.3f} s CPU "
            f"warm, wall {row['wall_seconds']:.3f}{ratio} (load {row['load_1min']:.2f})",
            flush=True,
        )
    return rows


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--blas-only", action="store_true", help="only the BLAS threads' comparison")
    p.add_argument(
        "--new-process-only", action="store_true", help="only the main job's new-process rows"
    )
    p.add_argument(
        "--stages-only", action="store_true", help="only the stages of levels 2, 3 (and NGSolve)"
    )
    p.add_argument(
        "--ngsolve-python",
        help="an interpreter that imports ngsolve: the stages' ratio to its 0.1 %% solve",
    )
    args = p.parse_args()
    stages = stage_rows(ngsolve=args.ngsolve_python, out=args.out, repeat=1 if args.quick else 5)
    write_csv(args.out / "bench_coupling_stages.csv", stages)
    if args.stages_only:
        return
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

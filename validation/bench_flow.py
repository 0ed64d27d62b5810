"""The Stokes solver's speed, and the drag to 0.1 % and to 1e-5 side by side with NGSolve.

The delta = 0.6 disk (Gamma = 5.4030304, ``flow_convergence.py``'s reference, +- 1e-8).
Every timing is a median of repeated calls after a warm-up, in this process, with the
BLAS on one thread (``OPENBLAS_NUM_THREADS`` and friends set to 1 before numpy is
imported, as NGSolve runs here), on a machine whose load is reported (``uptime``):
read the ratios, not the seconds.

1. ``bench_flow.csv``: one solve on the graded mesh at several sizes, P2-P1 and P3-P2
   (mesh, assembly, solve, estimate); :func:`skfsi.flow.drag_to_tolerance` at rtol = 1e-3,
   1e-4, 1e-5 (every mesh, solve and estimate it makes); a re-solve after
   ``move_obstacle`` with the previous factors; the structured mesher.
2. ``bench_flow_ngsolve.csv`` (with ``--ngsolve-python PYTHON``, an interpreter that
   imports ngsolve, e.g. ``python3 -m venv /tmp/ngs && /tmp/ngs/bin/pip install ngsolve``;
   never a dependency of skfsi): the same problem in NGSolve over a grid of
   configurations — netgen's 2-d mesher graded to the rim (``maxh`` at the rim point,
   ``grading``, the largest element ``maxh``), the slit opened by duplicating the disk's
   nodes for the downstream elements, Taylor-Hood P2-P1 (UMFPACK: sparse Cholesky meets
   zero pivots there), P3-P2 and P4-P3 (sparse Cholesky) with the same r-weighted forms,
   the drag as the consistent reaction; mesh, assembly, solve, force and total seconds.
3. ``bench_flow_side_by_side.csv``, the verdict: for the targets 1e-3 and 1e-5, skfsi's
   ``drag_to_tolerance(rtol)`` (its error and estimate: the user knows the accuracy;
   ``gamma`` the adjoint-corrected drag) against the fastest NGSolve configuration of the
   grid whose error (known here from the reference, not by NGSolve) is below the target,
   and against the fastest "converged" one (every finer ``hrim`` of the same order,
   grading and ``maxh`` below the target too: not a sign change of the error passing
   through zero); ``ratio`` = skfsi's seconds / NGSolve's. Then the new-process rows:
   the wall time of ``skfsi drag --delta 0.6 --rtol R --json`` from the shell (imports,
   numba's cache loads and the first call's set-up included) beside its own ``seconds``
   field and the warm call, and NGSolve's new process for the configuration of the
   verdict (import, mesh, assembly, solve, force), medians of 5, the 1-minute load
   beside each; and the floor: a new process importing numpy, scipy and scikit-fem (the
   drag calls no numba kernel since issue 23), and the same with numba imported and one
   call of a cached numba kernel (what a command calling one pays; numba's registries load
   on the first). Every new process runs with Python's bytecode cached, as an installed
   package has it (in a temporary ``PYTHONPYCACHEPREFIX``).

``--quick`` (CI, ~8 s of CPU, was 35 s): one size per degree, one call after each warm-up,
the new processes once without a warm-up and without the floor rows, NGSolve on the last
verdict's configurations only; it exits 1 unless :func:`checks` hold (every estimate above
its error against :data:`REFERENCE` and below rtol, the command in a new process reporting
the warm call's Gamma and estimate).
``--verdict-only``: the last verdict's NGSolve configurations against skfsi, warm, twice
interleaved (``bench_flow_verdict.csv``: a quick re-check of the ratios in one run).
``--new-process-only``: only skfsi's new-process rows (``bench_flow_new_process.csv``),
e.g. to compare two versions: ``PYTHONPATH=OLD_TREE python bench_flow.py
--new-process-only --out DIR``.

    python bench_flow.py [--quick] [--out DIR] [--ngsolve-python PYTHON] [--new-process-only]
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import json  # noqa: E402
import logging  # noqa: E402
import math  # noqa: E402
import resource  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _common import machine, parser, write_csv  # noqa: E402

from skfsi.flow import StokesSolver, drag_to_tolerance, obstacle_curve, solve_stokes  # noqa: E402
from skfsi.flow.estimate import drag_error  # noqa: E402
from skfsi.mesh import GradedSpec, MeshSpec, graded_mesh, tube_mesh  # noqa: E402

logging.getLogger("skfem").setLevel(logging.ERROR)
#: Gamma of the delta = 0.6 disk (validation/flow_convergence.py: P3 corrected by its
#: estimate on two meshes, which agree to 1e-8).
REFERENCE = 5.4030304
#: The side-by-side targets.
TARGETS = (1e-3, 1e-5)
#: Run by the NGSolve interpreter (``python -c``): one JSON line per configuration.
NGSOLVE_SCRIPT = (Path(__file__).parent / "_ngsolve_drag.py").read_text()


def load() -> str:
    try:
        return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "load average unknown"


def median_time(fn, n: int, cpu: list | None = None):
    """Median wall time of n calls of fn after one warm-up, and the last result; the
    median CPU time (``time.process_time``) appended to ``cpu`` if given (on a shared
    machine the CPU seconds of two one-threaded codes compare where their wall times,
    waiting for a core, do not)."""
    fn()
    ts, cs, out = [], [], None
    for _ in range(n):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
    if cpu is not None:
        cpu.append(float(np.median(cs)))
    return float(np.median(ts)), out


def one_solve(size: float, degree: int) -> dict:
    t0 = time.perf_counter()
    tube = graded_mesh(obstacle_curve(0.6), GradedSpec(size=size))
    t1 = time.perf_counter()
    sol = solve_stokes(tube, degree=degree)
    t2 = time.perf_counter()
    err = drag_error(sol)
    t3 = time.perf_counter()
    return dict(sol=sol, err=err, stages=dict(mesh=t1 - t0, solve=t2 - t1, estimate=t3 - t2))


def timing_rows(n: int, quick: bool) -> list[dict]:
    rows = []
    sizes = {
        2: (2.0,) if quick else (2.0, 1.41, 1.0),
        3: (3.0,) if quick else (3.0, 2.12, 1.5),
    }
    for k, fs in sizes.items():
        for f in fs:
            sec, r = median_time(lambda f=f, k=k: one_solve(f, k), n)
            sol = r["sol"]
            err = abs(sol.gamma / REFERENCE - 1)
            stages = r["stages"] | {f"solver_{a}": b for a, b in sol.seconds.items()}
            print(
                f"graded size={f} P{k}: {sec * 1e3:.0f} ms ("
                + ", ".join(f"{a} {b * 1e3:.0f}" for a, b in stages.items())
                + f"), {sol.dofs} dofs, error {err:.1e}"
            )
            rows.append(
                dict(
                    case=f"graded size={f} P{k} (mesh, solve, estimate)",
                    seconds=sec,
                    dofs=sol.dofs,
                    rel_error=err,
                    **{f"s_{a}": b for a, b in stages.items()},
                )
            )
    # (quick: the side-by-side targets below time drag_to_tolerance)
    for rtol in () if quick else (1e-3, 1e-4, 1e-5):
        sec, res = median_time(lambda rtol=rtol: drag_to_tolerance(0.6, rtol=rtol), n)
        err = abs(res.gamma / REFERENCE - 1)
        print(
            f"drag_to_tolerance(rtol={rtol:.0e}): {sec * 1e3:.0f} ms, {res.dofs} dofs, "
            f"{len(res.history)} mesh(es), error {err:.1e}, estimate {res.gamma_error_estimate:.1e}"
        )
        rows.append(
            dict(
                case=f"drag_to_tolerance rtol={rtol:.0e}",
                seconds=sec,
                dofs=res.dofs,
                rel_error=err,
                estimate=res.gamma_error_estimate,
                meshes=len(res.history),
            )
        )
    # a coupling-like re-solve: the cap opens by 1 deg, same topology, previous factors
    c20, c21 = obstacle_curve(0.6, math.radians(20)), obstacle_curve(0.6, math.radians(21))
    first = graded_mesh(c20)
    moved = first.move_obstacle(c21)
    for label, reuse in (("fresh LU", False), ("reused LU", True)):
        ts = []
        for _ in range(n):
            solver = StokesSolver(first)
            dofs = solver.solve().dofs
            t0 = time.perf_counter()
            solver.solve(moved) if reuse else solve_stokes(moved)
            ts.append(time.perf_counter() - t0)
        print(f"graded move_obstacle + re-solve, {label}: {np.median(ts) * 1e3:.0f} ms")
        rows.append(
            dict(
                case=f"graded move_obstacle + re-solve ({label})",
                seconds=float(np.median(ts)),
                dofs=dofs,
            )
        )
    sec, sol = median_time(lambda: solve_stokes(tube_mesh(obstacle_curve(0.6), MeshSpec())), n)
    rows.append(
        dict(
            case="structured MeshSpec() mesh + solve",
            seconds=sec,
            dofs=sol.dofs,
            rel_error=abs(sol.gamma / REFERENCE - 1),
        )
    )
    print(f"structured mesh + solve: {sec * 1e3:.0f} ms, {sol.dofs} dofs")
    return rows


def skfsi_targets(n: int) -> dict:
    out = {}
    for target in TARGETS:
        cpu: list[float] = []
        sec, res = median_time(lambda t=target: drag_to_tolerance(0.6, rtol=t), n, cpu)
        stages = {}
        for h in res.history:
            for a, b in h.items():
                if a.startswith("seconds_"):
                    stages[a[8:]] = stages.get(a[8:], 0.0) + b
        out[target] = dict(
            seconds=sec,
            cpu_seconds=cpu[0],
            dofs=res.dofs,
            error=abs(res.gamma / REFERENCE - 1),
            estimate=res.gamma_error_estimate,
            meshes=len(res.history),
            stages=stages,
            gamma=res.gamma,
        )
    return out


def checks(ours: dict, fresh: list[dict]) -> list[str]:
    """What must hold whatever the machine's speed (the failures; ``--quick`` exits 1 on
    one): per target, the error of ``drag_to_tolerance`` (against :data:`REFERENCE`) below
    its estimate and the estimate below rtol, and the command in a new process reporting
    the warm call's Gamma (the same mesh and solve: to 1e-12) and estimate."""
    bad = []
    for t, o in ours.items():
        if not o["error"] <= o["estimate"] <= t:
            bad.append(f"rtol {t:g}: error {o['error']:.2e}, estimate {o['estimate']:.2e}")
    for r in fresh:
        t = next((t for t in ours if r["case"] == f"new process: skfsi drag --rtol {t:g}"), None)
        if t is None:
            continue
        g = r.get("gamma")
        if g is None or abs(g / ours[t]["gamma"] - 1) > 1e-12:
            bad.append(f"new process at rtol {t:g}: gamma {g} against {ours[t]['gamma']} warm")
        elif abs(r.get("gamma_error_estimate") / ours[t]["estimate"] - 1) > 1e-9:
            bad.append(f"new process at rtol {t:g}: another estimate than the warm call's")
    return bad


_PYCACHE = tempfile.mkdtemp(prefix="skfsi-bench-pycache-")


def _installed_env() -> dict:
    """The environment of a user's install: Python's bytecode cached. A
    ``PYTHONDONTWRITEBYTECODE`` (set on the agents' machine) makes every new process compile
    skfsi's sources again, 0.11 s of CPU of drag's 1.6 s (measured); the bytecode goes to
    a temporary ``PYTHONPYCACHEPREFIX``, not into the source tree."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return env | {"PYTHONPYCACHEPREFIX": _PYCACHE}


def _children_cpu() -> float:
    """CPU seconds (user + system) of the finished child processes so far."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def new_process(cmd: list[str], n: int, warm_up: bool = True) -> dict:
    """Median wall time of ``cmd`` in n new processes, and their median CPU time (user +
    system), the 1-minute load before each, the median of the JSON ``seconds`` field
    of its output (when it prints one) and the last output's JSON (``json``). One
    discarded run first (``warm_up``): numba's cache filled, the bytecode written, the
    files in the page cache (:func:`_installed_env`). Without it (``--quick``: a check, not
    a timing) the interpreter's own bytecode caches serve: a fresh
    ``PYTHONPYCACHEPREFIX`` would compile every module imported, 4 s of CPU."""
    env = _installed_env() if warm_up else dict(os.environ)
    if warm_up:
        subprocess.run(cmd, check=True, capture_output=True, env=env)
    walls, cpus, inner, loads, last = [], [], [], [], None
    for _ in range(n):
        loads.append(os.getloadavg()[0])
        c0 = _children_cpu()
        t0 = time.perf_counter()
        done = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env)
        walls.append(time.perf_counter() - t0)
        cpus.append(_children_cpu() - c0)
        try:
            last = json.loads(done.stdout.splitlines()[-1])
            inner.append(float(last["seconds"]))
        except (ValueError, KeyError, IndexError, TypeError):
            pass
    return dict(
        seconds=float(np.median(walls)),
        seconds_min=float(np.min(walls)),
        cpu_seconds=float(np.median(cpus)),
        inner_seconds=float(np.median(inner)) if inner else float("nan"),
        load_1min=f"{min(loads):.2f}-{max(loads):.2f}",
        json=last,
    )


#: The drag's import floor (numpy, scipy and scikit-fem: it calls no numba kernel).
FLOOR = "import numpy, scipy.sparse.linalg, scipy.spatial, skfem"
#: The floor, numba and one call of a cached numba kernel (the mesher's crossings test:
#: what a command that calls a kernel pays on top of the floor).
FIRST_DISPATCH = (
    f"{FLOOR}; import numpy as np; from skfsi.mesh.kernels import crossings; "
    "z = np.zeros((1, 2)); crossings(z, z + 1.0, z, z + 1.0)"
)


def skfsi_new_process(n: int, warm: dict | None = None, quick: bool = False) -> list[dict]:
    """``skfsi drag --delta 0.6 --rtol R --json`` from the shell, per target (``quick``:
    one run each, no warm-up and no floor: a check that the command runs and reports what
    the warm call does, :func:`checks`)."""
    rows = []
    for t in TARGETS:
        cmd = [sys.executable, "-m", "skfsi", "drag", "--delta", "0.6", "--rtol", f"{t:g}"]
        r = new_process([*cmd, "--json"], n, warm_up=not quick)
        w = (warm or {}).get(t, {}).get("seconds", float("nan"))
        out = r.pop("json") or {}
        rows.append(
            dict(case=f"new process: skfsi drag --rtol {t:g}", warm_seconds=w, **r)
            | {"gamma": out.get("gamma"), "gamma_error_estimate": out.get("gamma_error_estimate")}
        )
        print(
            f"new process, skfsi drag --rtol {t:g}: {r['seconds']:.3f} s (CPU "
            f"{r['cpu_seconds']:.3f} s; its seconds field {r['inner_seconds']:.3f} s, warm "
            f"{w:.3f} s; load {r['load_1min']})"
        )
    if quick:
        return rows
    floor = new_process([sys.executable, "-c", FLOOR], n)
    rows.append(dict(case="new process: import numpy, scipy, skfem (the floor)", **floor))
    print(
        f"new process, the imports' floor: {floor['seconds']:.3f} s (CPU "
        f"{floor['cpu_seconds']:.3f} s; load {floor['load_1min']})"
    )
    # numba's first call of a cached kernel loads its typing and lowering registries
    # (numba.np.random and all: BaseContext.refresh), whichever kernel it is
    dispatch = new_process([sys.executable, "-c", FIRST_DISPATCH], n)
    rows.append(dict(case="new process: the floor, numba and its first cached call", **dispatch))
    print(
        f"new process, the floor, numba and its first cached call: {dispatch['seconds']:.3f} s "
        f"(CPU {dispatch['cpu_seconds']:.3f} s; load {dispatch['load_1min']})"
    )
    return rows


def ngsolve_new_process(python: str, cfg: dict, n: int) -> dict:
    """NGSolve's new process for one configuration: import, mesh, assembly, solve, force."""
    arg = json.dumps({"configs": [cfg], "repeat": 0, "R": 0.6, "once": True})
    r = new_process([python, "-c", NGSOLVE_SCRIPT, arg], n)
    r.pop("json")
    return r


def verdict_configs(out) -> list[tuple[str, str, dict]]:
    """(target, tool, NGSolve configuration) of the last verdict's rows."""
    import csv
    import re

    rows = []
    with open(out / "bench_flow_side_by_side.csv") as f:
        for r in csv.DictReader(f):
            c = re.match(r"P(\d) hrim=(\S+) grading=(\S+) maxh=(\S+)", r["config"])
            if c:
                cfg = dict(hrim=float(c[2]), maxh=float(c[4]), grading=float(c[3]))
                rows.append((r["target"], r["tool"], cfg | dict(order=int(c[1]))))
    return rows


def converged(grid: list[dict], r: dict, target: float) -> bool:
    """Every finer ``hrim`` of ``r``'s order, grading and maxh meets the target too."""
    same = [
        q
        for q in grid
        if (q["order"], q["grading"], q["maxh"]) == (r["order"], r["grading"], r["maxh"])
        and q["hrim"] < r["hrim"]
    ]
    return all(q["rel_error"] <= target for q in same)


#: The configurations of the full grid's last verdict (the fastest reaching 1e-3 and 1e-5,
#: and the fastest converged ones), for ``--quick`` without a verdict file.
QUICK_GRID = (
    dict(hrim=3e-3, maxh=1.0, grading=0.5, order=2),
    dict(hrim=3e-3, maxh=1.0, grading=0.4, order=3),
    dict(hrim=1e-3, maxh=1.0, grading=0.3, order=2),
    dict(hrim=1e-4, maxh=1.0, grading=0.5, order=4),
)


def ngsolve_grid(quick: bool, out=None) -> list[dict]:
    """The NGSolve configurations: the full grid, or (quick) the last verdict's (in
    ``out``) or :data:`QUICK_GRID`: a quick run against any two configurations named the
    slower of two tools the faster."""
    if quick:
        if out is not None and (out / "bench_flow_side_by_side.csv").exists():
            cfgs = [c for _, _, c in verdict_configs(out)]
            return [c for i, c in enumerate(cfgs) if c not in cfgs[:i]]
        return [dict(c) for c in QUICK_GRID]
    return [
        dict(hrim=h, maxh=m, grading=g, order=k)
        for k in (2, 3, 4)
        for h in (3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5)
        for g in (0.2, 0.3, 0.4, 0.5)
        for m in (0.3, 0.6, 1.0)
    ]


def ngsolve_runs(python: str, n: int, quick: bool, out=None) -> list[dict]:
    cfg = json.dumps({"configs": ngsolve_grid(quick, out), "repeat": n, "R": 0.6})
    done = subprocess.run(
        [python, "-c", NGSOLVE_SCRIPT, cfg],
        capture_output=True,
        text=True,
        timeout=7200,
        env=os.environ | {"OMP_NUM_THREADS": "1"},
    )
    if done.returncode != 0:
        print(f"NGSolve failed ({python}):\n{done.stderr[-2000:]}")
    rows = []
    for line in done.stdout.splitlines():
        d = json.loads(line)
        err = abs(d["gamma"] / REFERENCE - 1) if d["gamma"] == d["gamma"] else float("nan")
        rows.append(
            dict(
                version=d["version"],
                order=d["order"],
                hrim=d["hrim"],
                maxh=d["maxh"],
                grading=d["grading"],
                inverse=d["inverse"],
                dofs=d["dofs"],
                rel_error=err,
                **{f"s_{k}": v for k, v in d["stages"].items()},
                seconds=d["seconds"],
                cpu_seconds=d["cpu_seconds"],
            )
        )
    return rows


def main() -> None:
    p = parser(__doc__)
    p.add_argument(
        "--ngsolve-python",
        default=None,
        metavar="PYTHON",
        help="an interpreter that imports ngsolve, for the side-by-side comparison",
    )
    p.add_argument(
        "--new-process-only",
        action="store_true",
        help="only skfsi's new-process rows (bench_flow_new_process.csv)",
    )
    p.add_argument(
        "--verdict-only",
        action="store_true",
        help="only the last verdict's NGSolve configurations against skfsi, warm "
        "(bench_flow_verdict.csv; needs --ngsolve-python)",
    )
    args = p.parse_args()
    n = 1 if args.quick else 7  # quick: one call after the warm-up, a check that it runs
    print(f"machine: {machine()}, {load()}")
    if args.verdict_only:
        # the last verdict's NGSolve configurations against skfsi, warm, twice interleaved
        cfgs = [c for _, _, c in verdict_configs(args.out)]
        rows = []
        for _ in range(2):
            for t, v in skfsi_targets(n).items():
                rows.append(dict(tool=f"skfsi drag_to_tolerance rtol={t:g}", **v, load=load()))
                rows[-1].pop("stages")
            for cfg in cfgs:
                q = json.dumps({"configs": [cfg], "repeat": n, "R": 0.6})
                done = subprocess.run(
                    [args.ngsolve_python, "-c", NGSOLVE_SCRIPT, q],
                    capture_output=True,
                    text=True,
                    env=os.environ | {"OMP_NUM_THREADS": "1"},
                )
                d = json.loads(done.stdout.splitlines()[-1])
                err = abs(d["gamma"] / REFERENCE - 1)
                rows.append(
                    dict(tool=f"NGSolve {cfg}", seconds=d["seconds"], dofs=d["dofs"], error=err)
                    | dict(cpu_seconds=d["cpu_seconds"], load=load())
                )
        for r in rows:
            ms, cms = r["seconds"] * 1e3, r["cpu_seconds"] * 1e3
            print(
                f"{r['tool']:66s} {ms:7.1f} ms (CPU {cms:6.1f} ms), error {r['error']:.1e}, "
                f"{r['load']}"
            )
            r["machine"] = machine()
        write_csv(args.out / "bench_flow_verdict.csv", rows)
        return
    if args.new_process_only:
        m = 3 if args.quick else 5
        rows = skfsi_new_process(m)
        if args.ngsolve_python:  # the configurations of the last verdict
            for target, tool, cfg in verdict_configs(args.out):
                q = ngsolve_new_process(args.ngsolve_python, cfg, m)
                case = f"new process: NGSolve {tool} for {target} ({cfg})"
                rows.append(dict(case=case, **q))
                print(
                    f"{case}: {q['seconds']:.3f} s (CPU {q['cpu_seconds']:.3f} s; "
                    f"load {q['load_1min']})"
                )
        for r in rows:
            r["machine"] = machine()
        write_csv(args.out / "bench_flow_new_process.csv", rows)
        return
    rows = timing_rows(n, args.quick)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    for r in rows:
        r["peak_MB"] = peak
        r["machine"] = machine()
    write_csv(args.out / "bench_flow.csv", rows)
    python = args.ngsolve_python
    if python is None:
        try:
            import ngsolve  # noqa: F401

            python = sys.executable
        except ImportError:
            print("NGSolve: not importable here and no --ngsolve-python given: skfsi only")
    # the side-by-side: both in this run, one after the other, twice interleaved
    ours, theirs = {}, []
    for _ in range(1 if args.quick else 2):
        s = skfsi_targets(n)
        for t, v in s.items():
            ours.setdefault(t, []).append(v)
        if python is not None:
            theirs.append(ngsolve_runs(python, n, args.quick, args.out))
    ours = {t: min(v, key=lambda d: d["seconds"]) for t, v in ours.items()}
    grid = []
    if theirs:
        # per configuration, the faster of the two passes (the same meshes and errors)
        by_key = {}
        for pass_rows in theirs:
            for r in pass_rows:
                key = (r["order"], r["hrim"], r["maxh"], r["grading"])
                if key not in by_key or r["seconds"] < by_key[key]["seconds"]:
                    by_key[key] = r
        grid = list(by_key.values())
        for r in grid:
            r["machine"] = machine()
        write_csv(args.out / "bench_flow_ngsolve.csv", grid)
    side = []
    if args.quick:
        print(
            f"\n--quick: NGSolve ran {len(grid)} configurations only (the last full run's "
            "verdict ones, or the defaults of ngsolve_grid): its fastest may be missing"
        )
    print(f"\n{'target':>7s} {'tool':40s} {'dofs':>6s} {'error':>8s} {'seconds':>8s}  ratio (CPU)")
    verdict = {}
    for t in TARGETS:
        o = ours[t]
        ok = [r for r in grid if r["rel_error"] <= t]
        best = min(ok, key=lambda r: r["seconds"]) if ok else None
        steady = [r for r in ok if converged(grid, r, t)]
        best_c = min(steady, key=lambda r: r["seconds"]) if steady else None
        verdict[t] = best_c or best
        ratio = o["seconds"] / best["seconds"] if best else float("nan")
        side.append(
            dict(
                target=t,
                tool="skfsi drag_to_tolerance",
                config=f"rtol={t:g}, {o['meshes']} mesh(es)",
                dofs=o["dofs"],
                rel_error=o["error"],
                estimate=o["estimate"],
                seconds=o["seconds"],
                **{f"s_{k}": v for k, v in o["stages"].items()},
                ratio=ratio,
                ratio_converged=o["seconds"] / best_c["seconds"] if best_c else float("nan"),
                cpu_seconds=o["cpu_seconds"],
                cpu_ratio=o["cpu_seconds"] / best["cpu_seconds"] if best else float("nan"),
                machine=machine(),
                load=load(),
            )
        )
        print(
            f"{t:7.0e} {'skfsi drag_to_tolerance':40s} {o['dofs']:6d} {o['error']:8.1e} "
            f"{o['seconds']:8.4f}  {ratio:.2f} ({side[-1]['cpu_ratio']:.2f})"
        )
        for label, b in (("fastest reaching it", best), ("fastest converged", best_c)):
            if not b:
                continue
            cfg = (
                f"P{b['order']} hrim={b['hrim']:g} grading={b['grading']:g} "
                f"maxh={b['maxh']:g} ({b['inverse']})"
            )
            side.append(
                dict(
                    target=t,
                    tool=f"NGSolve {b['version']} ({label})",
                    config=cfg,
                    dofs=b["dofs"],
                    rel_error=b["rel_error"],
                    estimate="",
                    seconds=b["seconds"],
                    **{k: v for k, v in b.items() if k.startswith("s_")},
                    ratio=1.0,
                    cpu_seconds=b["cpu_seconds"],
                    machine=machine(),
                    load=load(),
                )
            )
            print(
                f"{'':7s} {('NGSolve ' + label + ': ' + cfg)[:40]:40s} {b['dofs']:6d} "
                f"{b['rel_error']:8.1e} {b['seconds']:8.4f}  "
                f"{o['seconds'] / b['seconds']:.2f} ({o['cpu_seconds'] / b['cpu_seconds']:.2f})"
            )
    # a new process, what a user waits for: skfsi's command line, NGSolve's script
    m = 1 if args.quick else 5
    fresh = skfsi_new_process(m, ours, args.quick)
    if python is not None:
        for t, b in verdict.items():
            if b is None:
                continue
            cfg = {k: b[k] for k in ("hrim", "maxh", "grading", "order")}
            r = ngsolve_new_process(python, cfg, m)
            fresh.append(
                dict(case=f"new process: NGSolve for {t:g} ({cfg})", warm_seconds=b["seconds"], **r)
            )
            print(
                f"new process, NGSolve {cfg}: {r['seconds']:.3f} s (CPU "
                f"{r['cpu_seconds']:.3f} s; load {r['load_1min']})"
            )
    for r in fresh:
        r["machine"] = machine()
    write_csv(args.out / "bench_flow_new_process.csv", fresh)
    write_csv(args.out / "bench_flow_side_by_side.csv", side)
    print(f"peak memory (process): {peak:.0f} MB; machine: {machine()}, {load()}")
    bad = checks(ours, fresh)
    print("checks: " + ("; ".join(bad) if bad else "all hold"))
    if bad:
        sys.exit(1)


if __name__ == "__main__":
    main()

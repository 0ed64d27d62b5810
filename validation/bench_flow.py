"""Performance of the Stokes solver (issue 3, item 4; issue 8, item 5). Writes bench_flow.csv.

The delta = 0.6 disk: mesh + assembly + solve + force, median of 5 runs, dofs, error
against the converged Gamma, where the time goes, for the structured mesher
(``MeshSpec``) and the graded Delaunay mesher (``GradedSpec(size=f)``), and for
``drag_to_tolerance(rtol=1e-3)`` (three meshes and an error estimate); peak memory;
a re-solve after ``move_obstacle``.
"""

import logging
import math
import resource
import time

import numpy as np
from _common import machine, parser, write_csv

from skfsi.flow import StokesSolver, drag, obstacle_curve, solve_stokes
from skfsi.flow.accuracy import drag_to_tolerance
from skfsi.mesh import GradedSpec, MeshSpec, graded_mesh, tube_mesh

logging.getLogger("skfem").setLevel(logging.ERROR)
#: validation/flow_convergence.py (graded meshes to f = 0.35, +- 2e-6; the issue's
#: independent value is 5.40303; flow_disks.py's rim-refined 5.40342 is 7e-5 high)
REFERENCE = 5.40303


def graded_drag(size: float):
    t0 = time.perf_counter()
    tube = graded_mesh(obstacle_curve(0.6), GradedSpec(size=size))
    t_mesh = time.perf_counter() - t0
    sol = solve_stokes(tube)
    sol.seconds["mesh"] = t_mesh
    return sol


def bench(label: str, fn, n: int) -> dict:
    """Median wall time of n calls of fn() -> FlowSolution, after one warm-up."""
    fn()
    runs = []
    for _ in range(n):
        t0 = time.perf_counter()
        sol = fn()
        runs.append((time.perf_counter() - t0, dict(sol.seconds)))
    total = float(np.median([r[0] for r in runs]))
    stages = {k: float(np.median([r[1][k] for r in runs])) for k in runs[0][1] if k != "krylov"}
    err = abs(sol.gamma / REFERENCE - 1)
    print(
        f"{label}: {total * 1e3:.0f} ms median of {n} ("
        + ", ".join(f"{k} {v * 1e3:.0f}" for k, v in stages.items())
        + f"), {sol.dofs} dofs, error {err:.1e}"
    )
    return dict(
        case=f"delta=0.6 {label}",
        seconds=total,
        dofs=sol.dofs,
        rel_error=err,
        **{f"s_{k}": v for k, v in stages.items()},
    )


def main() -> None:
    args = parser(__doc__).parse_args()
    n = 3 if args.quick else 5
    rows = []
    for h in (0.002, 0.001, 0.0005):
        spec = MeshSpec(h_rim=h)
        rows.append(bench(f"structured h_rim={h}", lambda spec=spec: drag(0.6, spec=spec), n))
    for f in (1.41, 1.3, 1.2, 1.0, 0.71):
        rows.append(bench(f"graded size={f}", lambda f=f: graded_drag(f), n))
    # the accuracy target: three meshes and the estimate
    drag_to_tolerance(0.6, rtol=1e-3)
    ts, res = [], None
    for _ in range(n):
        t0 = time.perf_counter()
        res = drag_to_tolerance(0.6, rtol=1e-3)
        ts.append(time.perf_counter() - t0)
    err = abs(res.gamma / REFERENCE - 1)
    print(
        f"drag_to_tolerance(rtol=1e-3): {np.median(ts) * 1e3:.0f} ms median of {n}, "
        f"{res.dofs} dofs (finest), error {err:.1e}, estimate {res.gamma_error_estimate:.1e}"
    )
    rows.append(
        dict(
            case="delta=0.6 drag_to_tolerance rtol=1e-3",
            seconds=float(np.median(ts)),
            dofs=res.dofs,
            rel_error=err,
        )
    )
    # a coupling-like re-solve: the cap moves by 1 deg of opening, same topology; the
    # previous shape's LU factors precondition GMRES instead of a new factorisation
    c20, c21 = obstacle_curve(0.6, math.radians(20)), obstacle_curve(0.6, math.radians(21))
    for mesher, first in (("structured", tube_mesh(c20, MeshSpec())), ("graded", graded_mesh(c20))):
        moved = first.move_obstacle(c21)
        for label, reuse in (("fresh LU", False), ("reused LU", True)):
            ts = []
            for _ in range(n):
                solver = StokesSolver(first)
                dofs = solver.solve().dofs
                t0 = time.perf_counter()
                solver.solve(moved) if reuse else solve_stokes(moved)
                ts.append(time.perf_counter() - t0)
            print(
                f"{mesher} move_obstacle + re-solve, {label}: {np.median(ts) * 1e3:.0f} ms median"
            )
            rows.append(
                dict(
                    case=f"{mesher} move_obstacle + re-solve ({label})",
                    seconds=float(np.median(ts)),
                    dofs=dofs,
                    rel_error="",
                )
            )
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory (process): {peak:.0f} MB; machine: {machine()}")
    for r in rows:
        r["peak_MB"] = peak
        r["machine"] = machine()
    write_csv(args.out / "bench_flow.csv", rows)


def iterative() -> None:
    """Direct LU against MINRES + AMG block preconditioner on growing meshes."""
    for spec in (MeshSpec(), MeshSpec().refined(2)):
        from skfsi.geometry import disk

        tube = tube_mesh(disk(0.6), spec)
        t0 = time.perf_counter()
        a = solve_stokes(tube)
        ta = time.perf_counter() - t0
        t0 = time.perf_counter()
        b = solve_stokes(tube, solver="iterative")
        tb = time.perf_counter() - t0
        k = b.seconds["krylov"]
        print(
            f"{a.dofs} dofs: direct {ta:.2f} s; MINRES {tb:.2f} s, {k.iterations} iterations, "
            f"true residual {k.residual:.1e}, Gamma differs by {abs(b.gamma / a.gamma - 1):.1e}"
        )


if __name__ == "__main__":
    main()
    iterative()

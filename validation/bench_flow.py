"""Performance of the Stokes solver (issue 3, item 4). Prints medians; writes bench_flow.csv.

The delta = 0.6 disk with the default mesh: mesh + assembly + solve, median of 5 runs,
dofs, peak memory, where the time goes; and a re-solve after ``move_obstacle``.
"""

import logging
import math
import resource
import time

import numpy as np
from _common import machine, parser, write_csv

from skfsi.flow import StokesSolver, drag, obstacle_curve, solve_stokes
from skfsi.mesh import MeshSpec, tube_mesh

logging.getLogger("skfem").setLevel(logging.ERROR)
REFERENCE = 5.40342  # validation/flow_disks.py: rim-refined, extrapolated, +- 1e-5 relative


def main() -> None:
    args = parser(__doc__).parse_args()
    n = 3 if args.quick else 5
    rows = []
    for h in (0.002, 0.001, 0.0005):
        spec = MeshSpec(h_rim=h)
        drag(0.6, spec=spec)
        runs = []
        for _ in range(n):
            t0 = time.perf_counter()
            sol = drag(0.6, spec=spec)
            runs.append((time.perf_counter() - t0, dict(sol.seconds)))
        total = float(np.median([r[0] for r in runs]))
        stages = {k: float(np.median([r[1][k] for r in runs])) for k in runs[0][1]}
        err = abs(sol.gamma / REFERENCE - 1)
        print(
            f"h_rim={h}: {total * 1e3:.0f} ms median of {n} (mesh {stages['mesh'] * 1e3:.0f}, "
            f"assembly {stages['assemble'] * 1e3:.0f}, solve {stages['solve'] * 1e3:.0f}, "
            f"post {stages['post'] * 1e3:.0f}), {sol.dofs} dofs, error {err:.1e}"
        )
        rows.append(
            dict(
                case=f"delta=0.6 h_rim={h}",
                seconds=total,
                dofs=sol.dofs,
                rel_error=err,
                **{f"s_{k}": v for k, v in stages.items()},
            )
        )
    # a coupling-like re-solve: the cap moves by 1 deg of opening, same topology; the
    # previous shape's LU factors precondition GMRES instead of a new factorisation
    first = tube_mesh(obstacle_curve(0.6, math.radians(20)), MeshSpec())
    moved = first.move_obstacle(obstacle_curve(0.6, math.radians(21)))
    for label, reuse in (("fresh LU", False), ("reused LU", True)):
        ts = []
        for _ in range(n):
            solver = StokesSolver(first)
            solver.solve()
            t0 = time.perf_counter()
            solver.solve(moved) if reuse else solve_stokes(moved)
            ts.append(time.perf_counter() - t0)
        print(f"move_obstacle + re-solve, {label}: {np.median(ts) * 1e3:.0f} ms median")
        rows.append(
            dict(
                case=f"move_obstacle + re-solve ({label})",
                seconds=float(np.median(ts)),
                dofs=first.dofs,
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

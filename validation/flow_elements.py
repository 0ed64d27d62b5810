"""Accuracy against cost of the flow discretisations: P2-P1 and P3-P2, two gradings (issue 15).

The delta = 0.6 and 0.9 disks (references from ``flow_convergence.py``). Per family, a
sequence of size factors; per mesh the wall time of what a tolerance costs — mesh, solve
and the error estimate (``skfsi.flow.estimate.drag_error``) — median of 3 after a warm-up,
BLAS on one thread; the dofs, the error of Gamma and its estimate.

* ``algebraic``: the default graded mesh, ``h = f c d^0.85`` towards the rim down to its
  rosette of rings at ratio 0.38 (``GradedSpec()``);
* ``geometric``: graded geometrically all the way, ``h = f c d`` (``grading = 1``, ``c =
  0.25``), the rosette's rings at the hp ratio 0.2 (``sigma = 0.2``: angles down to ~13 deg).

The rosette reaches 1e-8 in both (its innermost ring costs an error ~0.7 its size). The
chart (``flow_elements.png``): error against seconds and against dofs; ``flow_elements.csv``. The
verdict printed: per target error (1e-3, 1e-4, 1e-5), the cheapest family that reaches it
on the delta = 0.6 disk (``skfsi.flow.accuracy.DEGREE`` is chosen from it).
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import logging  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from _common import machine, parser, pyplot, write_csv  # noqa: E402

from skfsi.flow import obstacle_curve, solve_stokes  # noqa: E402
from skfsi.flow.estimate import drag_error  # noqa: E402
from skfsi.mesh import GradedSpec, graded_mesh  # noqa: E402

logging.getLogger("skfem").setLevel(logging.ERROR)

#: validation/flow_convergence.py (P3 corrected by its estimate, +- 5e-8 relative).
REFERENCES = {0.6: 5.4030304287, 0.9: 79.6597240972}
FAMILIES = {
    "P2 algebraic": (2, dict(), (2.5, 2.0, 1.6, 1.25, 1.0, 0.8)),
    "P3 algebraic": (3, dict(), (3.2, 2.5, 2.0, 1.6, 1.25, 1.0)),
    "P2 geometric": (2, dict(grading=1.0, c=0.25, sigma=0.2), (3.0, 2.0, 1.4, 1.0, 0.7)),
    "P3 geometric": (3, dict(grading=1.0, c=0.25, sigma=0.2), (3.0, 2.0, 1.4, 1.0, 0.7)),
}


def cost(delta: float, degree: int, spec: GradedSpec, n: int) -> dict:
    curve = obstacle_curve(delta)

    def once():
        t0 = time.perf_counter()
        tube = graded_mesh(curve, spec)
        t1 = time.perf_counter()
        sol = solve_stokes(tube, degree=degree)
        t2 = time.perf_counter()
        err = drag_error(sol)
        t3 = time.perf_counter()
        return tube, sol, err, (t1 - t0, t2 - t1, t3 - t2)

    once()
    runs = [once() for _ in range(n)]
    k = int(np.argsort([sum(r[3]) for r in runs])[n // 2])
    tube, sol, err, (tm, ts, te) = runs[k]
    q = tube.quality()
    return dict(
        dofs=sol.dofs,
        error=abs(sol.gamma / REFERENCES[delta] - 1.0),
        estimate=err.bound / abs(sol.drag),
        seconds=tm + ts + te,
        seconds_mesh=tm,
        seconds_solve=ts,
        seconds_estimate=te,
        min_angle_deg=q["min_angle_deg"],
    )


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    n = 1 if args.quick else 3
    deltas = (0.6,) if args.quick else (0.6, 0.9)
    rows = []
    for name, (degree, kw, sizes) in FAMILIES.items():
        for delta in deltas:
            for f in sizes[:3] if args.quick else sizes:
                r = cost(delta, degree, GradedSpec(size=f, tip=1e-8, **kw), n)
                rows.append(dict(family=name, delta=delta, size=f, **r, machine=machine()))
                print(
                    f"{name} delta={delta} f={f}: {r['dofs']} dofs, error {r['error']:.1e}, "
                    f"{r['seconds'] * 1e3:.0f} ms (mesh {r['seconds_mesh'] * 1e3:.0f}, solve "
                    f"{r['seconds_solve'] * 1e3:.0f}, estimate {r['seconds_estimate'] * 1e3:.0f}),"
                    f" min angle {r['min_angle_deg']:.1f}",
                    flush=True,
                )
    write_csv(args.out / "flow_elements.csv", rows)
    plt = pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.8))
    styles = {
        "P2 algebraic": "o-",
        "P3 algebraic": "s-",
        "P2 geometric": "o--",
        "P3 geometric": "s--",
    }
    for name, style in styles.items():
        for delta in (0.6, 0.9):
            rr = [r for r in rows if r["family"] == name and r["delta"] == delta]
            if not rr:
                continue
            c = (
                {"P2": "C0", "P3": "C3"}[name[:2]]
                if delta == 0.6
                else {"P2": "C2", "P3": "C1"}[name[:2]]
            )
            label = f"{name}, delta {delta}"
            ax[0].loglog(
                [r["seconds"] for r in rr],
                [r["error"] for r in rr],
                style,
                color=c,
                label=label,
                ms=4,
            )
            ax[1].loglog(
                [r["dofs"] for r in rr], [r["error"] for r in rr], style, color=c, label=label, ms=4
            )
    for a, xl in zip(ax, ("seconds (mesh + solve + estimate)", "dofs"), strict=True):
        a.set(xlabel=xl, ylabel="|Gamma error| (relative)")
        for t in (1e-3, 1e-5):
            a.axhline(t, color="k", lw=0.6, ls=":")
        a.grid(True, which="both", alpha=0.3)
    ax[0].legend(fontsize=7)
    ax[0].set_title("the drag's accuracy against its cost")
    fig.tight_layout()
    fig.savefig(args.out / "flow_elements.png", dpi=110)
    print(f"wrote {args.out / 'flow_elements.png'}")
    for target in (1e-3, 1e-4, 1e-5):
        best = {}
        for name in FAMILIES:
            rr = [
                r
                for r in rows
                if r["family"] == name and r["delta"] == 0.6 and r["error"] <= target
            ]
            if rr:
                best[name] = min(rr, key=lambda r: r["seconds"])
        if best:
            win = min(best, key=lambda k: best[k]["seconds"])
            print(
                f"to {target:.0e}: "
                + ", ".join(
                    f"{k} {v['seconds'] * 1e3:.0f} ms ({v['dofs']} dofs)" for k, v in best.items()
                )
                + f": cheapest {win}"
            )


if __name__ == "__main__":
    main()

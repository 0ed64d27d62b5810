r"""Convergence of the drag and the reliability of its error estimate (issues 8 and 15).

The cases: the disk at delta = 0.6 and 0.9, the caps theta = 40 and 90 deg at delta = 0.6,
a 60 deg cap flattened by the flow (x scaled by 0.3) — "the 10 cases" are these five at
rtol = 1e-3 and 1e-4 — and rigid caps to 90 deg (theta = 30, 60, 90 at delta = 0.3 and
0.9). Every mesh is :func:`skfsi.mesh.graded_mesh` (the rim's rosette of rings down to
``GradedSpec.tip``).

References. Taylor-Hood P3-P2 at sizes 1.0 and 0.71 with the rosette to 1e-10, each
corrected by its own dual-weighted residual estimate (the enriched adjoint solved to
1e-6: the P4-P3 drag of that mesh) and by the chords' geometric error (Hadamard's
formula): the finer is the reference, the difference of the two its error bar
(``ref_uncertainty``, 1e-9 to 1e-8 of Gamma).

1. Sequences (``flow_convergence.csv``): P2 at sizes 2 ... 0.71 and P3 at 3 ... 1.06 (sqrt 2
   steps): dofs, Gamma, its error, the estimate (``DragError.bound``: SAFETY x the
   DWR estimate) and the effectivity index (estimate / |error|), the corrected Gamma's
   error, seconds (mesh, solve, estimate).
2. The tolerance (``flow_effectivity.csv``, the table): :func:`skfsi.flow.drag_to_tolerance`
   at rtol = 1e-3 and 1e-4 on every case (and 1e-5 on the delta = 0.6 disk): the true error
   of the reported (adjoint-corrected) Gamma, its estimate, the effectivity index (every row
   must lie in [1, 3]: ``in_range``), the same for the uncorrected Gamma of that mesh, dofs,
   meshes and seconds; and, as an independent check of the uncorrected one, the two-mesh
   estimate of the previous versions (the same mesh spec at the chosen size and sqrt 2
   coarser, ``|G_f - G_c| / (sqrt 2^p - 1)`` with ``p = 2k``, the drag's rate in the size
   factor): its effectivity.

Writes ``flow_convergence.csv``, ``flow_effectivity.csv`` and ``flow_convergence.png`` to
``--out``. ``--table``: only Gamma(delta) of the disk for ``skfsi.theory.GAMMA_FE``, by the
references' method (``gamma_fe_graded.csv``).
"""

import logging
import math
import time

import numpy as np
from _common import parser, pyplot, write_csv

from skfsi.flow import drag_to_tolerance, obstacle_curve, solve_stokes
from skfsi.flow.accuracy import DEGREE
from skfsi.flow.estimate import drag_error
from skfsi.geometry import cap, polyline
from skfsi.mesh import GradedSpec, graded_mesh

logging.getLogger("skfem").setLevel(logging.ERROR)


def flattened_cap(theta_deg=60.0, delta=0.6, squash=0.3):
    c = cap(delta / math.sin(math.radians(theta_deg)), math.radians(theta_deg))
    return polyline(c.points * np.array([squash, 1.0]))


def cases(quick: bool = False) -> dict:
    """The five cases, then the rigid caps to 90 deg (quick: two cases)."""
    five = {
        "disk delta=0.6": obstacle_curve(0.6),
        "cap 40 deg delta=0.6": obstacle_curve(0.6, math.radians(40)),
        "cap 90 deg delta=0.6": obstacle_curve(0.6, math.radians(90)),
        "disk delta=0.9": obstacle_curve(0.9),
        "cap 60 deg flattened x0.3": flattened_cap(),
    }
    caps = {
        f"cap {t} deg delta={d}": obstacle_curve(d, math.radians(t))
        for d in (0.3, 0.9)
        for t in (30, 60, 90)
    }
    if quick:
        return {k: five[k] for k in ("disk delta=0.6", "cap 90 deg delta=0.6")}
    return five | caps


def scale_of(curve) -> float:
    return 16.0 * float(curve.points[:, 1].max())


def corrected(curve, size: float, degree: int = 3, tip: float = 1e-10, rtol: float = 1e-6):
    """Gamma on one mesh corrected by its estimate (the next degree's, on the curve)."""
    sol = solve_stokes(graded_mesh(curve, GradedSpec(size=size, tip=tip)), degree=degree)
    err = drag_error(sol, rtol=rtol, maxiter=300)
    return (sol.drag + err.total) / scale_of(curve), sol.dofs


def reference(curve, quick: bool) -> tuple[float, float]:
    """The reference Gamma and its error bar (two corrected P3 meshes; ``quick``: sizes
    2 and 1.41, whose corrected Gammas agree to ~1e-5 against the full run's ~1e-8)."""
    sizes = (2.0, 1.41) if quick else (1.0, 0.71)
    (g1, _), (g2, _) = (corrected(curve, f) for f in sizes)
    return g2, abs(g2 - g1)


def solve_once(curve, size: float, degree: int) -> dict:
    t0 = time.perf_counter()
    tube = graded_mesh(curve, GradedSpec(size=size, tip=1e-9))
    t1 = time.perf_counter()
    sol = solve_stokes(tube, degree=degree)
    t2 = time.perf_counter()
    err = drag_error(sol)
    t3 = time.perf_counter()
    return dict(
        gamma=sol.gamma,
        corrected=(sol.drag + err.total) / scale_of(curve),
        estimate=err.bound / abs(sol.drag),
        geometric=err.eta_geometry / abs(sol.drag),
        iterations=err.iterations,
        dofs=sol.dofs,
        triangles=tube.mesh.t.shape[1],
        min_angle_deg=tube.quality()["min_angle_deg"],
        seconds_mesh=t1 - t0,
        seconds_solve=t2 - t1,
        seconds_estimate=t3 - t2,
    )


def sequences(all_cases: dict, refs: dict, quick: bool) -> list[dict]:
    rows = []
    sizes = {
        2: [2.0, 1.41, 1.0] if quick else [2.0, 1.41, 1.0, 0.71],
        3: [3.0, 2.12, 1.5] if quick else [3.0, 2.12, 1.5, 1.06],
    }
    for name, curve in all_cases.items():
        g_ref, bar = refs[name]
        for k, fs in sizes.items():
            for f in fs:
                r = solve_once(curve, f, k)
                err = r["gamma"] / g_ref - 1.0
                rows.append(
                    dict(
                        case=name,
                        degree=k,
                        size=f,
                        **r,
                        gamma_ref=g_ref,
                        ref_uncertainty=bar,
                        error=err,
                        effectivity=r["estimate"] / max(abs(err), 1e-300),
                        corrected_error=r["corrected"] / g_ref - 1.0,
                    )
                )
                print(
                    f"{name:26s} P{k} f={f:<5} dofs {r['dofs']:6d} error {err:+.2e} estimate "
                    f"{r['estimate']:.2e} ({rows[-1]['effectivity']:.2f}x) corrected "
                    f"{rows[-1]['corrected_error']:+.1e} min angle {r['min_angle_deg']:.1f} "
                    f"({r['seconds_mesh'] + r['seconds_solve'] + r['seconds_estimate']:.2f} s)",
                    flush=True,
                )
    return rows


def two_mesh(curve, size: float, degree: int) -> float:
    """The two-mesh estimate of the previous versions at the chosen size (independent)."""
    g = [
        solve_stokes(graded_mesh(curve, GradedSpec(size=f)), degree=degree).gamma
        for f in (size * math.sqrt(2.0), size)
    ]
    return abs(g[1] - g[0]) / (math.sqrt(2.0) ** (2 * degree) - 1.0) / abs(g[1])


def tolerance_table(all_cases: dict, refs: dict, quick: bool) -> list[dict]:
    rows = []
    for rtol in (1e-3,) if quick else (1e-3, 1e-4, 1e-5):
        for name, curve in all_cases.items():
            if rtol == 1e-5 and name != "disk delta=0.6":
                continue
            g_ref, bar = refs[name]
            res = drag_to_tolerance(curve=curve, rtol=rtol)
            true = abs(res.gamma / g_ref - 1.0)
            eff = res.gamma_error_estimate / max(true, 1e-300)
            true_u = abs(res.gamma_uncorrected / g_ref - 1.0)
            eff_u = res.gamma_uncorrected_error_estimate / max(true_u, 1e-300)
            check = two_mesh(curve, res.size, DEGREE)
            rows.append(
                dict(
                    rtol=rtol,
                    case=name,
                    degree=DEGREE,
                    gamma=res.gamma,
                    gamma_ref=g_ref,
                    ref_uncertainty=bar,
                    true_error=true,
                    estimate=res.gamma_error_estimate,
                    effectivity=eff,
                    in_range=bool(1.0 <= eff <= 3.0),
                    meets_rtol=bool(true <= rtol),
                    gamma_uncorrected=res.gamma_uncorrected,
                    uncorrected_error=true_u,
                    uncorrected_estimate=res.gamma_uncorrected_error_estimate,
                    uncorrected_effectivity=eff_u,
                    two_mesh_estimate=check,
                    two_mesh_effectivity=check / max(true_u, 1e-300),
                    dofs=res.dofs,
                    meshes=len(res.history),
                    seconds=res.seconds,
                )
            )
            print(
                f"rtol {rtol:.0e} {name:26s}: corrected error {true:.2e}, estimate "
                f"{res.gamma_error_estimate:.2e} ({eff:.2f}x, {'OK' if 1 <= eff <= 3 else 'OUT'}), "
                f"uncorrected {true_u:.1e} ({eff_u:.2f}x), two-mesh {check:.1e} "
                f"({check / max(true_u, 1e-300):.1f}x), {res.dofs} dofs, {len(res.history)} "
                f"meshes, {res.seconds:.2f} s",
                flush=True,
            )
    return rows


def plot(seq: list[dict], table: list[dict], path) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.8))
    names = sorted({r["case"] for r in seq})
    for name in names:
        for k, style in ((2, "o-"), (3, "s--")):
            rr = [r for r in seq if r["case"] == name and r["degree"] == k]
            if rr:
                ax[0].loglog(
                    [r["dofs"] for r in rr],
                    [abs(r["error"]) for r in rr],
                    style,
                    ms=4,
                    label=f"{name} P{k}",
                )
    ax[0].set(
        xlabel="dofs",
        ylabel="|Gamma error| (relative)",
        title="convergence (P2 circles, P3 squares)",
    )
    ax[0].legend(fontsize=6)
    for k, mk in ((2, "o"), (3, "s")):
        rr = [r for r in seq if r["degree"] == k]
        ax[1].loglog(
            [abs(r["error"]) for r in rr], [r["estimate"] for r in rr], mk, ms=4, label=f"P{k}"
        )
    lim = np.array([1e-9, 1e-2])
    ax[1].loglog(lim, lim, "k-", lw=0.8)
    ax[1].fill_between(lim, lim, 3 * lim, color="g", alpha=0.15, label="effectivity in [1, 3]")
    ax[1].set(xlabel="true error", ylabel="estimate", title="the estimate on every mesh")
    ax[1].legend(fontsize=7)
    for rtol, mk in ((1e-3, "o"), (1e-4, "s"), (1e-5, "^")):
        rr = [r for r in table if r["rtol"] == rtol]
        if rr:
            ax[2].semilogy(
                [r["effectivity"] for r in rr],
                [r["true_error"] for r in rr],
                mk,
                label=f"rtol {rtol:.0e}",
            )
            ax[2].semilogy(
                [r["two_mesh_effectivity"] for r in rr],
                [r["uncorrected_error"] for r in rr],
                mk,
                mfc="none",
                color="gray",
            )
    ax[2].axvspan(1, 3, color="g", alpha=0.15)
    ax[2].set_xscale("log")
    ax[2].set(
        xlabel="effectivity (filled: DWR; open: two-mesh)",
        ylabel="true error",
        title="drag_to_tolerance",
    )
    ax[2].legend(fontsize=7)
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def gamma_table(out) -> None:
    """Gamma(delta) of the disk for the table theory.GAMMA_FE: the references' method."""
    rows = []
    for d in (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95):
        g, bar = reference(obstacle_curve(d), False)
        bar = max(bar, 1e-12 * g)
        print(f"delta {d}: Gamma {g:.9f} +- {bar / g:.0e}", flush=True)
        rows.append(dict(delta=d, gamma=g, rel_error_bar=bar / g))
    write_csv(out / "gamma_fe_graded.csv", rows)


def main() -> None:
    p = parser(__doc__)
    p.add_argument("--table", action="store_true", help="only re-establish the Gamma(delta) table")
    args = p.parse_args()
    if args.table:
        gamma_table(args.out)
        return
    all_cases = cases(args.quick)
    refs = {}
    for name, curve in all_cases.items():
        t0 = time.perf_counter()
        refs[name] = reference(curve, args.quick)
        print(
            f"reference {name:26s}: Gamma {refs[name][0]:.10f} +- {refs[name][1]:.1e} "
            f"({time.perf_counter() - t0:.1f} s)",
            flush=True,
        )
    seq = sequences(all_cases, refs, args.quick)
    write_csv(args.out / "flow_convergence.csv", seq)
    table = tolerance_table(all_cases, refs, args.quick)
    write_csv(args.out / "flow_effectivity.csv", table)
    plot(seq, table, args.out / "flow_convergence.png")
    out = [r for r in table if not r["in_range"] or not r["meets_rtol"]]
    print(f"effectivity in [1, 3] and error below rtol: {len(table) - len(out)} of {len(table)}")


if __name__ == "__main__":
    main()

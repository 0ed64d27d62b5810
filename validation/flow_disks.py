"""Rigid disks and caps in a tube: the FE against Van Dyke/Wakiya (issue 3, items 3b, 3c, 3f).

* 3b: Gamma_FE(delta) = dp / (16 mu Umax / (pi R_p)) for delta = 0.1 ... 0.9, 0.95, each
  from a sequence of 4 meshes refined isotropically at the rim (``refine_rim``, 4, 6,
  8 and 10 levels): observed convergence factor per level pair, Aitken-Richardson
  estimate and its error bar, against the series Gamma(delta). The translating disk
  (Van Dyke's own problem) separates the two factors of eq. 2.
* 3c: rigid zero-thickness caps (theta = 25, 40, 60, 90 deg), mean axial pressure drop
  (full traction and pressure alone) against dp_W.
* 3f: accuracy against dofs and wall time at delta = 0.6, rim-graded against ungraded
  meshes.

Writes ``flow_disks.csv``, ``flow_caps.csv``, ``flow_cost.csv`` and ``flow_disks.png``.
"""

import logging
import math
import time

import numpy as np
from _common import parser, pyplot, write_csv

from skfsi import theory
from skfsi.flow import drag, obstacle_curve, solve_stokes
from skfsi.mesh import MeshSpec, refine_rim, tube_mesh

logging.getLogger("skfem").setLevel(logging.ERROR)
LEVELS = [4, 6, 8, 10]


def van_dyke(d):
    return sum(c * d**n for n, c in enumerate(theory.VAN_DYKE_D)) / (1 - d) ** 2


def richardson(g):
    """Geometric convergence in the refinement levels: Aitken's extrapolation of the last
    three values, the contraction factor per level step, and the error bar."""
    e1, e2 = g[-2] - g[-3], g[-1] - g[-2]
    if e1 == 0 or e2 / e1 <= 0 or e2 / e1 >= 1:
        return float("nan"), g[-1], abs(e2)
    q = e2 / e1
    extra = g[-1] + e2 * q / (1 - q)
    return q, extra, abs(extra - g[-1])


def main() -> None:
    args = parser(__doc__).parse_args()
    deltas = [0.2, 0.6] if args.quick else [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95]
    levels = [1, 2, 3] if args.quick else LEVELS  # --quick: three coarser rim refinements
    rows = []
    for d in deltas:
        g, k = [], []
        base = tube_mesh(obstacle_curve(d), MeshSpec(h_rim=min(0.01, (1 - d) / 8), growth=1.3))
        for level in levels:
            tube = refine_rim(base, level)
            g.append(solve_stokes(tube).gamma)
            k.append(-solve_stokes(tube, translating=True).drag / (16 * d))
        order, best, err = richardson(g)
        order_k, best_k, err_k = richardson(k)
        series = theory.gamma(d)
        rows.append(
            dict(
                delta=d,
                gamma_levels=";".join(f"{x:.7f}" for x in g),
                order=order,
                gamma_fe=best,
                gamma_fe_error=err,
                gamma_series=series,
                series_rel_error=series / best - 1,
                translating_fe=best_k,
                translating_fe_error=err_k,
                van_dyke=van_dyke(d),
                van_dyke_rel_error=van_dyke(d) / best_k - 1,
                poiseuille_over_translating=best / best_k,
                faxen=1 - 2 * d * d / 3,
            )
        )
        print(
            f"delta={d:<5} Gamma_FE={best:.5f} +- {err:.1e} (order {order:.2f})  series "
            f"{series:.5f} ({100 * (series / best - 1):+.2f} %)  | translating {best_k:.5f} "
            f"vs Van Dyke {van_dyke(d):.5f} ({100 * (van_dyke(d) / best_k - 1):+.2f} %)  "
            f"ratio {best / best_k:.4f} vs Faxen {1 - 2 * d * d / 3:.4f}"
        )
    write_csv(args.out / "flow_disks.csv", rows)

    caps = []
    thetas = [40] if args.quick else [25, 40, 60, 90]
    for th in thetas:
        for d in [0.6] if args.quick else [0.3, 0.6, 0.8]:
            sol = drag(d, math.radians(th))
            dpw = 16 * theory.gamma(d) / (math.pi * d)  # dp_W / (mu Umax / Rc)
            area = math.pi * d * d
            caps.append(
                dict(
                    theta_deg=th,
                    delta=d,
                    dp_full=sol.drag / area,
                    dp_pressure=sol.drag_pressure / area,
                    dp_w=dpw,
                    full_over_dp_w=sol.drag / area / dpw,
                    pressure_over_dp_w=sol.drag_pressure / area / dpw,
                )
            )
            print(
                f"cap theta={th} delta={d}: dp/dp_W = {caps[-1]['full_over_dp_w']:.4f} "
                f"(pressure only {caps[-1]['pressure_over_dp_w']:.4f})"
            )
    write_csv(args.out / "flow_caps.csv", caps)

    # accuracy against cost at delta = 0.6
    ref = next(r["gamma_fe"] for r in rows if r["delta"] == 0.6)
    cost = []
    graded = [MeshSpec(h_rim=h) for h in (0.004, 0.002, 0.001, 0.0005, 0.00025)]
    ungraded = [MeshSpec(h_rim=h, h_max=h, growth=1.01) for h in (0.08, 0.04, 0.02)]
    if args.quick:
        graded, ungraded = graded[2:4], ungraded[:1]

    def rim_refined(level):
        base = tube_mesh(obstacle_curve(0.6), MeshSpec(h_rim=0.01, growth=1.3))
        return solve_stokes(refine_rim(base, level))

    runs = [("graded", spec, lambda s=spec: drag(0.6, spec=s)) for spec in graded]
    runs += [("ungraded", spec, lambda s=spec: drag(0.6, spec=s)) for spec in ungraded]
    runs += [
        ("rim-refined", MeshSpec(h_rim=0.01 * 0.5**lv), lambda lv=lv: rim_refined(lv))
        for lv in ((2, 3) if args.quick else (2, 4, 6, 8))
    ]
    for kind, spec, run in runs:
        if True:
            ts = []
            for _ in range(1 if args.quick else 3):  # --quick: one run, not a median
                t0 = time.perf_counter()
                sol = run()
                ts.append(time.perf_counter() - t0)
            cost.append(
                dict(
                    mesh=kind,
                    h_rim=spec.h_rim,
                    dofs=sol.dofs,
                    seconds=np.median(ts),
                    gamma=sol.gamma,
                    rel_error=abs(sol.gamma / ref - 1),
                    rel_error_traction=abs(sol.drag_traction / (16 * 0.6) / ref - 1),
                )
            )
            print(
                f"{kind} h_rim={spec.h_rim}: {sol.dofs} dofs, {np.median(ts):.3f} s, "
                f"error {cost[-1]['rel_error']:.2e} (traction {cost[-1]['rel_error_traction']:.2e})"
            )
    write_csv(args.out / "flow_cost.csv", cost)

    plt = pyplot()
    fig, axs = plt.subplots(1, 3, figsize=(15, 4.2), constrained_layout=True)
    ax = axs[0]
    dd = np.linspace(0.0, 0.95, 200)
    ax.semilogy(dd, theory.gamma(dd), "r-", label="series Γ(δ), eq. 2")
    ax.errorbar(
        [r["delta"] for r in rows],
        [r["gamma_fe"] for r in rows],
        yerr=[r["gamma_fe_error"] for r in rows],
        fmt="ks",
        ms=4,
        label="FE, Richardson",
    )
    ax.semilogy(dd, [van_dyke(x) * (1 - 2 * x * x / 3) for x in dd], "r:", lw=0.8)
    ax.set_xlabel(r"$\delta = R_p/R_c$")
    ax.set_ylabel(r"$\Gamma = \Delta p / (16\mu U_{max}/\pi R_p)$")
    ax.set_title("disk in Poiseuille flow (cf. SI Fig. S2a)", fontsize=10)
    ax.legend(fontsize=8)
    ax = axs[1]
    ax.plot(
        [r["delta"] for r in rows],
        [100 * r["series_rel_error"] for r in rows],
        "ko-",
        label="eq. 2 vs FE (Poiseuille)",
    )
    ax.plot(
        [r["delta"] for r in rows],
        [100 * r["van_dyke_rel_error"] for r in rows],
        "bs--",
        label="Van Dyke series vs FE (translating disk)",
    )
    ax.axhline(0, color="0.5", lw=0.5)
    ax.set_xlabel(r"$\delta$")
    ax.set_ylabel("relative error of the series (%)")
    ax.legend(fontsize=8)
    ax.set_title("where the closed form fails", fontsize=10)
    ax = axs[2]
    for kind, mk in (("graded", "o-"), ("ungraded", "s--"), ("rim-refined", "^-.")):
        c = [x for x in cost if x["mesh"] == kind]
        ax.loglog([x["seconds"] for x in c], [x["rel_error"] for x in c], mk, label=kind)
    ax.axhline(1e-3, color="k", ls=":", lw=0.8)
    ax.axvline(0.25, color="k", ls=":", lw=0.8)
    ax.set_xlabel("wall time: mesh + assembly + solve (s)")
    ax.set_ylabel(r"relative error of $\Gamma$, δ = 0.6")
    ax.legend(fontsize=8)
    ax.set_title("accuracy against cost", fontsize=10)
    fig.savefig(args.out / "flow_disks.png", dpi=130)
    print(f"wrote {args.out / 'flow_disks.png'}")


if __name__ == "__main__":
    main()

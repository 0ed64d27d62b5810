"""Harmonic bifurcation of clamped shallow caps under uniform pressure (issue 16, item 3).

Clamped spherical caps, R/h = 100, nu = 1/3, under a follower pressure on the convex
side, rise parameter ``lambda = 2 [3 (1 - nu^2)]^(1/4) sqrt(H/h)`` with the rise ``H =
R (1 - cos theta)`` (for a shallow cap ``[12 (1 - nu^2)]^(1/4) theta / sqrt(h/R)``).
Literature: the non-axisymmetric bifurcation pressure ``p_cr / p_cl`` (``p_cl = 2 E
(h/R)^2 / sqrt(3 (1 - nu^2))``) and its wave number of Huang (1964, "Unsymmetrical
buckling of thin shallow spherical shells", J. Appl. Mech. 31: 447-457; shallow-shell
theory) and of Teng & Rotter (1989b, "Non-symmetric bifurcation of geometrically
nonlinear elastic-plastic axisymmetric shells under combined loads including torsion",
Comput. Struct. 32(2): 453-475, Table 3; non-shallow FE), both as tabulated in the
AQUINAS example GNA06 (Filippidis & Sadowski, github.com/AchilleasF/AQUINAS-FE,
``src/Examples/input_Example_GNA06.csv``, which sets R/h = 100 and nu = 1/3 to reproduce
Teng & Rotter's Table 3). The axisymmetric snap of the same caps (nu = 0.3) is
benchmarked in ``shell_benchmarks.py``.

Also: the transition ``lambda_t`` below which no wave number crosses before the
axisymmetric snap (bisection in lambda; the issue quotes "about 5.5" after Huang 1964
and Hutchinson 1967, which we could not check against the sources), the mesh convergence
of the bifurcation pressure, and where the scan over n stopped.

Writes ``harmonic_clamped.csv`` and ``harmonic_clamped.png``.
"""

from __future__ import annotations

import math

from _common import parser, pyplot, write_csv

from skfsi.shell import CapModel, snap
from skfsi.shell import harmonic as hm

NU, H_OVER_R = 1.0 / 3.0, 0.01
#: lambda: (Huang 1964 p_cr/p_cl, n), (Teng & Rotter 1989b Table 3 p_cr/p_cl, n)
LITERATURE = {
    6: ((0.775, 2), (0.777, 2)),
    7: ((0.760, 3), (0.763, 3)),
    8: ((0.766, 4), (0.769, 4)),
    9: ((0.777, 4), (0.778, 4)),
    10: ((0.776, 5), (0.778, 5)),
    12: ((0.780, 7), (0.782, 7)),
    14: ((0.782, 9), (0.787, 9)),
    16: ((0.790, 11), (0.792, 11)),
}


def cap(lam: float, refine: float = 1.0) -> CapModel:
    H = lam**2 / (4.0 * math.sqrt(3.0 * (1.0 - NU**2))) * H_OVER_R
    theta = math.acos(1.0 - H)
    n = math.ceil(refine * max(40, 5.0 * theta / math.sqrt(H_OVER_R)))
    return CapModel(theta=theta, h_over_R=H_OVER_R, nu=NU, elements=n, rim="clamped")


def check(lam: float, refine: float = 1.0, refine_all: bool = True):
    m = cap(lam, refine)
    res = snap(m)
    return m, res, hm.shell_harmonics(res, 4, refine_all=refine_all)


def transition(lo: float = 5.0, hi: float = 6.0, tol: float = 2e-3) -> float:
    """The lambda where the first crossing reaches the axisymmetric snap (bisection)."""
    assert check(lo, refine_all=False)[2].axisymmetric_holds
    assert not check(hi, refine_all=False)[2].axisymmetric_holds
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if check(mid, refine_all=False)[2].axisymmetric_holds:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    lams = (6, 8) if args.quick else tuple(LITERATURE)
    rows = []
    ours = {}
    for lam in lams:
        m, res, c = check(lam)
        (ph, nh), (pt, nt) = LITERATURE[lam]
        crossings = {md.n: md.crossing.lam for md in c.modes if md.crossing is not None}
        first = c.first
        p, n = first.crossing.lam, first.n
        ours[lam] = (p, n, res.lam_s)
        # the same wave number as Teng & Rotter's, and the gap to the next lowest
        p_nt = crossings.get(nt, float("nan"))
        second = sorted(crossings.values())[1] if len(crossings) > 1 else float("nan")
        rows.append(
            dict(
                lam=lam,
                theta_deg=math.degrees(m.theta),
                elements=m.elements,
                p_snap_axisymmetric=res.lam_s,
                p_cr=p,
                n_cr=n,
                p_cr_at_teng_rotter_n=p_nt,
                second_lowest=second,
                huang_p=ph,
                huang_n=nh,
                teng_rotter_p=pt,
                teng_rotter_n=nt,
                rel_diff_teng_rotter=p / pt - 1,
                modes_scanned=c.n_scanned,
                scan_stopped=c.scan_stopped,
            )
        )
        print(
            f"lambda = {lam}: p_cr/p_cl = {p:.4f} (n = {n}; n = {nt}: {p_nt:.4f}), axisymmetric "
            f"snap {res.lam_s:.4f}; Teng & Rotter {pt} (n = {nt}), Huang {ph} (n = {nh}): "
            f"{100 * (p / pt - 1):+.2f} %; scan stopped at {c.scan_stopped}"
        )
    # mesh convergence
    for lam in (8,) if args.quick else (8, 16):
        base = ours[lam][0]
        for refine in (2.0,) if args.quick else (2.0, 4.0):
            m, _, c = check(lam, refine, refine_all=False)
            p = c.first.crossing.lam
            rows.append(
                dict(
                    lam=lam,
                    theta_deg=math.degrees(m.theta),
                    elements=m.elements,
                    p_cr=p,
                    n_cr=c.first.n,
                    rel_diff_teng_rotter=p / base - 1,
                    scan_stopped=f"mesh convergence: change against {ours[lam][0]:.6f}",
                )
            )
            print(f"lambda = {lam}, {m.elements} elements: p_cr = {p:.6f} ({p / base - 1:+.2e})")
    lam_t = transition(tol=0.05 if args.quick else 2e-3)
    rows.append(dict(lam=lam_t, scan_stopped="transition: no crossing before the snap below"))
    print(f"transition: lambda_t = {lam_t:.3f} (the issue: about 5.5 after Huang 1964)")
    write_csv(args.out / "harmonic_clamped.csv", rows)

    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    L = sorted(ours)
    a1.plot(L, [ours[k][0] for k in L], "ko-", label="skfsi: first bifurcation")
    a1.plot(L, [ours[k][2] for k in L], "k^--", mfc="none", label="skfsi: axisymmetric snap")
    for j, (name, mk) in enumerate((("Huang 1964", "s"), ("Teng & Rotter 1989b", "d"))):
        a1.plot(
            list(LITERATURE), [v[j][0] for v in LITERATURE.values()], mk, mfc="none", label=name
        )
        a2.plot(
            list(LITERATURE), [v[j][1] for v in LITERATURE.values()], mk, mfc="none", label=name
        )
    a1.axvline(lam_t, color="C1", lw=0.8, label=f"transition λ = {lam_t:.2f}")
    a2.plot(L, [ours[k][1] for k in L], "ko-", label="skfsi")
    a1.set_xlabel("λ")
    a1.set_ylabel(r"$p_{cr}/p_{cl}$")
    a1.legend(fontsize=7)
    a1.set_title("clamped caps, R/h = 100, ν = 1/3", fontsize=10)
    a2.set_xlabel("λ")
    a2.set_ylabel("critical wave number n")
    a2.legend(fontsize=7)
    fig.savefig(args.out / "harmonic_clamped.png", dpi=130)
    print(f"wrote {args.out / 'harmonic_clamped.png'}")


if __name__ == "__main__":
    main()

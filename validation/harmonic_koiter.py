"""Koiter's post-buckling coefficient b of harmonic bifurcations (issue 16, item 4).

For the first bifurcation of a path, ``lam / lam_c = 1 + b xi^2`` on the bifurcated
branch (``xi``: the mode's largest normal deflection over h; no quadratic term for a
wave number n >= 1). ``skfsi.shell.harmonic.koiter`` solves the second-order problem
(wave numbers 0 and 2n) on the same elements with exact third and fourth derivatives of
the energy (truncated Taylor series). Checked here against the bifurcated branch itself,
solved without any asymptotics in the wave numbers 0, n, 2n
(``skfsi.shell.harmonic.fourier_branch``): ``(lam / lam_c - 1) / xi^2 = b + c xi^2``,
extrapolated to xi = 0 from xi = 0.05 and 0.1. Also the mesh convergence of b and the
imperfection factor alpha and knockdown for an imperfection of amplitude h/10 in the
mode's shape (Koiter's 2/3-power law).

Cases: clamped caps of ``harmonic_clamped.py`` (R/h = 100, nu = 1/3, pressure on the
convex side: a conservative load), and free-rim caps held at the pole under pressure on
the concave side (the paper's set-up, where the follower load on the free rim is not
conservative and the left and right null vectors differ).

Literature: Hutchinson (1967, J. Appl. Mech. 34: 49-55) treats the complete sphere,
where the critical modes of all wave numbers coincide and the axisymmetric one gives a
quadratic (asymmetric) term; a single-mode b of a harmonic bifurcation is not among his
results, and we found no published table of b for clamped caps to compare with (Fitch &
Budiansky 1970, AIAA J. 8: 686-693, computed such coefficients, but their numbers were
not available to us). So b is validated against the branch, not against literature.

Writes ``harmonic_koiter.csv``.
"""

from __future__ import annotations

import math

from _common import parser, write_csv

from skfsi import Shell
from skfsi.shell import CapModel, shell_snap, snap
from skfsi.shell import harmonic as hm


def clamped(lam: float, elements: int) -> CapModel:
    nu, hr = 1 / 3, 0.01
    theta = math.acos(1 - lam**2 / (4 * math.sqrt(3 * (1 - nu**2))) * hr)
    return CapModel(theta=theta, h_over_R=hr, nu=nu, elements=elements, rim="clamped")


def first_crossing(model: CapModel):
    c = hm.shell_harmonics(snap(model), 4)
    if c.first is None:
        raise RuntimeError(f"{model}: no bifurcation before the snap")
    return c


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    cases = [("clamped, lambda = 8", lambda N: clamped(8.0, N), (16,) if args.quick else (20, 40))]
    if not args.quick:
        cases += [
            ("clamped, lambda = 6", lambda N: clamped(6.0, N), (40, 80)),
            ("clamped, lambda = 12", lambda N: clamped(12.0, N), (40, 80)),
        ]
        for th, rh, sc in ((60.0, 50.0, 0.0), (60.0, 50.0, 2.0), (45.0, 200.0, 0.0)):
            sh = Shell.from_lab(15.0, 15.0 / rh, th, 1.1, 0.5, sc)
            name = f"free rim, theta = {th:g} deg, R/h = {rh:g}, s_c = {sc:g} deg"
            base = shell_snap(sh, bistability=False).snapping.model.elements

            def make(N, sh=sh):
                return CapModel.from_shell(sh, N)

            cases.append((name, make, (base, 2 * base)))
    rows = []
    for name, make, Ns in cases:
        ks = []
        for N in Ns:
            m = make(N)
            c = first_crossing(m)
            p, n = c.first.crossing, c.first.n
            k = hm.koiter(p, n)
            k2 = hm.koiter(p, n, nphi=2 * (4 * n + 4))  # the varphi rule is exact already
            ks.append(k)
            row = dict(
                case=name,
                elements=N,
                n=n,
                lam_c_over_fold=c.lam_ratio,
                b=k.b,
                b_nphi_doubled=k2.b,
                quadratic=k.quadratic,
                alpha=k.alpha,
                knockdown_h_over_10=k.knockdown if k.knockdown is not None else "",
                koiter_seconds=k.seconds,
            )
            if N == Ns[0]:
                xis = (0.05, 0.1)
                branch = hm.fourier_branch(p, k, xis)
                slopes = [(lam / k.lam_c - 1) / xi**2 for xi, lam in branch]
                b_branch = slopes[0] - (slopes[1] - slopes[0]) / 3  # b + c xi^2 at xi = 0
                row.update(
                    branch_slope_005=slopes[0],
                    branch_slope_01=slopes[1],
                    b_branch=b_branch,
                    rel_diff_branch=k.b / b_branch - 1,
                )
                print(
                    f"{name}, N = {N}, n = {n}: b = {k.b:.5f}, branch {b_branch:.5f} "
                    f"({100 * (k.b / b_branch - 1):+.3f} %), alpha = {k.alpha:.4f}, "
                    f"knockdown(h/10) = {k.knockdown}, quadratic {k.quadratic:.1e}"
                )
            else:
                print(
                    f"{name}, N = {N}: b = {k.b:.5f} ({ks[-1].b / ks[0].b - 1:+.2e} vs N = {Ns[0]})"
                )
            rows.append(row)
    write_csv(args.out / "harmonic_koiter.csv", rows)


if __name__ == "__main__":
    main()

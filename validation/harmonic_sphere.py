"""Harmonic bifurcation of the complete sphere under external pressure (issue 16, item 3).

A hemisphere with symmetry conditions at its equator (``U_x = U_r' = V' = 0``: the modes
symmetric about it) and a regular apex, under a uniform follower pressure on its convex
side. Its axisymmetric state is a uniform contraction; at the classical pressure every
wave number ``n <= l`` of the critical degree ``l`` becomes singular at once (the sphere's
eigenfunctions ``P_l^n(cos s) cos n phi`` share one eigenvalue).

Literature (Zoelly 1915; restated by Hutchinson 2016, "Buckling of spherical shells
revisited", Proc. R. Soc. A 472: 20160577):

* classical pressure ``p_cl = 2 E (h/R)^2 / sqrt(3 (1 - nu^2))``, i.e. ``lam = p / dp_b = 1``;
* its degree ``l_cr (l_cr + 1) = sqrt(12 (1 - nu^2)) R / h``.

Both are the thin-shell limit: a discrete degree and the O(h/R) terms of the shell
theory move ``lam_cr`` off 1 by O(h/R). The comparison below also gives, for the degree
``l`` skfsi's mode has, the shallow-shell (Donnell) eigenvalue ``lam_l = (x / x_c + x_c /
x) / 2``, ``x = l (l + 1)``, ``x_c = sqrt(12 (1 - nu^2)) R / h`` (derived from the same
classical equations; a guide, not a literature table). ``n = 1`` is left out: the
complete sphere's rigid lateral translation is a zero mode of that wave number.

Writes ``harmonic_sphere.csv`` and ``harmonic_sphere.png``.
"""

from __future__ import annotations

import math

import numpy as np
from _common import parser, pyplot, write_csv

from skfsi.shell import PRESSURE, CapModel, banded
from skfsi.shell import harmonic as hm
from skfsi.shell.element import FOLLOWER, assemble

NU = 0.3
NO = np.zeros((0, 0))


def hemisphere(R_over_h: float, per_length: float) -> CapModel:
    h_over_R = 1.0 / R_over_h
    n = math.ceil(per_length * (math.pi / 2) / math.sqrt(h_over_R))
    # rim="clamped" gives the pressure on the convex side; the boundary conditions are
    # this script's own (apex free, equator symmetric)
    return CapModel(math.pi / 2, h_over_R, NU, elements=n, rim="clamped", grading=0.0)


def contracted_state(m: CapModel, lam: float, q0: np.ndarray) -> np.ndarray:
    """The axisymmetric equilibrium at ``lam`` (Newton; apex: u_x' = u_r = 0; equator:
    u_x = u_r' = 0, the symmetric half of a sphere)."""
    beta = m.h_over_R**2 / 3
    cp = m.scale_of(PRESSURE)
    last = 4 * m.elements
    fixed = [1, 2, last, last + 3]
    q = q0.copy()
    best, best_q = np.inf, q
    for _ in range(30):
        _, fi, g, Ki, Kg = assemble(m.s, q, m.nu, beta, FOLLOWER, True, NO, NO)
        r = fi - lam * cp * g
        K = Ki - lam * cp * Kg
        r[fixed] = 0.0
        # near lam_cr the n = 0 tangent is nearly singular: converged once the residual is
        # at round-off of the internal forces (the correction then only carries noise)
        res = np.abs(r).max() / np.abs(fi).max()
        if res < best:
            best, best_q = res, q
        if res < 1e-13:
            return q
        for i in fixed:
            K = banded.pin(K, i, copy=False)
        dq = banded.solve(K, -r)
        q = q + dq
        if np.max(np.abs(dq)) < 1e-12:
            return q
    if best < 1e-10:
        return best_q
    raise RuntimeError(f"no contracted state at lam = {lam} (residual {best:.1e})")


def mu(m: CapModel, q: np.ndarray, lam: float, n: int) -> float:
    f = hm.forms(m, q, lam, PRESSURE)
    K, M, _ = hm.mode_matrices(f, n, pole="free", edge="symmetric")
    return hm.smallest_eigenvalue(K, M)


def critical(m: CapModel, n: int, lo: float = 0.9, hi: float = 1.1, tol: float = 1e-8):
    """``lam_cr`` of wave number n (regula falsi on mu_n(lam)) and its state."""
    q = np.zeros(m.ndof)
    for lam in np.linspace(0.0, lo, 6)[1:]:
        q = contracted_state(m, lam, q)
    qa, qb = q, contracted_state(m, hi, q)
    fa, fb = mu(m, qa, lo, n), mu(m, qb, hi, n)
    if not fa > 0 > fb:
        raise RuntimeError(f"n = {n}: no crossing in [{lo}, {hi}] ({fa:.3g}, {fb:.3g})")
    side = 0
    for _ in range(80):
        lam = (lo * fb - hi * fa) / (fb - fa)
        ql = contracted_state(m, lam, qa)
        f = mu(m, ql, lam, n)
        if f > 0:
            lo, fa, qa = lam, f, ql
            fb = fb / 2 if side == 1 else fb
            side = 1
        else:
            hi, fb, qb = lam, f, ql
            fa = fa / 2 if side == -1 else fa
            side = -1
        if hi - lo < tol:
            break
    return 0.5 * (lo + hi), ql


def degree(m: CapModel, q: np.ndarray, lam: float) -> int:
    """Degree l of the n = 0 mode: twice the sign changes of its normal deflection on the
    hemisphere (P_l(cos s), l even, has l/2 zeros in (0, pi/2))."""
    f = hm.forms(m, q, lam, PRESSURE)
    K, M, _ = hm.mode_matrices(f, 0, pole="free", edge="symmetric")
    _, x = hm.smallest_eigenvalue(K, M, vector=True)
    s = m.s
    w = -np.cos(s) * x[0::6] - np.sin(s) * x[2::6]  # the outward normal component
    w = w[np.abs(w) > 1e-6 * np.abs(w).max()]
    return 2 * int(np.count_nonzero(np.diff(np.sign(w)) != 0))


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    cases = [(100.0, (5.0,))] if args.quick else [(100.0, (5.0, 7.5, 10.0)), (1000.0, (5.0, 7.5))]
    rows = []
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    for R_over_h, resolutions in cases:
        xc = math.sqrt(12 * (1 - NU**2)) * R_over_h
        l_cl = (-1 + math.sqrt(1 + 4 * xc)) / 2
        nmax = int(l_cl) + 2
        ns = (
            [0, 2, 3, nmax // 2, nmax - 3]
            if args.quick
            else [0, 2, 3, 4, 6] + list(range(8, nmax + 3, max(1, nmax // 8)))
        )
        for per in resolutions:
            m = hemisphere(R_over_h, per)
            lams = []
            for n in sorted(set(ns)):
                lam, q = critical(m, n)
                deg = degree(m, q, lam) if n == 0 else None
                donnell = (
                    None if deg is None else 0.5 * (deg * (deg + 1) / xc + xc / (deg * (deg + 1)))
                )
                rows.append(
                    dict(
                        R_over_h=R_over_h,
                        elements=m.elements,
                        per_bending_length=per,
                        n=n,
                        lam_cr=lam,
                        lam_classical=1.0,
                        rel_diff=lam - 1.0,
                        degree=deg if deg is not None else "",
                        degree_classical=l_cl,
                        lam_donnell_at_degree=donnell if donnell is not None else "",
                    )
                )
                lams.append((n, lam))
                extra = (
                    f", degree {deg} (classical {l_cl:.2f}), Donnell {donnell:.5f}" if deg else ""
                )
                print(f"R/h = {R_over_h:g}, N = {m.elements}, n = {n}: lam_cr = {lam:.6f}{extra}")
            ax.plot(
                *zip(*lams, strict=True), "o-", ms=3, label=f"R/h = {R_over_h:g}, N = {m.elements}"
            )
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="classical (Zoelly)")
    ax.set_xlabel("wave number n")
    ax.set_ylabel(r"$p_{cr} / p_{cl}$")
    ax.set_title("complete sphere, external pressure, ν = 0.3", fontsize=10)
    ax.legend(fontsize=7)
    write_csv(args.out / "harmonic_sphere.csv", rows)
    fig.savefig(args.out / "harmonic_sphere.png", dpi=130)
    print(f"wrote {args.out / 'harmonic_sphere.png'}")


if __name__ == "__main__":
    main()

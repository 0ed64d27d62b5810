"""Mesh convergence of the harmonic tangent: no locking of the C1 circumferential field.

The circumferential displacement ``V`` is a C1 cubic Hermite field like ``U_x`` and
``U_r`` (``V''`` enters the prestress of the moments). Two studies (issue 16, item 1):

* **membrane locking** shows where a mode can bend without stretching: the free-rim cap's
  low wave numbers at zero load are nearly inextensional (their eigenvalue ~ (h/R)^2). A
  locking element overestimates them by an error that grows with R/h even where the mesh
  resolves the bending length sqrt(h R) equally well; here the relative error is plotted
  against the elements per bending length ``N sqrt(h/R) / theta`` for h/R = 1e-2, 1e-3,
  3e-4 (theta = 60 deg with a rod of s_c = 0.03 rad, n = 2, 4, 8; reference 4x finer than
  the finest): without locking the curves of one n collapse (as the axisymmetric
  ``shell_convergence.py`` finds for dp_s);
* **bending and membrane together**: clamped caps at a fixed rise parameter (lambda = 8,
  n = 4 at p_cr) are self-similar in h/R (shallow-shell theory): the bifurcation pressure
  must converge at the same rate in N for every h/R (N fixed per cap, i.e. per bending
  length), and to the same value up to O(theta^2).

Writes ``harmonic_convergence.csv`` and ``harmonic_convergence.png``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from _common import parser, pyplot, write_csv

from skfsi.checks import ConvergenceError, SkfsiWarning
from skfsi.shell import CapModel, snap
from skfsi.shell import harmonic as hm


def zero_load_mu(h_over_R: float, elements: int, n: int) -> float:
    # a rod of s_c = 0.03 rad (the paper's 1 mm carbon rod on a 15 mm shell): a point-held
    # pole keeps its first element at POLE_ELEMENT whatever N (skfsi.shell.model)
    m = CapModel(theta=math.radians(60), h_over_R=h_over_R, s_c=0.03, elements=elements)
    return hm.mode_eigenvalue(hm.forms(m, np.zeros(m.ndof), 0.0), n)


def clamped_p_cr(h_over_R: float, elements: int, lam: float = 8.0, nu: float = 1 / 3) -> float:
    H = lam**2 / (4 * math.sqrt(3 * (1 - nu**2))) * h_over_R
    m = CapModel(theta=math.acos(1 - H), h_over_R=h_over_R, nu=nu, elements=elements, rim="clamped")
    c = hm.shell_harmonics(snap(m), 4)
    assert c.first is not None and c.first.n == 4
    return c.first.crossing.lam


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    # coarse meshes are the point here: their under-resolution warning is expected
    warnings.simplefilter("ignore", SkfsiWarning)
    # h/R = 1e-4 is left out: there the inextensional eigenvalues are 1e-8 of the membrane
    # ones and round-off bounds them at ~1e-4 relative (measured: n = 4 scatters by 1.3e-4
    # between 419 and 1676 elements), and the axisymmetric path of the clamped cap misses
    # its limit point on some meshes (N = 24: "the load rises all the way")
    thin = (1e-2, 1e-3) if args.quick else (1e-2, 1e-3, 3e-4)
    rows = []
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    # --- membrane locking: inextensional modes of the free-rim cap ---------------------
    pers = (1.0, 2.0) if args.quick else (1.0, 2.0, 4.0, 8.0)
    theta = math.radians(60)
    for n, mk in ((2, "o"), (8, "^")) if args.quick else ((2, "o"), (4, "s"), (8, "^")):
        for j, hr in enumerate(thin):
            per_cap = theta / math.sqrt(hr)
            ref = zero_load_mu(hr, math.ceil(4 * pers[-1] * per_cap), n)
            errs = []
            for per in pers:
                N = max(8, math.ceil(per * per_cap))
                mu = zero_load_mu(hr, N, n)
                errs.append(abs(mu / ref - 1))
                rows.append(
                    dict(
                        study="free rim, zero load",
                        n=n,
                        h_over_R=hr,
                        elements=N,
                        per_bending_length=per,
                        value=mu,
                        reference=ref,
                        rel_error=mu / ref - 1,
                    )  # fmt: skip
                )
            a1.loglog(pers, errs, mk + "-", color=f"C{j}", ms=4,
                      label=f"n = {n}, h/R = {hr:g}" if n == 2 or j == 0 else None)  # fmt: skip
            print(
                f"free rim n = {n}, h/R = {hr:g}: mu = {ref:.4g}, errors "
                f"{[f'{e:.1e}' for e in errs]}"
            )
    a1.set_xlabel(r"elements per bending length $N\sqrt{h/R}/\theta$")
    a1.set_ylabel("relative error of the zero-load eigenvalue")
    a1.set_title("free-rim cap θ = 60°, nearly inextensional modes", fontsize=10)
    a1.legend(fontsize=6)
    # --- clamped caps at lambda = 8: self-similar in h/R ---------------------------------
    Nc = (12, 24) if args.quick else (12, 16, 24, 32, 48)
    ref_c = 48 if args.quick else 192
    for j, hr in enumerate(thin):
        ref = clamped_p_cr(hr, ref_c)
        errs, Ns_ok = [], []
        for N in Nc:
            try:
                p = clamped_p_cr(hr, N)
            except ConvergenceError as exc:  # the axisymmetric snap, not the harmonic check
                rows.append(
                    dict(
                        study="clamped lambda = 8, p_cr",
                        n=4,
                        h_over_R=hr,
                        elements=N,
                        value="",
                        reference=ref,
                        rel_error="",
                        note=f"axisymmetric path failed: {exc}",
                    )  # fmt: skip
                )
                print(f"clamped lambda = 8, h/R = {hr:g}, N = {N}: the axisymmetric path failed")
                continue
            errs.append(abs(p / ref - 1))
            Ns_ok.append(N)
            rows.append(
                dict(
                    study="clamped lambda = 8, p_cr",
                    n=4,
                    h_over_R=hr,
                    elements=N,
                    value=p,
                    reference=ref,
                    rel_error=p / ref - 1,
                )  # fmt: skip
            )
        a2.loglog(Ns_ok, np.maximum(errs, 1e-12), "o-", color=f"C{j}", ms=4,
                  label=f"h/R = {hr:g}: p_cr/p_cl = {ref:.5f}")  # fmt: skip
        print(
            f"clamped lambda = 8, h/R = {hr:g}: p_cr = {ref:.6f}, errors "
            f"{[f'{e:.1e}' for e in errs]}"
        )
    a2.set_xlabel("elements N (the same per bending length for every h/R)")
    a2.set_ylabel(r"relative error of $p_{cr}$")
    a2.set_title("clamped caps λ = 8, n = 4", fontsize=10)
    a2.legend(fontsize=7)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    write_csv(
        args.out / "harmonic_convergence.csv", [{k: r.get(k, "") for k in keys} for r in rows]
    )
    fig.savefig(args.out / "harmonic_convergence.png", dpi=130)
    print(f"wrote {args.out / 'harmonic_convergence.png'}")


if __name__ == "__main__":
    main()

"""Inertia: drag of a disk in a tube from steady Navier-Stokes over Stokes (issue 3, item 3e).

D(Re) / D_Stokes for Re = 2 rho Umax Rc / mu in [0.01, 32] and delta in {0.1, 0.4, 0.7,
0.85} (the paper's SI Fig. S2b), with Picard iterations; checks the SI's claim that the
deviation stays below 0.1 % for Re < 2. Outlet 10 Rc downstream for the wake. Writes
``figS2b.csv`` and ``figS2b.png``. ``--quick``: delta 0.4, three Re, a coarser rim.
"""

import logging

from _common import parser, pyplot, write_csv

from skfsi.flow import obstacle_curve, solve_stokes
from skfsi.mesh import MeshSpec, tube_mesh

logging.getLogger("skfem").setLevel(logging.ERROR)


def main() -> None:
    args = parser(__doc__).parse_args()
    deltas = [0.4] if args.quick else [0.1, 0.4, 0.7, 0.85]
    res = [0.1, 2.0, 8.0] if args.quick else [0.01, 0.1, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0]
    h_rim = 0.005 if args.quick else 0.002
    rows = []
    for d in deltas:
        tube = tube_mesh(obstacle_curve(d), MeshSpec(h_rim=h_rim, L_in=6.0, L_out=10.0))
        d0 = solve_stokes(tube).drag
        for Re in res:
            sol = solve_stokes(tube, reynolds=Re)
            rows.append(dict(delta=d, Re=Re, ratio=sol.drag / d0, deviation=sol.drag / d0 - 1))
            print(f"delta={d} Re={Re:<5} D/D_Stokes = {sol.drag / d0:.6f}")
    write_csv(args.out / "figS2b.csv", rows)
    below = [r for r in rows if r["Re"] < 2.0 + 1e-12]
    worst = max(below, key=lambda r: abs(r["deviation"]))
    print(
        f"largest deviation for Re <= 2: {100 * worst['deviation']:+.3f} % "
        f"(delta = {worst['delta']}, Re = {worst['Re']})"
    )
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.2), constrained_layout=True)
    for d in deltas:
        r = [x for x in rows if x["delta"] == d]
        ax.semilogx([x["Re"] for x in r], [x["ratio"] for x in r], "o-", label=f"δ = {d}")
    ax.axvline(2, color="k", ls=":", lw=0.8)
    ax.axhline(1.001, color="0.5", ls="--", lw=0.8, label="+0.1 %")
    ax.set_xlabel(r"Re = $2\rho U_{max} R_c/\mu$")
    ax.set_ylabel(r"$D/D_{Stokes}$")
    ax.set_title("disk in a tube, steady Navier-Stokes (cf. SI Fig. S2b)", fontsize=10)
    ax.legend(fontsize=8)
    fig.savefig(args.out / "figS2b.png", dpi=130)
    print(f"wrote {args.out / 'figS2b.png'}")


if __name__ == "__main__":
    main()

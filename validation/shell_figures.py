"""The paper's Fig. 2 from the 1D shell model (issue 4, items 4c, 4d, 4g).

* Fig. 2b: dp/E against the rim displacement w/R up to the limit point, for
  theta = 30, 45, 60, 90 deg and R/h = 50, 100, 200.
* Fig. 2c: dp_s / (E theta) against h/R for 8 opening angles in [25, 90] deg and 10
  slendernesses in [0.005, 0.05]; inset: the prefactor dp_s / (theta dp_b) against
  theta, with the paper's range [0.09, 0.25] and mean 0.16, and our own fit.
* Fig. 2a (1D half): meridian shapes for R/h = 50, theta = 35, 60, 90 deg at
  increasing w until snapping.

Writes ``fig2b.csv``, ``fig2c.csv``, ``fig2_prefactor.csv`` and ``fig2.png``.
"""

import math
import time

import numpy as np
from _common import machine, parser, pyplot, write_csv

from skfsi.checks import ConvergenceError
from skfsi.shell import CapModel, default_elements, is_bistable, snap
from skfsi.theory import dp_b


def model(theta_deg: float, h_over_R: float) -> CapModel:
    th = math.radians(theta_deg)
    return CapModel(theta=th, h_over_R=h_over_R, elements=default_elements(th, h_over_R))


def main() -> None:
    args = parser(__doc__).parse_args()
    plt = pyplot()
    fig = plt.figure(figsize=(15, 9), constrained_layout=True)
    gs = fig.add_gridspec(2, 3)

    # --- Fig. 2b ------------------------------------------------------------------
    ax = fig.add_subplot(gs[0, 0:2])
    rows_b = []
    thetas_b = (30, 60) if args.quick else (30, 45, 60, 90)
    slender_b = (50,) if args.quick else (50, 100, 200)
    for i, th in enumerate(thetas_b):
        for j, Rh in enumerate(slender_b):
            m = model(th, 1 / Rh)
            res = snap(m)
            to_E = dp_b(1.0, m.h_over_R, 1.0, m.nu)
            pts = [s for s in res.path.states if s.w <= res.w_s] + [res.limit]
            for s in pts:
                rows_b.append(dict(theta_deg=th, R_over_h=Rh, w_over_R=s.w, dp_over_E=s.lam * to_E))
            ax.plot(
                [s.w for s in pts],
                [s.lam * to_E for s in pts],
                color=f"C{i}",
                ls=("-", "--", ":")[j],
                label=f"{th}°, R/h = {Rh}",
            )
            ax.plot(res.w_s, res.lam_s * to_E, "o", color=f"C{i}", ms=4)
    ax.set_yscale("log")
    ax.set_xlabel("w / R")
    ax.set_ylabel(r"$\Delta p / E$")
    ax.set_title("Fig. 2b: equilibrium pressure up to the limit point (dots)", fontsize=10)
    ax.legend(fontsize=7, ncol=4)
    write_csv(args.out / "fig2b.csv", rows_b)

    # --- Fig. 2c ------------------------------------------------------------------
    thetas = np.linspace(25, 90, 3 if args.quick else 8)
    hrs = np.geomspace(0.005, 0.05, 3 if args.quick else 10)
    rows_c = []
    t0 = time.perf_counter()
    for th in thetas:
        for hr in hrs:
            m = model(th, hr)
            try:
                res = snap(m)
            except ConvergenceError as exc:
                print(f"theta={th:.1f} h/R={hr:.4f}: {exc}")
                continue
            rows_c.append(
                dict(
                    theta_deg=th,
                    h_over_R=hr,
                    elements=m.elements,
                    bistability=m.theta / math.sqrt(hr),
                    bistable=is_bistable(m)[0],
                    dp_s_over_E=res.lam_s * dp_b(1.0, hr, 1.0, m.nu),
                    prefactor=res.prefactor,
                    seconds=res.seconds,
                )
            )
    sweep = time.perf_counter() - t0
    n_cases = len(rows_c)
    print(
        f"Fig. 2c sweep: {n_cases} snapping pressures (+ bistability) in {sweep:.2f} s "
        f"({machine()})"
    )
    write_csv(args.out / "fig2c.csv", rows_c)
    ax = fig.add_subplot(gs[0, 2])
    cmap = plt.get_cmap("viridis")
    for th in thetas:
        r = [x for x in rows_c if x["theta_deg"] == th]
        c = cmap((th - 25) / 65)
        ax.loglog(
            [x["h_over_R"] for x in r],
            [x["dp_s_over_E"] / math.radians(th) for x in r],
            "o-",
            color=c,
            ms=3,
            label=f"{th:.0f}°",
        )
    hh = np.geomspace(0.005, 0.05, 10)
    ax.loglog(
        hh, [0.16 * dp_b(1.0, h, 1.0, 0.5) for h in hh], "k--", lw=1, label=r"$0.16\,\Delta p_b/E$"
    )
    ax.set_xlabel("h / R")
    ax.set_ylabel(r"$\Delta p_s / (E\theta)$")
    ax.set_title("Fig. 2c", fontsize=10)
    ax.legend(fontsize=6, ncol=2)

    # prefactor per theta (bistable shells only: those the paper built)
    pref_rows = []
    for th in thetas:
        r = [x for x in rows_c if x["theta_deg"] == th and x["bistable"]]
        if r:
            p = np.array([x["prefactor"] for x in r])
            pref_rows.append(dict(theta_deg=th, n=len(p), mean=p.mean(), min=p.min(), max=p.max()))
    allp = np.array([x["prefactor"] for x in rows_c if x["bistable"]])
    print(
        f"prefactor dp_s/(theta dp_b) over {len(allp)} bistable cases: mean {allp.mean():.4f}, "
        f"median {np.median(allp):.4f}, range [{allp.min():.4f}, {allp.max():.4f}]"
    )
    pref_rows.append(
        dict(theta_deg="all", n=len(allp), mean=allp.mean(), min=allp.min(), max=allp.max())
    )
    write_csv(args.out / "fig2_prefactor.csv", pref_rows)
    ins = ax.inset_axes([0.55, 0.08, 0.42, 0.35])
    for x in rows_c:
        ins.plot(x["theta_deg"], x["prefactor"], ".", color="C0" if x["bistable"] else "0.7", ms=3)
    ins.axhspan(0.09, 0.25, color="C1", alpha=0.15)
    ins.axhline(0.16, color="C1", lw=0.8)
    ins.axhline(allp.mean(), color="k", lw=0.8, ls="--")
    ins.set_xlabel(r"$\theta$ (deg)", fontsize=6)
    ins.set_ylabel(r"$\Delta p_s/(\theta\Delta p_b)$", fontsize=6)
    ins.tick_params(labelsize=6)

    # --- Fig. 2a (1D half) ----------------------------------------------------------
    for k, th in enumerate((35, 60) if args.quick else (35, 60, 90)):
        bx = fig.add_subplot(gs[1, k])
        m = model(th, 1 / 50)
        res = snap(m)
        pre = [s for s in res.path.states if s.w <= res.w_s] + [res.limit]
        picks = np.unique(np.linspace(0, len(pre) - 1, 7).astype(int))
        for j, i in enumerate(picks):
            x, r = m.shape(pre[i].q)
            bx.plot(
                x,
                r,
                color=cmap(j / len(picks)),
                lw=1.5 if i == len(pre) - 1 else 1,
                label=f"w/R = {pre[i].w:.3f}",
            )
        bx.set_aspect("equal")
        bx.set_title(f"Fig. 2a (1D): R/h = 50, θ = {th}°, shapes until snapping", fontsize=9)
        bx.set_xlabel("x / R (flow →)")
        bx.set_ylabel("r / R")
        bx.legend(fontsize=6)
    fig.savefig(args.out / "fig2.png", dpi=120)
    print(f"wrote {args.out / 'fig2.png'}")


if __name__ == "__main__":
    main()

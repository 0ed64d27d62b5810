"""Benchmarks of the 1D shell (issue 4, items 4e, 4f, 4h and the load model).

* 4h, classical: clamped spherical caps under pressure on the convex side, R/h = 100,
  nu = 0.3, against Budiansky (1959), Dumir & Nath (1984), Teng & Rotter (1989a)
  (``tests/data/clamped_cap_snap.csv``). lambda = 2 [3 (1 - nu^2)]^(1/4) sqrt(H/h)
  with the rise H = R (1 - cos theta), so cos(theta) = 1 - (H/h)(h/R).
* 4e, the bistability threshold of theta / sqrt(h/R) by bisection (nu = 0.5 and 0.3,
  two slendernesses); the paper quotes 3.1.
* 4f, the rod: s_c from 0 to theta/20.
* The load model: the follower virtual work against the SI's enclosed-volume
  potential with natural rim conditions.

Writes ``shell_benchmarks.csv`` and ``shell_benchmarks.png``.
"""

import csv
import math
from pathlib import Path

import numpy as np
from _common import parser, pyplot, write_csv

from skfsi.checks import ConvergenceError
from skfsi.shell import CapModel, default_elements, is_bistable, snap

REF = Path(__file__).parents[1] / "tests" / "data" / "clamped_cap_snap.csv"


def bistability_threshold(h_over_R: float, nu: float, iters: int = 18) -> float:
    lo, hi = 2.0, 5.0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        m = CapModel(theta=mid * math.sqrt(h_over_R), h_over_R=h_over_R, nu=nu, elements=48)
        lo, hi = (lo, mid) if is_bistable(m)[0] else (mid, hi)
    return 0.5 * (lo + hi)


def main() -> None:
    args = parser(__doc__).parse_args()
    rows = []
    plt = pyplot()
    fig, axs = plt.subplots(1, 3, figsize=(14, 4), constrained_layout=True)

    # --- clamped caps -----------------------------------------------------------------
    with open(REF) as f:
        ref = list(csv.DictReader(line for line in f if not line.startswith("#")))
    nu, hr = 0.3, 0.01
    lam_tr, ours = [], []
    for r in ref:
        lam = float(r["lambda"])
        theta = math.acos(1 - lam**2 / (4 * math.sqrt(3 * (1 - nu**2))) * hr)
        m = CapModel(theta=theta, h_over_R=hr, nu=nu, elements=40, rim="clamped")
        p = snap(m).lam_s
        tr = float(r["teng_rotter_1989a"])
        rows.append(
            dict(
                case="clamped cap",
                parameter=f"lambda={lam}",
                skfsi=p,
                reference=tr,
                rel_diff=p / tr - 1,
                note=f"theta={math.degrees(theta):.2f}",
            )
        )
        print(
            f"clamped lambda={lam}: p/p_cl = {p:.4f}, Teng & Rotter {tr}, "
            f"Budiansky {r['budiansky_1959']}: {100 * (p / tr - 1):+.2f} %"
        )
        lam_tr.append(lam)
        ours.append(p)
    ax = axs[0]
    for key, mk in (("budiansky_1959", "s"), ("dumir_nath_1984", "^"), ("teng_rotter_1989a", "o")):
        ax.plot(lam_tr, [float(r[key]) for r in ref], mk, mfc="none", label=key.replace("_", " "))
    ax.plot(lam_tr, ours, "k.-", label="skfsi (40 elements)")
    ax.set_xlabel(r"$\lambda = 2[3(1-\nu^2)]^{1/4}\sqrt{H/h}$")
    ax.set_ylabel(r"$p_{cr}/p_{cl}$")
    ax.set_title("clamped caps, R/h = 100, ν = 0.3", fontsize=10)
    ax.legend(fontsize=7)

    # --- bistability --------------------------------------------------------------------
    for nu_b in (0.5, 0.3):
        for hr_b in (0.01,) if args.quick else (0.01, 0.002):
            t = bistability_threshold(hr_b, nu_b, 10 if args.quick else 18)
            rows.append(
                dict(
                    case="bistability threshold",
                    parameter=f"nu={nu_b}, h/R={hr_b}",
                    skfsi=t,
                    reference=3.1,
                    rel_diff=t / 3.1 - 1,
                    note="paper: 3.1",
                )
            )
            print(f"bistability threshold theta/sqrt(h/R), nu={nu_b}, h/R={hr_b}: {t:.4f}")

    # --- the rod ------------------------------------------------------------------------
    ax = axs[1]
    for th in (30, 60, 90):
        theta = math.radians(th)
        hr_r = 0.02
        n = default_elements(theta, hr_r)
        base = snap(CapModel(theta=theta, h_over_R=hr_r, elements=n)).lam_s
        fr = np.linspace(0, 1 / 20, 3 if args.quick else 6)
        ch = []
        for f in fr:
            lam = (
                base
                if f == 0
                else snap(CapModel(theta=theta, h_over_R=hr_r, s_c=f * theta, elements=n)).lam_s
            )
            ch.append(100 * (lam / base - 1))
            rows.append(
                dict(
                    case="rod",
                    parameter=f"theta={th}, s_c/theta={f:.4f}",
                    skfsi=lam,
                    reference=base,
                    rel_diff=lam / base - 1,
                    note="h/R=0.02",
                )
            )
        ax.plot(fr, ch, "o-", label=f"θ = {th}°")
        print(f"rod theta={th}: dp_s change at s_c = theta/20: {ch[-1]:+.2f} %")
    ax.axhspan(-3, 3, color="C1", alpha=0.1, label="paper: up to 3 %")
    ax.set_ylim(-5, 2)
    ax.annotate(
        "θ = 90°, s_c = θ/20: the first maximum is an\nearly wrinkle of the path "
        "(-97 %, off scale);\nthe large snap is unchanged",
        (0.05, -5),
        xytext=(0.004, -4.3),
        fontsize=7,
        arrowprops=dict(arrowstyle="->", lw=0.6),
    )
    ax.set_xlabel(r"$s_c/\theta$")
    ax.set_ylabel(r"change of $\Delta p_s$ (%)")
    ax.set_title("rod-clamped pole region, R/h = 50", fontsize=10)
    ax.legend(fontsize=7)

    # --- load model ---------------------------------------------------------------------
    ax = axs[2]
    for load, style in (("follower", "C0-"), ("volume", "C3--")):
        m = CapModel(theta=math.radians(60), h_over_R=0.02, elements=40, load=load)
        try:
            res = snap(m)
            note = f"dp_s/dp_b = {res.lam_s:.4f}"
            path = res.path
        except ConvergenceError as exc:
            note = "no limit point"
            from skfsi.shell import displacement_control

            path, _ = displacement_control(m, 1.0, 24)
            print(f"{load}: {exc}")
        ax.plot(path.w, path.lam, style, label=f"{load}: {note}")
        rows.append(
            dict(
                case="load model",
                parameter=load,
                skfsi=note,
                reference="",
                rel_diff="",
                note="theta=60, R/h=50",
            )
        )
    ax.set_xlabel("w / R")
    ax.set_ylabel(r"$\Delta p/\Delta p_b$")
    ax.set_title("follower pressure vs the SI's volume potential", fontsize=10)
    ax.legend(fontsize=7)
    write_csv(args.out / "shell_benchmarks.csv", rows)
    fig.savefig(args.out / "shell_benchmarks.png", dpi=130)
    print(f"wrote {args.out / 'shell_benchmarks.png'}")


if __name__ == "__main__":
    main()

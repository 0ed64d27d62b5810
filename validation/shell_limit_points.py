"""Every limit point of the path, whatever the step (issue 7, section 2).

theta = 30 deg, R/h = 20 (not bistable): the path has a shallow wrinkle at half the
rim's travel to full inversion, W = 2 (1 - cos theta), and a large maximum beyond
full inversion, at 1.26 W. Before the step control checked for limit points, ``snap``
stepped over the wrinkle and reported the maximum at 1.26 W (prefactor 0.970).

The reference is displacement control in 480 steps (40x the default) with every sign
change of d lam / d w refined; ``snap`` with 12 and 48 steps must find the same first
maximum. Writes ``shell_limit_points.csv`` (the limit points, each method) and
``shell_limit_points.png`` (the path, with a zoom on the wrinkle).
"""

import math
import time
import warnings

import numpy as np
from _common import parser, pyplot, write_csv

from skfsi.numerics.continuation import limit_points
from skfsi.shell import CapModel, default_elements, displacement_control, snap


def main() -> None:
    args = parser(__doc__).parse_args()
    warnings.simplefilter("ignore")  # the cap is not bistable, and its first maximum a wrinkle
    th, hr = math.radians(30), 0.05
    m = CapModel(theta=th, h_over_R=hr, elements=default_elements(th, hr))
    W = 2 * (1 - math.cos(th))
    end = 1.4 * W  # past full inversion, to show the later maximum
    rows = []

    t0 = time.perf_counter()
    fine, _ = displacement_control(m, W, 120 if args.quick else 480)
    ref = limit_points(m, fine)
    t_ref = time.perf_counter() - t0
    for _, st in ref:
        rows.append(
            dict(
                method=f"displacement control, {len(fine.states)} points",
                kind=st.method,
                w_over_W=st.w / W,
                prefactor=st.lam / th,
                seconds=t_ref,
            )
        )
    for steps in (12, 48):
        t0 = time.perf_counter()
        res = snap(m, steps=steps)
        dt = time.perf_counter() - t0
        for lp in res.limit_points:
            rows.append(
                dict(
                    method=f"snap, {steps} steps",
                    kind=lp.kind,
                    w_over_W=lp.w / W,
                    prefactor=lp.lam / th,
                    seconds=dt,
                )
            )
        err = abs(res.lam_s - ref[0][1].lam) / ref[0][1].lam
        print(
            f"snap, {steps} steps: prefactor {res.prefactor:.6f} at w/W = {res.w_s / W:.4f}, "
            f"drop {res.drop / res.lam_s:.2e} of it; relative difference to the reference "
            f"{err:.1e}; {dt * 1e3:.0f} ms"
        )
    full = snap(m, w_end=end, all_limits=True)
    for lp in full.limit_points:
        rows.append(
            dict(
                method="snap, all limits to 1.4 W",
                kind=lp.kind,
                w_over_W=lp.w / W,
                prefactor=lp.lam / th,
                seconds=full.seconds,
            )
        )
        print(f"to 1.4 W: {lp.kind} prefactor {lp.lam / th:.5f} at w/W = {lp.w / W:.4f}")
    write_csv(args.out / "shell_limit_points.csv", rows)

    plt = pyplot()
    fig, axs = plt.subplots(1, 2, figsize=(9, 3.6))
    for ax in axs:
        ax.plot(fine.w / W, fine.lam / th, ".", ms=2, label=f"{len(fine.states)} w-steps")
        ax.plot(
            full.path.w / W,
            full.path.lam / th,
            "o",
            mfc="none",
            ms=4,
            color="0.4",
            label="snap's points (all limits)",
        )
        for lp in full.limit_points:
            ax.plot(lp.w / W, lp.lam / th, "v" if lp.kind == "maximum" else "^", color="C3")
        ax.axvline(1.0, color="k", lw=0.6, ls=":")
        ax.set_xlabel(r"$w / (2R(1-\cos\theta))$")
    axs[0].set_ylabel(r"$\Delta p / (\theta \Delta p_b)$")
    axs[0].set_title(r"$\theta$ = 30°, R/h = 20: limit points (red)", fontsize=9)
    axs[0].legend(fontsize=7)
    lp = full.limit_points[0]
    axs[1].set_xlim(lp.w / W - 0.1, lp.w / W + 0.1)
    lo = lp.lam / th
    axs[1].set_ylim(lo - 4e-4, lo + 2e-4)
    axs[1].set_title(f"the wrinkle: drop {lp.drop / lp.lam:.1e} of its load", fontsize=9)
    fig.tight_layout()
    path = args.out / "shell_limit_points.png"
    fig.savefig(path, dpi=150)
    print(f"wrote {path}")
    assert np.isclose(rows[0]["prefactor"], full.limit_points[0].lam / th, rtol=1e-6)


if __name__ == "__main__":
    main()

"""Convergence of the snapping pressure in the number of elements (issue 4, item 4b).

For theta = 60 deg and h/R from 0.001 to 0.05: dp_s against the number of elements,
the observed order, and the error against the elements per bending length
``N sqrt(h/R) / theta``. If membrane locking were present, the error at a fixed
resolution of the bending length would grow as h/R -> 0; the collapse of the curves
shows whether it does. Writes ``shell_convergence.csv`` and ``shell_convergence.png``
(error against elements and against wall time).
"""

import math
import warnings

import numpy as np
from _common import parser, pyplot, timed, write_csv

from skfsi.shell import CapModel, default_elements, snap


def main() -> None:
    args = parser(__doc__).parse_args()
    warnings.simplefilter("ignore")  # the coarse meshes are under-resolved on purpose
    theta = math.radians(60)
    hrs = [0.005, 0.02] if args.quick else [0.001, 0.002, 0.005, 0.01, 0.02, 0.05]
    rows = []
    for hr in hrs:
        n_ref = 640 if hr < 0.004 else 320
        ref = snap(CapModel(theta=theta, h_over_R=hr, elements=n_ref)).lam_s
        ns = [n for n in (12, 16, 24, 32, 48, 64, 96, 128, 192, 256) if n < n_ref / 1.9]
        if args.quick:
            ns = ns[2:6]
        prev = None
        for n in ns:
            m = CapModel(theta=theta, h_over_R=hr, elements=n)
            try:
                t, res = timed(snap, m, repeat=3)
                lam = res.lam_s
            except Exception as exc:  # under-resolved meshes may find a spurious maximum
                print(f"h/R={hr} N={n}: {exc}")
                continue
            err = abs(lam - ref) / ref
            order = math.log(prev[1] / err) / math.log(n / prev[0]) if prev and err > 0 else ""
            rows.append(
                dict(
                    h_over_R=hr,
                    elements=n,
                    per_bending_length=n * math.sqrt(hr) / theta,
                    lam_s=lam,
                    lam_ref=ref,
                    rel_error=err,
                    observed_order=order,
                    seconds=t,
                    default_elements=default_elements(theta, hr),
                )
            )
            prev = (n, err) if err > 0 else prev
            print(
                f"h/R={hr:<6} N={n:<4} dp_s/dp_b={lam:.8f} err={err:.2e} order={order} "
                f"{t * 1e3:.1f} ms"
            )
    write_csv(args.out / "shell_convergence.csv", rows)
    plt = pyplot()
    fig, axs = plt.subplots(1, 3, figsize=(14, 4), constrained_layout=True)
    for hr in hrs:
        r = [x for x in rows if x["h_over_R"] == hr]
        e = np.maximum([x["rel_error"] for x in r], 1e-12)
        lab = f"h/R = {hr}"
        axs[0].loglog([x["elements"] for x in r], e, "o-", label=lab)
        axs[1].loglog([x["per_bending_length"] for x in r], e, "o-", label=lab)
        axs[2].loglog([x["seconds"] * 1e3 for x in r], e, "o-", label=lab)
    for ax in axs:
        ax.axhline(1e-4, color="k", ls=":", lw=0.8)
        ax.set_ylabel(r"relative error of $\Delta p_s$")
        ax.grid(True, which="both", alpha=0.3)
    axs[0].set_xlabel("elements N")
    from matplotlib.ticker import NullFormatter

    axs[0].xaxis.set_minor_formatter(NullFormatter())
    axs[1].set_xlabel(r"elements per bending length, $N\sqrt{h/R}/\theta$")
    axs[2].set_xlabel("wall time per snapping pressure (ms)")
    axs[0].legend(fontsize=8)
    axs[1].set_title(r"$\theta$ = 60$^\circ$: collapse = no membrane locking", fontsize=10)
    fig.savefig(args.out / "shell_convergence.png", dpi=130)
    print(f"wrote {args.out / 'shell_convergence.png'}")


if __name__ == "__main__":
    main()

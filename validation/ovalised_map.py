"""The snap along the path the shell takes, over the Fig. 4 grid, under uniform pressure.

For the opening angles and slendernesses of Fig. 4 (theta 25-90 deg, R/h 33-100, the
bistable ones; ``_common.coupled_grid``: at level 1 the ratios do not depend on delta,
which only scales the pressure) the point-held, free-rim cap under a uniform live
pressure (level 1, nu = 0.5, the default mesh): its axisymmetric fold, the harmonic check
along the path (wave numbers 1-8), Koiter's b of the first crossing with its h/10
imperfection knock-down, and the ovalised branch followed to its own snap
(:func:`skfsi.shell.ovalised.path_snap`, K = 8): the real snap over the fold, how the
branch ended and the class of a secondary bifurcation. The shallowness
``lambda = [12 (1 - nu^2)]^(1/4) theta sqrt(R/h)``.

Writes ``ovalised_map.csv`` and ``ovalised_map.png`` (the snap and the bifurcation over
the fold against lambda).

    python ovalised_map.py [--quick] [--out DIR] [--workers N]
"""

from __future__ import annotations

import math
import os
import time
from concurrent.futures import ProcessPoolExecutor

from _common import coupled_grid, machine, pyplot, sweep_parser, write_csv

MODES = 8


def case(theta_deg: float, R_over_h: float) -> dict:
    """One cap: the fold, the check, Koiter's b and the ovalised branch's snap."""
    import warnings

    from skfsi.checks import ConvergenceError
    from skfsi.scene import Shell
    from skfsi.shell import shell_snap
    from skfsi.shell.harmonic import koiter, shell_harmonics
    from skfsi.shell.ovalised import path_snap

    nu = 0.5
    R = 15e-3
    shell = Shell(R=R, h=R / R_over_h, theta=math.radians(theta_deg), E=1.1e6, nu=nu)
    load = os.getloadavg()[0]
    c0 = time.process_time()
    base = dict(theta_deg=theta_deg, R_over_h=R_over_h)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            snap = shell_snap(shell).snapping
            check = shell_harmonics(snap, MODES)
            first = check.first
            k = None if first is None else koiter(first.crossing, first.n)
            ps = path_snap(check, koiter_result=k)
    except ConvergenceError as exc:  # a failure record, not a dropped case
        return {**base, "snap_end": f"failed: {exc}", "cpu_seconds": time.process_time() - c0}
    cpu = time.process_time() - c0
    knock = None
    if k is not None and k.knockdown is not None:
        knock = max(0.0, k.knockdown) * check.lam_ratio
    br = ps.branch
    return dict(
        **base,
        shallowness=(12 * (1 - nu**2)) ** 0.25 * math.radians(theta_deg) * math.sqrt(R_over_h),
        asymmetric_n=check.asymmetric_n,
        bifurcation_over_fold=check.lam_ratio,
        koiter_b=None if k is None else k.b,
        imperfect_bifurcation_over_fold=knock,
        snap_n=ps.n,
        snap_over_fold=ps.ratio,
        snap_end=ps.end,
        secondary_class=None if br is None else br.secondary,
        snap_amplitude_over_h=ps.xi,
        cpu_seconds=cpu,
        load_1min=load,
        machine=machine(),
    )


def main() -> None:
    p = sweep_parser(__doc__.splitlines()[0])
    a = p.parse_args()
    grid = coupled_grid(a.quick)
    shells = sorted({(r["theta-deg"], round(r["R-mm"] / r["h-mm"], 6)) for r in grid})
    t0 = time.perf_counter()
    if a.workers > 0:
        with ProcessPoolExecutor(a.workers) as pool:
            rows = list(pool.map(case, *zip(*shells, strict=True)))
    else:
        rows = [case(*s) for s in shells]
    for r in rows:
        if r["snap_end"].startswith("failed"):
            print(f"theta {r['theta_deg']:4.0f} R/h {r['R_over_h']:5.0f}: {r['snap_end']}")
            continue
        bif = r["bifurcation_over_fold"]
        bif = "none" if bif is None else f"{bif:.4f} (n {r['asymmetric_n']})"
        print(f"theta {r['theta_deg']:4.0f} R/h {r['R_over_h']:5.0f} lambda "
              f"{r['shallowness']:5.2f}: bifurcation {bif}, snap {r['snap_over_fold']:.4f} "
              f"(n {r['snap_n']}, {r['snap_end']}), {r['cpu_seconds']:.1f} s")  # fmt: skip
    print(f"{len(rows)} caps in {time.perf_counter() - t0:.0f} s wall")
    write_csv(a.out / "ovalised_map.csv", rows)

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    rows = [r for r in rows if "snap_over_fold" in r]
    thetas = sorted({r["theta_deg"] for r in rows})
    cmap = plt.get_cmap("viridis")
    for i, th in enumerate(thetas):
        rs = sorted((r for r in rows if r["theta_deg"] == th), key=lambda r: r["shallowness"])
        c = cmap(i / max(len(thetas) - 1, 1))
        lam = [r["shallowness"] for r in rs]
        ax.plot(lam, [r["snap_over_fold"] for r in rs], "o-", color=c, label=f"{th:g} deg")
        bif = [(x, r["bifurcation_over_fold"]) for x, r in zip(lam, rs, strict=True)
               if r["bifurcation_over_fold"] is not None]  # fmt: skip
        if bif:
            ax.plot(*zip(*bif, strict=True), "x:", color=c)
    ax.axhline(1.0, color="k", lw=0.6)
    ax.set_xlabel(r"shallowness $\lambda = [12(1-\nu^2)]^{1/4}\,\theta\sqrt{R/h}$")
    ax.set_ylabel("over the axisymmetric fold")
    ax.set_title("uniform pressure: the real snap (o) and the first bifurcation (x)", fontsize=10)
    ax.legend(fontsize=8, title=r"$\theta$", title_fontsize=8)
    fig.tight_layout()
    fig.savefig(a.out / "ovalised_map.png", dpi=150)
    print(f"wrote {a.out / 'ovalised_map.png'}")


if __name__ == "__main__":
    main()

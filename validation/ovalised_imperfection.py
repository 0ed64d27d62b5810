"""The knock-down of the real snap by an imperfection of the critical mode's shape (issue 21, 4-5).

A stress-free imperfection ``xi_bar h`` of the first crossing's mode (its largest normal
deflection ``xi_bar h``), carried along the full nonlinear multi-harmonic path
(:func:`skfsi.shell.imperfect.imperfect_snap`, wave numbers 0, n, ..., (K - 1) n) to its
load maximum or a secondary bifurcation in the classes the truncation leaves out, against
the perfect cap's snap along the path it takes (:func:`skfsi.shell.ovalised.path_snap`).

Two families:

* **Clamped caps** beyond the transition lambda ~ 5.5 (R/h = 100, nu = 1/3, pressure on
  the convex side, ``lam = p / p_cl``): the bifurcation is unstable-symmetric (Koiter's
  ``b < 0``), so the perfect cap's snap is the bifurcation itself, whose pressure and wave
  number are Huang's (1964) and Teng & Rotter's (1989b, Table 3; the table of
  ``harmonic_clamped.py``). The imperfect snap is compared with Koiter's 2/3-power law
  ``1 - (3 / 2^(2/3)) (alpha xi_bar)^(2/3) (-b)^(1/3)`` (asymptotic, the published form
  of the law; its ``b`` and ``alpha`` are skfsi's, checked against the branch in
  ``harmonic_koiter.py``). We found no published table of the knock-down of clamped
  caps by an imperfection of the non-axisymmetric mode's shape to compare with.
* **The paper's pole-held caps** (free rim, pressure on the concave side, nu = 0.5, level
  1) of the Fig. 4 grid: stable bifurcations (``b > 0``), whose perfect snap is the
  ovalised branch's limit point or secondary bifurcation (``ovalised_map.py``), and one
  cap that snaps at its axisymmetric fold (theta 25 deg, R/h 100: the imperfection is
  the fold's own mode, its knock-down linear in the amplitude); no literature.

Writes ``ovalised_imperfection.csv`` and ``ovalised_imperfection.png`` (the imperfect snap
over the perfect one against ``xi_bar``, with Koiter's law for the clamped caps).

    python ovalised_imperfection.py [--quick] [--out DIR]
"""

from __future__ import annotations

import math
import os
import time
import warnings

from _common import machine, parser, pyplot, write_csv
from harmonic_clamped import LITERATURE, NU, cap

from skfsi.checks import ConvergenceError
from skfsi.scene import Shell
from skfsi.shell import shell_snap, snap
from skfsi.shell.harmonic import koiter, shell_harmonics
from skfsi.shell.imperfect import imperfect_snap
from skfsi.shell.ovalised import path_snap


def koiter_law(k, xi_bar: float) -> float | None:
    """Koiter's knock-down of ``lam_c`` (b < 0), floored at 0; None for b >= 0."""
    if k.b >= 0.0:
        return None
    return max(
        0.0, 1.0 - 3.0 / 2.0 ** (2 / 3) * abs(k.alpha * xi_bar) ** (2 / 3) * (-k.b) ** (1 / 3)
    )


def run(name: str, check, amplitudes, harmonics: int, extra: dict) -> list[dict]:
    first = check.first
    k = None if first is None else koiter(first.crossing, first.n)
    c0 = time.process_time()
    perfect = path_snap(check, harmonics, koiter_result=k)
    base = dict(
        case=name, **extra, n=0 if first is None else first.n,
        koiter_b="" if k is None else k.b, koiter_alpha="" if k is None else k.alpha,
        bifurcation_over_fold=check.lam_ratio or "", perfect_snap_over_fold=perfect.ratio,
        perfect_end=perfect.end, harmonics=harmonics,
    )  # fmt: skip
    cpu = time.process_time() - c0
    print(f"{name}: n = {base['n']}, b = {base['koiter_b']}, perfect snap {perfect.ratio:.4f} "
          f"of the fold ({perfect.end}), {cpu:.1f} s CPU", flush=True)  # fmt: skip
    rows = []
    for xi_bar in amplitudes:
        c0 = time.process_time()
        try:
            ps = imperfect_snap(check, xi_bar, harmonics, koiter_result=k)
        except ConvergenceError as exc:  # a failure record, not a dropped case
            rows.append({**base, "imperfection_over_h": xi_bar, "end": f"failed: {exc}"})
            continue
        law = None if k is None else koiter_law(k, xi_bar)
        ratio = ps.ratio / perfect.ratio
        rows.append({
            **base,
            "imperfection_over_h": xi_bar,
            "imperfect_snap_over_fold": ps.ratio,
            "knockdown": ratio,
            "koiter_knockdown": law if law is not None else "",
            "rel_diff_koiter_1_minus": "" if law is None else ((1 - ratio) - (1 - law)) / (1 - law),
            "end": ps.end,
            "secondary_class": ps.branch.secondary or "",
            "xi_snap": ps.xi,
            "evaluations": ps.branch.evaluations,
            "cpu_seconds": time.process_time() - c0,
            "load_1min": os.getloadavg()[0],
            "machine": machine(),
        })  # fmt: skip
        kk = "" if law is None else f", Koiter {law:.4f}"
        print(f"  xi_bar = {xi_bar:g}: {ratio:.4f} of the perfect snap ({ps.end}){kk}, "
              f"{rows[-1]['cpu_seconds']:.1f} s CPU", flush=True)  # fmt: skip
    return rows


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    quick = args.quick
    rows: list[dict] = []
    # --quick (a check of every path, not the results): the wave numbers 0, n, 2n, 3n
    # (K = 4: against the full run's 6 and 8 the knock-down moves by ~1e-6 (clamped) and
    # ~1e-3 (free rim, 45 deg), the 60 deg cap's secondary bifurcation from 0.65 to 0.42
    # of the fold, the truncation's classes), fewer amplitudes
    clamped = (8.0,) if quick else (6.0, 8.0, 12.0)
    amp_c = (0.01, 0.1) if quick else (0.001, 0.003, 0.01, 0.03, 0.1, 0.2)
    for lam in clamped:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = cap(lam, 0.5 if quick else 1.0)
            check = shell_harmonics(snap(m), 4 if quick else 8)
        (p_h, n_h), (p_t, n_t) = LITERATURE[int(lam)]
        extra = dict(lam=lam, elements=m.elements, nu=NU, R_over_h=100.0,
                     huang_p=p_h, huang_n=n_h, teng_rotter_p=p_t, teng_rotter_n=n_t,
                     bifurcation_p_over_p_cl=check.first.crossing.lam)  # fmt: skip
        rows += run(f"clamped, lambda = {lam:g}", check, amp_c, 4 if quick else 6, extra)
    grid = ((25.0, 100.0), (45.0, 50.0), (60.0, 50.0))
    grid += () if quick else ((35.0, 100.0),)
    amp_f = (0.1,) if quick else (0.01, 0.03, 0.1, 0.3)
    for theta_deg, R_over_h in grid:
        R = 15e-3
        shell = Shell(R=R, h=R / R_over_h, theta=math.radians(theta_deg), E=1.1e6, nu=0.5)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sn = shell_snap(shell).snapping
            check = shell_harmonics(sn, 8)
        shallow = (12 * (1 - 0.5**2)) ** 0.25 * math.radians(theta_deg) * math.sqrt(R_over_h)
        extra = dict(lam=shallow, elements=sn.model.elements, nu=0.5, R_over_h=R_over_h,
                     theta_deg=theta_deg)  # fmt: skip
        rows += run(f"free rim, theta = {theta_deg:g} deg, R/h = {R_over_h:g}", check, amp_f,
                    4 if quick else 8, extra)  # fmt: skip
    write_csv(args.out / "ovalised_imperfection.csv", rows)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), constrained_layout=True)
    for j, name in enumerate(dict.fromkeys(r["case"] for r in rows)):
        rs = [r for r in rows if r["case"] == name and "knockdown" in r]
        c = f"C{j}"
        ax.plot([r["imperfection_over_h"] for r in rs], [r["knockdown"] for r in rs], "o-",
                color=c, ms=4, label=name)  # fmt: skip
        law = [(r["imperfection_over_h"], r["koiter_knockdown"]) for r in rs
               if r["koiter_knockdown"] != ""]  # fmt: skip
        if law:
            ax.plot(*zip(*law, strict=True), "--", color=c, lw=1, label=f"{name}: Koiter")
    ax.set_xscale("log")
    ax.set_xlabel(r"imperfection amplitude $\bar\xi$ (units of h)")
    ax.set_ylabel("imperfect snap / perfect snap")
    ax.set_title("knock-down of the snap along the path the shell takes", fontsize=10)
    ax.legend(fontsize=7)
    fig.savefig(args.out / "ovalised_imperfection.png", dpi=130)
    print(f"wrote {args.out / 'ovalised_imperfection.png'}")


if __name__ == "__main__":
    main()

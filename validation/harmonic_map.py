"""Where the axisymmetric threshold holds: the harmonic check over the Fig. 4 grid (issue 16, 5).

For the 64 shells of Fig. 4 (theta 25-90 deg, delta 0.1-0.95, R/h 33-100;
``_common.coupled_grid``), the Fig. 1c experiment and the two coaxial-valve shells
(``fig4.VALVES``), the threshold at level 1 (the shell under the disk's uniform
pressure) and level 3 (two-way coupled, pressure and shear) with the harmonic check
along its path (wave numbers 1-8 and on while the eigenvalue at the threshold falls;
the flow's response to a non-axisymmetric shape is not modelled, each state's traction
is held). Per shell and level: whether the axisymmetric threshold holds, the first
wave number to become unstable, the margin ``Q_bif / Q_cr`` (1: holds) and, at level
1, Koiter's b of that bifurcation with the 2/3-power knockdown of an h/10 imperfection.
The shallowness ``lambda = [12 (1 - nu^2)]^(1/4) theta sqrt(R/h)``.

Also, at level 1 (no flow), the transition ``lambda_t`` per opening angle: the shallowness
above which a wave number crosses before the axisymmetric snap (bisection in R/h at fixed
theta; the pole-held, free-rim counterpart of the clamped caps' 5.5 of
``harmonic_clamped.py``), written to ``harmonic_map_transition.csv``.

Run through :mod:`skfsi.sweep` (task ``harmonic_case``, records in
``results/sweeps/harmonic_map``; a killed run resumes). Writes ``harmonic_map.csv``
and ``harmonic_map.png``.

    python harmonic_map.py [--quick] [--out DIR] [--workers N]
"""

from __future__ import annotations

import math

from _common import coupled_grid, fig1c_experiment, pyplot, run_sweep, sweep_parser, write_csv

LEVELS = (1, 3)
MODES = 8


def harmonic_case(scene, level, settings) -> dict:
    """Sweep task: the threshold of ``level`` with its harmonic check (and b at level 1)."""
    from skfsi.coupling import CouplingOptions, predict_threshold
    from skfsi.shell import harmonic as hm

    options = CouplingOptions(
        acceleration=settings.get("acceleration", "iqn-ils"), tol=settings.get("tol", 1e-4)
    )
    th = predict_threshold(
        scene,
        level,
        options=options,
        elements=settings.get("elements"),
        modes=MODES,
        flow_response=False,  # the traction held (as results/harmonic_map.csv was made)
    )
    h = th.harmonic
    out = dict(
        Q_cr_ml_min=th.Q_cr_ml_min,
        cauchy_cr=th.cauchy_cr,
        axisymmetric_holds=h.axisymmetric_holds,
        asymmetric_n=h.asymmetric_n,
        asymmetric_Q_cr_ml_min=th.asymmetric_Q_cr_ml_min,
        margin=1.0
        if th.asymmetric_Q_cr_ml_min is None
        else th.asymmetric_Q_cr_ml_min / th.Q_cr_ml_min,
        modes_scanned=h.n_scanned,
        notes=" ".join(h.notes),
        koiter_b=None,
        knockdown_h_over_10=None,
        seconds=th.seconds,
        harmonic_seconds=h.seconds,
        level=level,
    )
    if level == 1 and h.first is not None:
        k = hm.koiter(h.first.crossing, h.first.n)
        out.update(koiter_b=k.b, knockdown_h_over_10=k.knockdown)
    return out


def level1_holds(theta: float, lam: float) -> bool:
    """Does the pole-held cap of shallowness ``lam`` stay axisymmetric up to its snap?"""
    from skfsi.shell import CapModel, default_elements, snap
    from skfsi.shell import harmonic as hm

    nu = 0.5
    hr = ((12 * (1 - nu**2)) ** 0.25 * theta / lam) ** 2
    m = CapModel(theta=theta, h_over_R=hr, nu=nu, elements=default_elements(theta, hr))
    return hm.shell_harmonics(snap(m), 4).axisymmetric_holds


def transition(theta_deg: float, lo: float = 7.0, hi: float = 12.0, tol: float = 5e-3) -> float:
    theta = math.radians(theta_deg)
    if not (level1_holds(theta, lo) and not level1_holds(theta, hi)):
        raise RuntimeError(f"theta = {theta_deg} deg: no transition in lambda [{lo}, {hi}]")
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if level1_holds(theta, mid) else (lo, mid)
    return 0.5 * (lo + hi)


def main() -> None:
    args = sweep_parser(__doc__.splitlines()[0]).parse_args()
    trans = []
    for th in (45.0,) if args.quick else (25.0, 35.0, 45.0, 60.0, 75.0, 90.0):
        lam_t = transition(th, tol=0.1 if args.quick else 5e-3)
        R_over_h = (lam_t / ((12 * 0.75) ** 0.25 * math.radians(th))) ** 2
        trans.append(dict(theta_deg=th, lambda_t=lam_t, R_over_h_t=R_over_h))
        print(f"level 1, theta = {th:g} deg: axisymmetric up to the snap below lambda_t = "
              f"{lam_t:.3f} (R/h = {R_over_h:.1f})")  # fmt: skip
    write_csv(args.out / "harmonic_map_transition.csv", trans)
    from fig4 import VALVES

    grid = coupled_grid(args.quick)
    exp = fig1c_experiment()["scene"].shell
    paper = [
        {"R-mm": exp.R * 1e3, "h-mm": exp.h * 1e3, "theta-deg": math.degrees(exp.theta),
         "Rc-mm": fig1c_experiment()["scene"].channel.Rc * 1e3, "E-MPa": exp.E / 1e6, "nu": exp.nu}
    ] + VALVES  # fmt: skip
    if args.quick:  # the quick grid holds the Fig. 1c shell already
        paper = []
    pairs = run_sweep(
        "harmonic_map",
        grid + paper,
        LEVELS,
        args.out,
        args.workers,
        task="harmonic_map:harmonic_case",
    )

    def ident(inp: dict) -> tuple:
        return tuple(round(float(inp[k]), 9) for k in ("R-mm", "h-mm", "theta-deg", "Rc-mm"))

    from_paper = {ident(r) for r in paper}
    rows = {}
    for _case, rec in pairs:
        inp = rec["inputs"]
        R, h, nu = inp["R-mm"], inp["h-mm"], inp["nu"]
        theta = math.radians(inp["theta-deg"])
        delta = R * math.sin(theta) / inp["Rc-mm"]
        key = (round(math.degrees(theta), 6), round(delta, 6), round(R / h, 4))
        row = rows.setdefault(
            key,
            dict(
                theta_deg=math.degrees(theta),
                delta=delta,
                R_over_h=R / h,
                lambda_shallow=(12 * (1 - nu**2)) ** 0.25 * theta * math.sqrt(R / h),
                source="paper" if ident(inp) in from_paper else "grid",
            ),
        )
        lv = rec["level"]
        res = rec["result"] or {}
        for k in ("Q_cr_ml_min", "axisymmetric_holds", "asymmetric_n", "asymmetric_Q_cr_ml_min",
                  "margin", "modes_scanned", "koiter_b", "knockdown_h_over_10", "notes",
                  "harmonic_seconds", "seconds"):  # fmt: skip
            row[f"{k}_{lv}"] = res.get(k)
        row[f"error_{lv}"] = rec["error"] or ""
    rows = list(rows.values())
    for r in rows:
        print(
            f"theta {r['theta_deg']:5.1f} delta {r['delta']:.2f} R/h {r['R_over_h']:6.1f} "
            f"lambda {r['lambda_shallow']:5.2f}: "
            + "; ".join(
                f"L{lv} "
                + (
                    "failed"
                    if r[f"error_{lv}"]
                    else (
                        "holds"
                        if r[f"axisymmetric_holds_{lv}"]
                        else f"n = {r[f'asymmetric_n_{lv}']} at {r[f'margin_{lv}']:.3f} of Q_cr"
                    )
                )
                for lv in LEVELS
            )  # fmt: skip
        )
    write_csv(args.out / "harmonic_map.csv", rows)
    plot(rows, args.out, trans)


def plot(rows: list[dict], out, trans: list[dict]) -> None:
    plt = pyplot()
    fig, axs = plt.subplots(1, len(LEVELS), figsize=(11, 4.2), constrained_layout=True)
    for ax, lv in zip(axs, LEVELS, strict=True):
        ok = [r for r in rows if not r[f"error_{lv}"]]
        holds = [r for r in ok if r[f"axisymmetric_holds_{lv}"]]
        first = [r for r in ok if not r[f"axisymmetric_holds_{lv}"]]
        if holds:
            ax.scatter([r["lambda_shallow"] for r in holds], [r["theta_deg"] for r in holds],
                       facecolors="none", edgecolors="k", s=40,
                       label="axisymmetric holds")  # fmt: skip
        if first:
            sc = ax.scatter([r["lambda_shallow"] for r in first], [r["theta_deg"] for r in first],
                            c=[r[f"margin_{lv}"] for r in first], cmap="viridis", vmin=0, vmax=1,
                            s=40, label="a mode n first (colour: Q_bif / Q_cr)")  # fmt: skip
            for r in first:
                ax.annotate(str(r[f"asymmetric_n_{lv}"]), (r["lambda_shallow"], r["theta_deg"]),
                            fontsize=6, xytext=(3, 3), textcoords="offset points")  # fmt: skip
            fig.colorbar(sc, ax=ax, label=r"$Q_{bif}/Q_{cr}$")
        paper = [r for r in ok if r["source"] == "paper"]
        ax.scatter([r["lambda_shallow"] for r in paper], [r["theta_deg"] for r in paper],
                   marker="*", s=120, facecolors="none", edgecolors="C3",
                   label="paper's shells")  # fmt: skip
        lo, hi = min(t["lambda_t"] for t in trans), max(t["lambda_t"] for t in trans)
        ax.axvspan(lo, hi + 0.02, color="C1", alpha=0.3,
                   label=f"uniform pressure: λ_t = {lo:.2f}-{hi:.2f}")  # fmt: skip
        ax.axvline(5.73, color="0.5", ls=":", lw=0.8, label="bistable above λ = 5.73")
        ax.set_xlabel(r"$\lambda = [12(1-\nu^2)]^{1/4}\,\theta\sqrt{R/h}$")
        ax.set_ylabel(r"$\theta$ (deg)")
        ax.set_title(f"level {lv}: harmonic check, n = 1-{MODES}+", fontsize=10)
        ax.legend(fontsize=6, loc="lower right")
    fig.savefig(out / "harmonic_map.png", dpi=130)
    print(f"wrote {out / 'harmonic_map.png'}")


if __name__ == "__main__":
    main()

"""Fig. 4 and Fig. S2a: the critical Cauchy number per model level against F, coupled cases.

For a grid of shells spanning the paper's ranges (theta 25-90 deg, delta 0.1-0.95,
R/h 33-100) the threshold is computed at every level of the model hierarchy:

* Fig. 4: C_Y^cr of levels 1-3 against the closed form F(theta, delta, h/R) (level 0),
  coloured by theta (inset: by delta), with the deviations of each level from level 3
  tabulated (``fig4_deviations.csv``);
* Fig. S2a: the mean pressure drop across the shell at the coupled threshold,
  ``D / (pi R_p^2)``, against the disk's ``dp_W`` (eq. 2) at the same flow rate.

Cases run on a local process pool (2 workers); a case that fails (a shape the flow
mesher cannot take, no convergence) is recorded with its error, not dropped.

    python fig4.py [--quick] [--out DIR] [--workers N]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one thread per worker, set before numpy loads

import math  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from multiprocessing import get_context  # noqa: E402

from _common import machine, parser, pyplot, write_csv  # noqa: E402


def grid(quick: bool) -> list[tuple[float, float, float]]:
    """(theta_deg, delta, R/h) cases; bistable shells only (theta/sqrt(h/R) > 3.31)."""
    if quick:
        return [(30.0, 0.6, 65.2), (45.0, 0.3, 50.0)]
    cases = []
    for theta in (25.0, 35.0, 45.0, 60.0, 75.0, 90.0):
        for delta in (0.1, 0.4, 0.7, 0.95):
            for R_over_h in (33.0, 50.0, 100.0):
                if math.radians(theta) * math.sqrt(R_over_h) > 3.4:
                    cases.append((theta, delta, R_over_h))
    return cases


def run_case(case: tuple[float, float, float]) -> dict:
    import warnings

    from skfsi import Channel, Flow, Fluid, Scene, Shell, theory
    from skfsi.coupling import predict_threshold

    theta, delta, R_over_h = case
    R = 15e-3
    shell = Shell(R=R, h=R / R_over_h, theta=math.radians(theta), E=1.1e6, nu=0.5)
    scene = Scene(shell, Channel(Rc=shell.R_p / delta), Fluid(), Flow(1e-3))
    row = dict(theta_deg=theta, delta=delta, R_over_h=R_over_h)
    row["F"] = theory.critical_cauchy(shell.theta, delta, shell.h_over_R)
    for level in (0, 1, 2, 3):
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = predict_threshold(scene, level)
            row[f"C_{level}"] = r.cauchy_cr
            row[f"Q_ml_min_{level}"] = r.Q_cr_ml_min
            row[f"w_{level}"] = r.w_cr_over_R
            row[f"solves_{level}"] = r.iterations
            if r.drag_cr is not None:
                row[f"dp_mean_{level}"] = r.drag_cr / (math.pi * shell.R_p**2)
                row[f"dp_w_{level}"] = theory.dp_w(1.0, r.Umax_cr, shell.R_p, min(delta, 0.99))
            row[f"error_{level}"] = ""
        except Exception as exc:  # recorded, not dropped: the table shows what failed
            row[f"C_{level}"] = math.nan
            row[f"error_{level}"] = f"{type(exc).__name__}: {exc}"[:200]
        row[f"seconds_{level}"] = time.perf_counter() - t0
    return row


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=2)
    p.add_argument(
        "--replot", action="store_true", help="only redo the tables and the figure from fig4.csv"
    )
    args = p.parse_args()
    if args.replot:
        rows = from_csv(args.out / "fig4.csv")
        write_csv(args.out / "fig4_rule.csv", rule(rows))
        plot(rows, args.out)
        return
    cases = grid(args.quick)
    t0 = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        for i, row in enumerate(pool.map(run_case, cases), start=1):
            rows.append(row)
            status = " ".join(
                f"L{lv} {row[f'C_{lv}']:.4g}" if not row[f"error_{lv}"] else f"L{lv} failed"
                for lv in (0, 1, 2, 3)
            )
            print(
                f"[{i}/{len(cases)}] theta {row['theta_deg']:g} delta {row['delta']:g} "
                f"R/h {row['R_over_h']:g}: {status}",
                flush=True,
            )
    wall = time.perf_counter() - t0
    for r in rows:  # failed cases keep all columns, so the CSV header is complete
        for lv in (0, 1, 2, 3):
            for k in ("Q_ml_min", "w", "solves", "dp_mean", "dp_w"):
                r.setdefault(f"{k}_{lv}", "")
    write_csv(args.out / "fig4.csv", rows)
    deviations = []
    for lv in (0, 1, 2):
        ok = [r for r in rows if not r[f"error_{lv}"] and not r["error_3"]]
        dev = sorted(abs(r[f"C_{lv}"] / r["C_3"] - 1) for r in ok)
        if dev:
            deviations.append(
                dict(
                    level=lv,
                    cases=len(dev),
                    median_abs_dev_vs_level3=dev[len(dev) // 2],
                    max_abs_dev_vs_level3=dev[-1],
                    median_seconds=sorted(r[f"seconds_{lv}"] for r in ok)[len(ok) // 2],
                )
            )
    failed = {lv: sum(1 for r in rows if r[f"error_{lv}"]) for lv in (0, 1, 2, 3)}
    write_csv(args.out / "fig4_rule.csv", rule(rows))
    if deviations:
        write_csv(args.out / "fig4_deviations.csv", deviations)
    print(f"{len(rows)} cases in {wall:.0f} s on {machine()}; failed per level: {failed}")
    plot(rows, args.out)


def rule(rows: list[dict]) -> list[dict]:
    """Which level a scene needs: the deviation of levels 0-2 from level 3 per theta.

    Per opening angle and level: the smallest and largest ``C_level / C_3 - 1`` over the
    deltas and slendernesses of the grid (failed cases left out), for delta <= 0.7 and
    for delta = 0.95 apart (the gap flow of strong confinement behaves differently).
    """
    out = []
    for theta in sorted({r["theta_deg"] for r in rows}):
        for tight in (False, True):
            sel = [
                r
                for r in rows
                if r["theta_deg"] == theta and (r["delta"] > 0.9) == tight and not r["error_3"]
            ]
            if not sel:
                continue
            row = dict(theta_deg=theta, delta="0.95" if tight else "<= 0.7", cases=len(sel))
            for lv in (0, 1, 2):
                dev = [
                    float(r[f"C_{lv}"]) / float(r["C_3"]) - 1 for r in sel if not r[f"error_{lv}"]
                ]
                row[f"level{lv}_min"] = min(dev) if dev else ""
                row[f"level{lv}_max"] = max(dev) if dev else ""
            out.append(row)
    return out


def from_csv(path) -> list[dict]:
    """Rows of a previous run's ``fig4.csv`` (numbers back as floats)."""
    import csv

    def num(v: str):
        try:
            return float(v)
        except ValueError:
            return v

    with open(path) as f:
        return [
            {k: num(v) if not k.startswith("error") else v for k, v in r.items()}
            for r in csv.DictReader(f)
        ]


def plot(rows: list[dict], out) -> None:
    import numpy as np

    plt = pyplot()
    fig, (ax, bx, cx) = plt.subplots(1, 3, figsize=(16, 4.8), constrained_layout=True)
    F = np.array([r["F"] for r in rows])
    th = np.array([r["theta_deg"] for r in rows])
    de = np.array([r["delta"] for r in rows])
    lim = [0.5 * F.min(), 2 * F.max()]
    ax.plot(lim, lim, "k-", lw=1, label="$C_Y^{cr} = F$ (level 0)")
    marks = {1: ("s", "level 1"), 2: ("^", "level 2"), 3: ("o", "level 3")}
    sc = None
    for lv, (m, label) in marks.items():
        C = np.array([r[f"C_{lv}"] for r in rows], dtype=float)
        sc = ax.scatter(
            F,
            C,
            c=th,
            marker=m,
            cmap="viridis",
            vmin=25,
            vmax=90,
            s=28,
            label=label,
            edgecolors="k",
            linewidths=0.3,
        )
    fig.colorbar(sc, ax=ax, label=r"$\theta$ (deg)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(r"$F(\theta, \delta, h/R)$, eq. 3 (derived constant, c = 0.20)")
    ax.set_ylabel(r"$C_Y^{cr}$")
    ax.legend(fontsize=8, loc="upper left")
    ins = ax.inset_axes([0.62, 0.08, 0.35, 0.35])
    C3 = np.array([r["C_3"] for r in rows], dtype=float)
    ins.scatter(F, C3, c=de, cmap="plasma", vmin=0.1, vmax=0.95, s=10)
    ins.plot(lim, lim, "k-", lw=0.8)
    ins.set_xscale("log")
    ins.set_yscale("log")
    ins.set_title(r"level 3, colour: $\delta$", fontsize=7)
    ins.tick_params(labelsize=6)
    for lv, m in ((2, "^"), (3, "o")):
        dpm = np.array([r[f"dp_mean_{lv}"] or np.nan for r in rows], dtype=float)
        dpw = np.array([r[f"dp_w_{lv}"] or np.nan for r in rows], dtype=float)
        bx.scatter(
            dpw,
            dpm,
            c=th,
            marker=m,
            cmap="viridis",
            vmin=25,
            vmax=90,
            s=28,
            edgecolors="k",
            linewidths=0.3,
            label=f"level {lv}",
        )
    good = np.isfinite([r["dp_w_3"] or np.nan for r in rows])
    if good.any():
        v = np.array([r["dp_w_3"] for r, g in zip(rows, good, strict=True) if g], dtype=float)
        bx.plot(
            [v.min() / 2, v.max() * 2],
            [v.min() / 2, v.max() * 2],
            "r-",
            lw=1,
            label=r"$\Delta p = \Delta p_W$",
        )
    bx.set_xscale("log")
    bx.set_yscale("log")
    bx.set_xlabel(r"$\Delta p_W$ at the threshold flow rate (Pa)")
    bx.set_ylabel(r"mean pressure drop at snapping, $D / \pi R_p^2$ (Pa)")
    bx.set_title("Fig. S2a: coupled shells at the threshold", fontsize=10)
    bx.legend(fontsize=8)
    # accuracy against cost: each case's deviation from level 3 and its wall time
    for lv, m in ((0, "x"), (1, "s"), (2, "^")):
        ok = [r for r in rows if not r[f"error_{lv}"] and not r["error_3"]]
        dev = np.array([abs(float(r[f"C_{lv}"]) / float(r["C_3"]) - 1) for r in ok])
        sec = np.array([float(r[f"seconds_{lv}"]) for r in ok])
        cx.scatter(np.maximum(sec, 1e-5), dev, marker=m, s=18, label=f"level {lv}", alpha=0.7)
    sec3 = np.array([float(r["seconds_3"]) for r in rows if not r["error_3"]])
    cx.axvline(np.median(sec3), color="C3", ls="--", label="level 3 (the reference), median")
    cx.set_xscale("log")
    cx.set_yscale("log")
    cx.set_xlabel("wall time of the level, s (2 workers on 2 cores)")
    cx.set_ylabel(r"$|C_Y^{cr} / C_Y^{cr}(\mathrm{level\ 3}) - 1|$")
    cx.set_title("accuracy against cost, per case", fontsize=10)
    cx.legend(fontsize=8)
    fig.savefig(out / "fig4.png", dpi=150)
    plt.close(fig)
    print(f"wrote {out / 'fig4.png'}")


if __name__ == "__main__":
    main()

"""The snapping threshold with the valve's inner tube: open tube against valve (issue 14, 2).

The paper claims its valve shells snap where the open-tube theory says "despite the
internal channel placed downstream" (Fig. 4's stars). skfsi meshes the inner tube at
levels 2 and 3 (``FlowDomain`` of a scene with ``--xi``): the tube runs from its lip,
by default the mirror image of the undeformed rim (the paper's SI), to the outlet, and
the flow that enters it must pass the window between the rim and the lip.

1. The effect on the rigid cap (``rigid.csv``): the Fig. 1c cap's drag with and without
   the inner tube (xi = delta = 0.6), on graded meshes of size 1, 0.71, 0.5 and the
   structured block mesh, for tube lengths L = 5-40 Rc; the inner tube's share of the
   flow against Poiseuille's conductance ratio; the pressure in the annulus and in the
   inner tube just past the lip (the window's drop that loads the cap).
2. The coupled thresholds, open against valve, levels 2 and 3 (``valve_threshold.csv``,
   a sweep: records in ``results/sweeps/valve_threshold``): the Fig. 1c shell with
   xi = delta, the paper's two valve shells (the corrected Rc of ``fig4.py``); a sweep
   of the lip gap (0.5-3 times the default, and 40 mm) and of L (2.5-40 Rc) for Fig. 1c.
3. Mesh convergence of the valve thresholds (``valve_mesh.csv``): sizes 1, 0.71, 0.5.

``--quick``: part 1 at size 1 and L = 10, part 2 for Fig. 1c at level 2 with two
gaps (the default and x0.75, in this process unless ``--workers`` says otherwise; it
fails if the threshold does not fall as the lip nears), no part 3.
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from dataclasses import replace

import numpy as np
from _common import machine, pyplot, run_sweep, sweep_parser, write_csv
from scipy.integrate import trapezoid  # numpy < 2 has no np.trapezoid

from skfsi import InnerTube, fig1c_scene
from skfsi.coupling import CouplingOptions, predict_threshold
from skfsi.flow import FlowDomain, solve_stokes
from skfsi.geometry import cap
from skfsi.mesh import GradedSpec, MeshSpec

FIG1C = {"R-mm": 15.0, "h-mm": 0.23, "theta-deg": 30.0, "Rc-mm": 12.5, "E-MPa": 1.1, "nu": 0.5}
#: fig4.py's valve shells: R sin(theta) = xi Rc fixes Rc (23.6 and 22.0 mm)
VALVES = [
    (
        f"valve shell theta {th:g} deg",
        {
            "R-mm": 22.5,
            "h-mm": h,
            "theta-deg": th,
            "Rc-mm": 22.5 * math.sin(math.radians(th)) / xi,
            "E-MPa": 1.1,
            "nu": 0.5,
        },
        xi,
    )
    for h, th, xi in ((0.267, 53.0, 0.76), (0.273, 63.0, 0.91))
]
#: the default gap: twice the cap's depth (the lip at the mirror image of the rim)
GAP_FACTORS = (0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0)
L_OVER_RC = (2.5, 5.0, 10.0, 20.0, 40.0)


def default_gap_mm(row: dict) -> float:
    R, th = row["R-mm"], math.radians(row["theta-deg"])
    return 2.0 * R * (1.0 - math.cos(th))


def rigid(quick: bool) -> list[dict]:
    """Part 1: the rigid Fig. 1c cap, open against valve."""
    R = 15.0 / 12.5
    th = math.radians(30.0)
    depth, xi = R * (1 - math.cos(th)), R * math.sin(th)
    curve = cap(R, th)
    specs = [("graded", 1.0, GradedSpec())]
    if not quick:
        specs += [
            ("graded", 0.71, GradedSpec(size=0.71)),
            ("graded", 0.5, GradedSpec(size=0.5)),
            ("structured", 1.0, MeshSpec()),
        ]
    lengths = (10.0,) if quick else (5.0, 10.0, 20.0, 40.0)
    A = 1 - xi**4 - (1 - xi**2) ** 2 / math.log(1 / xi)
    rows = []
    for kind, size, spec in specs:
        t0 = time.perf_counter()
        open_ = solve_stokes(FlowDomain(None, spec).mesh(curve))
        for L in lengths:
            if (kind == "structured" or size < 0.7) and L > 10.0:
                continue  # the long tubes on the finest meshes: 1e5-2e5 dofs, minutes
            sol = solve_stokes(FlowDomain.valve(xi, depth, L, spec).mesh(curve))
            # the inner tube's share of the flow, two Rc past the lip (developed there)
            bx, ix = sol.basis_u.split_bases()[0], sol.basis_u.split_indices()[0]
            r = np.linspace(1e-6, 1 - 1e-6, 4001)
            x = depth + min(2.0, 0.5 * L)
            ux = bx.probes(np.vstack([np.full_like(r, x), r])) @ sol.u[ix]
            q_in = trapezoid(np.where(r < xi, ux * r, 0.0), r) / trapezoid(ux * r, r)
            p = sol.basis_p.probes(np.array([[depth + 0.3, depth + 0.3], [0.0, 0.8]])) @ sol.p
            rows.append(
                dict(
                    mesh=kind,
                    size=size,
                    L_over_Rc=L,
                    drag_open=open_.drag,
                    drag_valve=sol.drag,
                    ratio=sol.drag / open_.drag,
                    inner_flow_share=q_in,
                    poiseuille_share=xi**4 / (xi**4 + A),
                    p_annulus_past_lip=p[1],
                    p_inner_past_lip=p[0],
                    window_drop=p[1] - p[0],
                    dofs=sol.dofs,
                    seconds=time.perf_counter() - t0,
                )
            )
            print(
                f"rigid {kind} size {size:g} L {L:g}: drag {open_.drag:.5f} -> {sol.drag:.5f} "
                f"(x{sol.drag / open_.drag:.4f}), inner share {q_in:.4f} (Poiseuille "
                f"{xi**4 / (xi**4 + A):.4f}), window drop {p[1] - p[0]:.2f}",
                flush=True,
            )
    return rows


def scenes(quick: bool) -> list[tuple[str, dict]]:
    """Part 2's cases: ``(label, grid row)``; the open tube has no xi."""
    Rc = FIG1C["Rc-mm"]
    gap0 = default_gap_mm(FIG1C)
    cases = [("Fig. 1c open", FIG1C), ("Fig. 1c valve", {**FIG1C, "xi": 0.6})]
    factors = (0.75,) if quick else tuple(f for f in GAP_FACTORS if f != 1.0)
    cases += [(f"Fig. 1c gap x{f:g}", {**FIG1C, "xi": 0.6, "gap-mm": f * gap0}) for f in factors]
    if quick:
        return cases
    cases.append(("Fig. 1c gap 40 mm", {**FIG1C, "xi": 0.6, "gap-mm": 40.0}))
    cases += [
        (f"Fig. 1c L {L:g} Rc", {**FIG1C, "xi": 0.6, "L-mm": L * Rc})
        for L in L_OVER_RC
        if L != 10.0
    ]
    for label, row, xi in VALVES:
        cases += [(f"{label} open", row), (f"{label} valve", {**row, "xi": xi})]
    return cases


def thresholds(args) -> list[dict]:
    levels = (2,) if args.quick else (2, 3)
    cases = scenes(args.quick)
    # quick: in this process (the pool's start and numba loads were ~8 of its 24 s)
    workers = 0 if args.quick and args.workers == 2 else args.workers
    pairs = run_sweep("valve_threshold", [row for _, row in cases], levels, args.out, workers)
    out = []
    open_q: dict[tuple, float] = {}
    for k, (label, row) in enumerate(cases):
        for j, lv in enumerate(levels):
            case, rec = pairs[k * len(levels) + j]
            res = (rec or {}).get("result") or {}
            err = (rec or {}).get("error") or {}
            key = (row["theta-deg"], row["Rc-mm"], lv)
            q = res.get("Q_cr_ml_min", math.nan)
            if "xi" not in row:
                open_q[key] = q
            gap = row.get("gap-mm", default_gap_mm(row)) if "xi" in row else math.nan
            out.append(
                dict(
                    case=label,
                    theta_deg=row["theta-deg"],
                    Rc_mm=row["Rc-mm"],
                    xi=row.get("xi", ""),
                    gap_mm=gap,
                    gap_over_default=gap / default_gap_mm(row) if "xi" in row else "",
                    L_over_Rc=row.get("L-mm", 10.0 * row["Rc-mm"]) / row["Rc-mm"]
                    if "xi" in row
                    else "",
                    level=lv,
                    Q_cr_ml_min=q,
                    Q_open_ml_min=open_q.get(key, math.nan),
                    ratio_to_open=q / open_q.get(key, math.nan),
                    w_cr_over_R=res.get("w_cr_over_R", ""),
                    rim_reaches_lip=res.get("rim_reaches_lip", ""),
                    lip_gap_mm=(res.get("lip_gap") or math.nan) * 1e3,
                    solves=res.get("iterations", ""),
                    seconds=res.get("seconds", ""),
                    error=f"{err.get('type', '')}: {err.get('message', '')}"[:200] if err else "",
                )
            )
            q0 = open_q.get(key, math.nan)
            print(
                f"{label:32s} level {lv}: Q_cr {q:8.3f} mL/min (open {q0:.3f}, x{q / q0:.4f}), "
                f"rim reaches lip: {res.get('rim_reaches_lip')}",
                flush=True,
            )
    return out


def mesh_convergence() -> list[dict]:
    """Part 3: the valve thresholds on refined meshes (in this process)."""
    rows = []
    cases = [("Fig. 1c valve", fig1c_scene(), 0.6, (1.0, 0.71, 0.5))]
    for label, row, xi in VALVES:
        from skfsi.scene import Channel, Flow, Fluid, Scene, Shell

        ch = Channel.from_lab(row["Rc-mm"])
        sh = Shell.from_lab(row["R-mm"], row["h-mm"], row["theta-deg"], row["E-MPa"], row["nu"])
        cases.append((label, Scene(sh, ch, Fluid(), Flow.from_lab(100.0, ch)), xi, (1.0, 0.71)))
    for label, sc, xi, sizes in cases:
        valve = replace(sc, inner_tube=InnerTube.from_xi(xi, sc.channel, 10 * sc.channel.Rc))
        for lv in (2, 3):
            for size in sizes:
                t0 = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    th = predict_threshold(
                        valve, lv, options=CouplingOptions(mesh=GradedSpec(size=size))
                    )
                rows.append(
                    dict(
                        case=label,
                        level=lv,
                        size=size,
                        Q_cr_ml_min=th.Q_cr_ml_min,
                        w_cr_over_R=th.w_cr_over_R,
                        rim_reaches_lip=th.rim_reaches_lip,
                        solves=th.iterations,
                        seconds=time.perf_counter() - t0,
                    )
                )
                print(f"mesh {label} level {lv} size {size}: {th.Q_cr_ml_min:.5f}", flush=True)
    for r in rows:
        finest = min((x for x in rows if x["case"] == r["case"] and x["level"] == r["level"]),
                     key=lambda x: x["size"])  # fmt: skip
        r["rel_to_finest"] = r["Q_cr_ml_min"] / finest["Q_cr_ml_min"] - 1.0
    return rows


def plot(rows: list[dict], out) -> None:
    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for lv, c in ((2, "C1"), (3, "C3")):
        sel = [r for r in rows if r["level"] == lv and r["case"].startswith("Fig. 1c")]
        opn = [r for r in sel if r["case"] == "Fig. 1c open"]
        if not opn:
            continue
        q_open = opn[0]["Q_cr_ml_min"]
        gaps = sorted(
            (r for r in sel if r["xi"] != "" and r["L_over_Rc"] == 10.0 and r["gap_over_default"]),
            key=lambda r: r["gap_over_default"],
        )
        ax.plot([r["gap_over_default"] for r in gaps], [r["Q_cr_ml_min"] for r in gaps],
                "o-", color=c, label=f"level {lv}, valve")  # fmt: skip
        ax.axhline(q_open, color=c, ls="--", lw=1, label=f"level {lv}, open tube")
        for r in gaps:
            if r["rim_reaches_lip"] is True or r["rim_reaches_lip"] == "True":
                ax.plot(r["gap_over_default"], r["Q_cr_ml_min"], "kx", ms=9)
        Ls = sorted(
            (r for r in sel if r["xi"] != "" and r["gap_over_default"] == 1.0),
            key=lambda r: r["L_over_Rc"],
        )
        bx.plot([r["L_over_Rc"] for r in Ls], [r["Q_cr_ml_min"] for r in Ls], "o-", color=c,
                label=f"level {lv}, valve")  # fmt: skip
        bx.axhline(q_open, color=c, ls="--", lw=1, label=f"level {lv}, open tube")
    ax.set_xscale("log")
    ax.set_xlabel("lip gap / default (the default: the rim's mirror image, 4.02 mm)")
    ax.set_ylabel("Q_cr (mL/min)")
    ax.set_title("Fig. 1c shell, xi = delta = 0.6, L = 10 Rc (x: rim reaches the lip)", fontsize=9)
    ax.legend(fontsize=8)
    bx.set_xscale("log")
    bx.set_xlabel("inner tube length L / Rc")
    bx.set_ylabel("Q_cr (mL/min)")
    bx.set_title("the default gap", fontsize=9)
    bx.legend(fontsize=8)
    fig.savefig(out / "valve_threshold.png", dpi=130)
    print(f"wrote {out / 'valve_threshold.png'}")


def main() -> int:
    args = sweep_parser(__doc__.splitlines()[0]).parse_args()
    t0 = time.perf_counter()
    print(f"machine: {machine()}")
    write_csv(args.out / "valve_rigid.csv", rigid(args.quick))
    rows = thresholds(args)
    write_csv(args.out / "valve_threshold.csv", rows)
    plot(rows, args.out)
    if not args.quick:
        write_csv(args.out / "valve_mesh.csv", mesh_convergence())
    print(f"valve_threshold: {time.perf_counter() - t0:.1f} s")
    failed = [r for r in rows if r["error"]]
    # the gap's trend at level 2: the valve below the open tube, a nearer lip lower still
    q = {r["case"]: r["Q_cr_ml_min"] for r in rows if r["level"] == 2}
    trend = q["Fig. 1c gap x0.75"] < q["Fig. 1c valve"] < q["Fig. 1c open"]
    return 1 if (failed or not trend) and args.quick else 0


if __name__ == "__main__":
    sys.exit(main())

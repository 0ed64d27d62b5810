"""The threshold along the path the shell takes over the Fig. 4 grid, at levels 2 and 3.

The coupled counterpart of ``ovalised_map.py`` (issue 21, 4): the Fig. 4 grid's 16
bistable caps (``_common.coupled_grid``: theta 25-90 deg, R/h 33-100, R 15 mm, E 1.1 MPa,
nu 0.5) at one confinement, delta = 0.7 (Rc = R sin(theta) / 0.7, as
``coupled_ovalised.py``), through :func:`skfsi.coupling.predict_threshold` with
``axisymmetric=False`` at levels 2 (pressure) and 3 (pressure and shear): the
axisymmetric fold (``axisymmetric_Q_cr_ml_min``), the threshold along the real path
(``Q_cr_ml_min``: the coupled ovalised branch's snap where a wave number crosses first,
its m = 0 part coupled to the flow, :mod:`skfsi.coupling.ovalised`), their ratio, the
first crossing, the snap's wave number and end, ``snap_flow_shift`` (the load the flow's
response to the m = n part, included in the threshold, adds at the snap's w), the same
branch without the response (:func:`held`: ``held_Q_cr_ml_min``, ``flow_effect`` = Q_cr /
held - 1, ``first_order_shift`` the earlier first-order estimate at its snap,
``cost_ratio`` of the branch's seconds with and without), the CPU seconds and the load.
A case that raises is kept as a record (its ``snap_end`` says ``failed:`` and why). The
shallowness
``lambda = [12 (1 - nu^2)]^(1/4) theta sqrt(R/h)``.

Writes ``ovalised_map_coupled.csv`` (rewritten as each case finishes, so a stopped run
keeps its finished rows) and ``ovalised_map_coupled.png``: the real threshold over the
fold against lambda at levels 1 (read from ``ovalised_map.csv``, uniform pressure),
2 and 3.

    python ovalised_map_coupled.py [--quick] [--out DIR] [--workers N] [--levels 2 3] [--plot]
    python ovalised_map_coupled.py --class-response 45:50:2 60:33:2 60:50:3 75:33:3 90:33:2

``--class-response``: the caps named on the ``--quick`` meshes, each also with the watched
classes' tangents carrying the flow's response of their wave numbers
(:func:`class_response`); writes ``ovalised_map_class.csv``.

``--quick``: two caps (35 deg R/h 33, nothing crosses; 45 deg R/h 50, n = 2) at level 2 on
coarse meshes (16 shell elements, the flow mesh at size 2), checked (:func:`check_quick`).
"""

from __future__ import annotations

import csv
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from _common import RESULTS, coupled_grid, machine, pyplot, sweep_parser, write_csv

DELTA = 0.7
QUICK = ((35.0, 33.0), (45.0, 50.0))
NU = 0.5


def shallowness(theta_deg: float, R_over_h: float, nu: float = NU) -> float:
    """lambda = [12 (1 - nu^2)]^(1/4) theta sqrt(R/h)."""
    return (12 * (1 - nu**2)) ** 0.25 * math.radians(theta_deg) * math.sqrt(R_over_h)


def caps(quick: bool) -> list[dict]:
    """The grid's rows at delta = 0.7 (lab units), one per (theta, R/h)."""
    rows = []
    for r in coupled_grid(False):
        th = math.radians(r["theta-deg"])
        if abs(r["R-mm"] * math.sin(th) / r["Rc-mm"] - DELTA) > 1e-9:
            continue
        Rh = round(r["R-mm"] / r["h-mm"], 6)
        if quick and (r["theta-deg"], Rh) not in QUICK:
            continue
        rows.append(r)
    return rows


def coarse():
    """``(elements, options)`` of ``--quick``: 16 shell elements, the flow mesh at size 2."""
    from skfsi.coupling import CouplingOptions
    from skfsi.mesh import GradedSpec

    return 16, CouplingOptions(mesh=GradedSpec(size=2.0))


def _fresh_problem(scene, level: int, elements, options):
    """A fresh coupled problem of the scene at the level (its own flow mesh and history)
    and its options."""
    from skfsi.coupling.coupled import CoupledCap
    from skfsi.coupling.levels import coupled_setup
    from skfsi.shell import CapModel

    opts, domain = coupled_setup(scene, level, options)
    model = CapModel.from_shell(scene.shell, elements)
    return CoupledCap(model, scene.scales.R_over_Rc, opts, domain), opts


def held(scene, level: int, th, elements=None, options=None) -> dict:
    """The same coupled ovalised branch with the flow's response to its m = n part left
    out (``coupled_branch_snap(flow_response=False)``, on a fresh coupled problem: the
    flow meshes' history differs from the threshold's, by ~5e-5 in the load), from the
    threshold's harmonic check: its load, its end, today's first-order estimate of the
    response's shift at its snap (``first_order_shift``, the held tangent's left null
    vector) and its seconds (against ``snap_seconds``, the branch with the response)."""
    from skfsi.coupling.ovalised import coupled_branch_snap, flow_response_shift

    S = scene.scales
    problem, opts = _fresh_problem(scene, level, elements, options)
    t0 = time.perf_counter()
    f = coupled_branch_snap(problem, th.harmonic, flow_response=False)
    seconds = time.perf_counter() - t0
    est = None
    if f.q is not None:
        est = flow_response_shift(f, S.R_over_Rc, opts.shear)["dlam_over_lam"]
    q = S.Q_ml_min(S.umax_from_lam(f.lam))
    return dict(held_Q_cr_ml_min=q, flow_effect=th.Q_cr_ml_min / q - 1.0,
                held_snap_end=f.end, first_order_shift=est, held_snap_seconds=seconds,
                cost_ratio=th.snap_seconds / seconds)  # fmt: skip


def class_response(scene, level: int, th, elements=None, options=None) -> dict:
    """The same coupled ovalised branch with the watched classes' tangents carrying the
    flow's response of their wave numbers too (``coupled_branch_snap(class_response=True)``,
    on a fresh coupled problem): its load, ``class_effect`` = its Q over the threshold's
    - 1, its end, its seconds and the flow stiffnesses' (``class_flow_seconds``: the
    classes' ``A_m``), and ``unstable_at_start``: the watched classes whose determinant's
    sign at the predictor's first state differs from the unloaded shell's (unstable there
    already: the axisymmetric path crossed in them before the branch's bifurcation)."""
    import numpy as np

    from skfsi.coupling.ovalised import coupled_branch_snap

    S = scene.scales
    problem, _ = _fresh_problem(scene, level, elements, options)
    t0 = time.perf_counter()
    f = coupled_branch_snap(problem, th.harmonic, class_response=True)
    seconds = time.perf_counter() - t0
    p, s0 = f.branch.problem, f.branch.states[0]
    zero = np.zeros_like(s0.q)
    bad = [c.name.split(" m = ")[0] for c in p.watched_classes
           if p.class_sign(s0.q, s0.lam, c) != p.class_sign(zero, 0.0, c)]  # fmt: skip
    q = S.Q_ml_min(S.umax_from_lam(f.lam))
    return dict(class_Q_cr_ml_min=q, class_effect=q / th.Q_cr_ml_min - 1.0,
                class_snap_end=f.end, class_snap_seconds=seconds,
                class_flow_seconds=f.response.class_seconds if f.response else None,
                unstable_at_start=" ".join(bad))  # fmt: skip


def case(
    lab: dict, level: int, quick: bool = False, with_held: bool = True, classes: bool = False
) -> dict:
    """One cap at one level: the fold, the real threshold and how its branch ended
    (``quick``: on the :func:`coarse` meshes; ``with_held``: and :func:`held`;
    ``classes``: and :func:`class_response`)."""
    import warnings

    from skfsi.coupling import predict_threshold
    from skfsi.scene import Scene

    theta_deg, R_over_h = lab["theta-deg"], round(lab["R-mm"] / lab["h-mm"], 6)
    base = dict(
        theta_deg=theta_deg,
        R_over_h=R_over_h,
        delta=DELTA,
        level=level,
        shallowness=shallowness(theta_deg, R_over_h),
    )
    load = os.getloadavg()[0]
    elements, options = coarse() if quick else (None, None)
    c0 = time.process_time()
    try:
        scene = Scene.from_lab(lab)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            th = predict_threshold(scene, level, axisymmetric=False, elements=elements,
                                   options=options)  # fmt: skip
    except Exception as exc:  # a failure is a record, not a dropped case
        return {
            **base,
            "snap_end": f"failed: {type(exc).__name__}: {exc}"[:400],
            "cpu_seconds": time.process_time() - c0,
            "load_1min": load,
            "machine": machine(),
        }
    cpu = time.process_time() - c0
    extra = {}
    if with_held and th.snap_n and th.snap_flow_shift is not None:  # the ovalised snap
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                extra = held(scene, level, th, elements, options)
        except Exception as exc:  # a record, not a dropped case
            extra = {"held_snap_end": f"failed: {type(exc).__name__}: {exc}"[:400]}
    if classes and th.snap_n and th.snap_flow_shift is not None:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                extra.update(class_response(scene, level, th, elements, options))
        except Exception as exc:  # a record, not a dropped case
            extra["class_snap_end"] = f"failed: {type(exc).__name__}: {exc}"[:400]
    return dict(
        **base,
        Q_cr_ml_min=th.Q_cr_ml_min,
        axisymmetric_Q_cr_ml_min=th.axisymmetric_Q_cr_ml_min,
        snap_over_fold=th.Q_cr_ml_min / th.axisymmetric_Q_cr_ml_min,
        asymmetric_n=th.asymmetric_n,
        asymmetric_Q_cr_ml_min=th.asymmetric_Q_cr_ml_min,
        asymmetric_Q_over_Q_cr=th.asymmetric_Q_over_Q_cr,
        snap_n=th.snap_n,
        snap_end=th.snap_end,
        snap_flow_shift=th.snap_flow_shift,
        **extra,
        flow_solves=th.iterations,
        seconds=th.seconds,
        snap_seconds=th.snap_seconds,
        cpu_seconds=cpu,
        load_1min=load,
        warnings=" | ".join(w[:160] for w in th.warnings),
        machine=machine(),
    )


def _key(r: dict) -> tuple:
    return (int(r["level"]), float(r["theta_deg"]), float(r["R_over_h"]))


def followed(r: dict) -> bool:
    """Did the row's threshold follow an ovalised branch (the rows the flow's response to
    the m = n part changes: not where nothing crosses, nor b < 0, the snap the crossing)?"""
    return str(r["snap_end"]).startswith(("limit point", "secondary bifurcation"))


def held_from(r: dict, old: list[dict]) -> dict:
    """``r`` with the held branch's columns from ``old``'s row of the same case (a run of
    this script without the flow's response, e.g. at commit a84acde: its ``Q_cr_ml_min``
    and ``snap_flow_shift``, then the first-order estimate; ``cost_ratio``: the whole
    threshold's CPU seconds over that run's, at another load)."""
    o = next((o for o in old if _key(o) == _key(r)), None)
    if o is None or not r.get("Q_cr_ml_min") or not followed(r):
        return r
    q = float(o["Q_cr_ml_min"])
    return {**r, "held_Q_cr_ml_min": q, "flow_effect": r["Q_cr_ml_min"] / q - 1.0,
            "held_snap_end": o["snap_end"], "first_order_shift": float(o["snap_flow_shift"]),
            "cost_ratio": r["cpu_seconds"] / float(o["cpu_seconds"])}  # fmt: skip


def run(
    cases: list[tuple[dict, int]], workers: int, path: Path, quick: bool, kept=(), old=None
) -> list[dict]:
    """The cases in ``workers`` processes; the CSV (with the rows ``kept``) rewritten after
    each one finishes. ``old``: the rows of a run without the flow's response (the held
    branch's columns from them, :func:`held_from`), instead of :func:`held`."""
    rows: list[dict] = list(kept)

    def done(r: dict) -> None:
        if old is not None:
            r = held_from(r, old)
        rows.append(r)
        rows.sort(key=_key)
        write_csv(path, rows)
        end = r["snap_end"]
        ratio = r.get("snap_over_fold")
        ratio = "" if ratio is None else f"{ratio:.4f}"
        print(f"L{r['level']} theta {r['theta_deg']:4.0f} R/h {r['R_over_h']:5.0f} lambda "
              f"{r['shallowness']:5.2f}: real/fold {ratio} (n {r.get('snap_n')}, {end}) "
              f"{r['cpu_seconds']:.1f} s CPU, load {r['load_1min']:.1f}", flush=True)  # fmt: skip

    if workers > 0:
        with ProcessPoolExecutor(workers) as pool:
            futures = [pool.submit(case, lab, lv, quick, old is None) for lab, lv in cases]
            for f in as_completed(futures):
                done(f.result())
    else:
        for lab, lv in cases:
            done(case(lab, lv, quick, old is None))
    return rows


def _read(path: Path) -> list[dict]:
    """The rows of a map CSV: ``(lambda, real / fold, failed)`` per level."""
    with open(path) as f:
        rows = list(csv.DictReader(f))
    out = []
    for r in rows:
        if not r.get("snap_over_fold") or not r.get("shallowness"):
            continue  # raised before a threshold: no ratio to draw
        out.append(
            dict(
                level=int(r.get("level") or 1),
                lam=float(r["shallowness"]),
                ratio=float(r["snap_over_fold"]),
                failed=r["snap_end"].startswith("failed"),
            )
        )
    return out


def figure(coupled: Path, level1: Path, out: Path) -> None:
    """real / fold against lambda: level 1 from ``level1`` (if there), 2 and 3 from
    ``coupled``; hollow: the ovalised branch failed, the fold is what the library gives."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    rows = (_read(level1) if level1.exists() else []) + _read(coupled)
    style = {1: ("o", "-", "C0", "1: uniform pressure"), 2: ("s", "--", "C1", "2: pressure"),
             3: ("^", "-.", "C2", "3: pressure + shear")}  # fmt: skip
    for lv in sorted({r["level"] for r in rows}):
        m, ls, c, label = style.get(lv, ("x", ":", "k", str(lv)))
        rs = sorted((r for r in rows if r["level"] == lv), key=lambda r: r["lam"])
        ok = [r for r in rs if not r["failed"]]
        ax.plot([r["lam"] for r in ok], [r["ratio"] for r in ok], ls, color=c, lw=0.8,
                marker=m, ms=4, label=f"level {label}")  # fmt: skip
        bad = [r for r in rs if r["failed"]]
        if bad:
            ax.plot([r["lam"] for r in bad], [r["ratio"] for r in bad], m, color=c, ms=6,
                    mfc="none")  # fmt: skip
    ax.axhline(1.0, color="k", lw=0.6)
    ax.set_xlabel(r"shallowness $\lambda = [12(1-\nu^2)]^{1/4}\,\theta\sqrt{R/h}$")
    ax.set_ylabel("real threshold / axisymmetric fold")
    ax.set_title(rf"Fig. 4 grid's 16 bistable caps (levels 2, 3 at $\delta$ = {DELTA}); "
                 "hollow: branch failed, the fold", fontsize=9)  # fmt: skip
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=150)
    print(f"wrote {out}")


#: ``--quick``: the load the flow's response adds at the 45 deg cap's snap (``snap_flow_shift``;
#: 7.3e-4 on the coarse meshes, 7.6e-4 on the default ones) against the full map's, relative;
#: and the held branch's snap against the response's (``flow_effect``, -5.3e-4 on the coarse
#: meshes): a limit point, so the two agree to second order in the response (~5e-7) but for
#: the flow meshes' history (the held branch's problem is another: ~1e-3 on the coarse
#: meshes, 5e-5 on the default ones at tol 1e-6)
QUICK_TOL = (0.3, 2e-3)


def _full_rows() -> list[dict]:
    with open(RESULTS / "ovalised_map_coupled.csv") as f:
        return list(csv.DictReader(f))


def check_quick(rows: list[dict]) -> None:
    """Exit 1 unless the quick caps give what the full map does: the 35 deg cap
    axisymmetric, the 45 deg cap n = 2 at a limit point, its response's effect measured
    two ways alike (:data:`QUICK_TOL`)."""
    by = {r["theta_deg"]: r for r in rows}
    bad = []
    if by[35.0].get("snap_n") != 0 or by[35.0].get("snap_over_fold") != 1.0:
        bad.append(f"35 deg: snap_n {by[35.0].get('snap_n')}, not the fold")
    r = by[45.0]
    if r.get("snap_n") != 2 or r.get("snap_end") != "limit point":
        bad.append(f"45 deg: snap_n {r.get('snap_n')}, {r.get('snap_end')}")
    else:
        full = [f for f in _full_rows() if (f["level"], f["theta_deg"], f["R_over_h"]) ==
                ("2", "45.0", "50.0")]  # fmt: skip
        ref = float(full[0]["snap_flow_shift"]) if full else math.nan
        if not abs(r["snap_flow_shift"] / ref - 1.0) < QUICK_TOL[0]:
            bad.append(f"45 deg: snap_flow_shift {r['snap_flow_shift']:.3e}, full map {ref:.3e}")
        if not abs(r["flow_effect"] - r["snap_flow_shift"]) < QUICK_TOL[1]:
            bad.append(f"45 deg: the response's effect {r['flow_effect']:.3e} against "
                       f"{r['snap_flow_shift']:.3e} at the snap's w")  # fmt: skip
    for b in bad:
        print(f"FAILED {b}")
    if bad:
        raise SystemExit(1)
    print(f"quick check passed: 45 deg effect {r['flow_effect']:.3e}, at the snap's w "
          f"{r['snap_flow_shift']:.3e}")  # fmt: skip


def classes_run(specs: list[str], path: Path) -> None:
    """``--class-response``: the caps ``THETA:RH:LEVEL`` on the :func:`coarse` meshes, one
    after the other, with :func:`class_response`; the CSV rewritten after each."""
    rows = []
    for spec in specs:
        theta, Rh, level = (float(x) for x in spec.split(":"))
        lab = next(r for r in caps(False) if r["theta-deg"] == theta
                   and round(r["R-mm"] / r["h-mm"], 6) == Rh)  # fmt: skip
        r = case(lab, int(level), quick=True, with_held=False, classes=True)
        rows.append(r)
        write_csv(path, rows)
        print(f"L{r['level']} theta {theta:g} R/h {Rh:g}: {r.get('snap_over_fold')} "
              f"({r['snap_end']}); with the classes' response {r.get('class_effect')} "
              f"({r.get('class_snap_end')}; unstable at start: {r.get('unstable_at_start')})",
              flush=True)  # fmt: skip


def main() -> None:
    p = sweep_parser(__doc__.splitlines()[0])
    p.add_argument("--levels", type=int, nargs="+", default=[2, 3], choices=(2, 3),
                   help="coupled levels (2 3; --quick: 2)")  # fmt: skip
    p.add_argument("--plot", action="store_true",
                   help="only redraw the figure from the CSV in --out")  # fmt: skip
    p.add_argument(
        "--update",
        action="store_true",
        help="recompute only the CSV's rows that followed an ovalised branch or failed "
        "(the others do not feel the flow's response to the m = n part)",
    )
    p.add_argument("--held-from", type=Path, default=None,
                   help="a CSV of this script without the flow's response: the held "
                        "branch's columns from it instead of computing it again")  # fmt: skip
    p.add_argument("--cases", nargs="+", default=None, metavar="THETA:RH:LEVEL",
                   help="with --update: only these of its rows")  # fmt: skip
    p.add_argument("--class-response", nargs="+", default=None, metavar="THETA:RH:LEVEL",
                   help="only these caps (e.g. 60:50:3) on the --quick meshes, each also "
                        "with the watched classes' tangents carrying the flow's response "
                        "(class_response; ovalised_map_class.csv)")  # fmt: skip
    a = p.parse_args()
    if a.class_response:
        classes_run(a.class_response, a.out / "ovalised_map_class.csv")
        return
    csv_path = a.out / "ovalised_map_coupled.csv"
    level1 = a.out / "ovalised_map.csv"
    if not level1.exists():
        level1 = RESULTS / "ovalised_map.csv"
    if a.plot:
        figure(csv_path, level1, a.out / "ovalised_map_coupled.png")
        return
    levels = [2] if a.quick else a.levels
    shells = caps(a.quick)
    # the deep caps first within each level: the longest cases start first
    cases = [(lab, lv) for lv in levels
             for lab in sorted(shells, key=lambda r: -shallowness(
                 r["theta-deg"], r["R-mm"] / r["h-mm"]))]  # fmt: skip
    kept = []
    if a.update:
        with open(csv_path) as f:
            prev = list(csv.DictReader(f))
        redo = {_key(r) for r in prev if followed(r) or str(r["snap_end"]).startswith("failed")}
        if a.cases:  # THETA:RH:LEVEL
            redo &= {(int(c.split(":")[2]), *(float(x) for x in c.split(":")[:2]))
                     for c in a.cases}  # fmt: skip
        kept = [r for r in prev if _key(r) not in redo]
        cases = [(lab, lv) for lab, lv in cases if (lv, lab["theta-deg"], round(
            lab["R-mm"] / lab["h-mm"], 6)) in redo]  # fmt: skip
    old = None
    if a.held_from is not None:
        with open(a.held_from) as f:
            old = list(csv.DictReader(f))
    t0 = time.perf_counter()
    rows = run(cases, a.workers, csv_path, a.quick, kept, old)
    print(f"{len(rows)} cases in {time.perf_counter() - t0:.0f} s wall")
    if a.quick:
        check_quick(rows)
    figure(csv_path, level1, a.out / "ovalised_map_coupled.png")


if __name__ == "__main__":
    main()

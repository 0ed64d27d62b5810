"""`skfsi design`: the valve engineer's inverse problem, the numbers the docs quote.

The acceptance design (Q = 50 mL/min, Rc = 12.5 mm, E = 1.1 MPa; theta 35 deg, in the
valve at level 3, the designer's rim overlap) and, in full mode, targets of 20 and
120 mL/min, a fixed theta = 25 deg, a level-2 design and one on a 0.5 mm lip wall, and
the 200 mL/min target, which the valve makes infeasible at theta 35 deg (its refusal is a
row too), and a deep cap (theta 55 deg) that ovalises before its fold, designed along the
path it takes (the default) and on the fold (``axisymmetric``; ``--real``: these two rows
alone, ``design_real.csv``). Each design's reported numbers are re-checked by independent
command-line runs on its shell, its keys passed back as flags at full precision:
``skfsi snap --level L --xi`` (the valve's closing flow rate, along the real path as the
design's, or both ``--axisymmetric``) and ``skfsi loop --level L --xi`` (the seal, S, the
lift-off, the reset). The closing flow rate must meet the target within 2 % and agree
with the independent runs within 0.5 %; the loop's numbers within 1e-4 (the same
computation from a fresh process: only the lab units' round trip differs). A design on
the fold is also run along the real path (``real_path_Q_cr_ml_min``: the deep cap's is
below the target, which the default corrects). One row each in ``design.csv``.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
import warnings

from _common import machine, parser, write_csv

from skfsi.design import DesignSpec, design_valve

KEYS = (
    "R_mm", "h_mm", "theta_deg", "delta", "rim_overlap", "level", "Q_cr_ml_min",
    "open_channel_Q_cr_ml_min", "Q_cr_level0_ml_min", "Q_cr_level1_ml_min",
    "Q_cr_level3_ml_min", "thin_margin", "Re_margin", "bistability", "bistability_margin",
    "Q_cr_h_minus_3pct_ml_min", "Q_cr_h_plus_3pct_ml_min", "seals", "seal_force_N",
    "seal_mode", "lift_Q_ml_min", "seal_margin", "S_bar", "S_bar_theory", "S_Pa_per_m",
    "stays_inverted", "reset_Q_ml_min", "reset_Q_level1_ml_min", "reset_w_over_R",
    "w_inverted_zero_over_R", "hysteresis_ml_min", "loop_flow_solves", "axisymmetric_holds",
    "asymmetric_n", "asymmetric_Q_cr_ml_min", "axisymmetric", "axisymmetric_Q_cr_ml_min",
    "snap_n", "snap_end",
)  # fmt: skip

#: The design's key and the loop's (``skfsi loop --json``) for the same number.
LOOP_KEYS = (
    ("seal_force_N", "seal_force_snap_N"),
    ("S_Pa_per_m", "S_Pa_per_m"),
    ("lift_Q_ml_min", "lift_Q_ml_min"),
    ("reset_Q_ml_min", "reset_Q_ml_min"),
    ("hysteresis_ml_min", "hysteresis_ml_min"),
    ("loop_snap_Q_ml_min", "snap_Q_ml_min"),
)

TARGET_TOL = 0.02  # the issue's: the closing flow rate within 2 % of the target
AGREE_TOL = 0.005  # snap and loop on the JSON's shell within 0.5 %
LOOP_TOL = 1e-4


def skfsi(*args: str) -> dict:
    """``skfsi ARGS --json`` in a fresh process: its JSON."""
    cmd = [sys.executable, "-m", "skfsi", *args, "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(args)}: {out.stderr.strip()}")
    return json.loads(out.stdout)


def shell_flags(v: dict) -> list[str]:
    """The design's shell, channel, material, fluid and valve as scene flags (repr: full
    precision)."""
    out = []
    for flag, key in (
        ("--R-mm", "R_mm"),
        ("--h-mm", "h_mm"),
        ("--theta-deg", "theta_deg"),
        ("--Rc-mm", "Rc_mm"),
        ("--E-MPa", "E_MPa"),
        ("--nu", "nu"),
        ("--mu", "mu"),
        ("--rho", "rho"),
        ("--xi", "xi"),
    ):
        out += [flag, repr(v[key])]
    return out


def recheck(v: dict) -> dict:
    """Independent `skfsi snap` and `skfsi loop` runs on the design's valve: their numbers
    and their relative differences from the design's."""
    scene = shell_flags(v)
    level = str(v["level"])
    # skfsi snap follows the real path by default, as the design does (--axisymmetric: both
    # on the fold)
    path = ["--axisymmetric"] if v["axisymmetric"] else []
    snap = skfsi("snap", *scene, "--level", level, *path)
    q_snap = snap["levels"][level]["Q_cr_ml_min"]
    seat = ["--contact", v["contact"], "--lip-mm", repr(v["lip_mm"])]
    loop = skfsi("loop", *scene, "--level", level, *seat)
    row = {"snap_Q_cr_ml_min": q_snap, "snap_vs_design": q_snap / v["Q_cr_ml_min"] - 1.0}
    if v["axisymmetric"]:
        real = skfsi("snap", *scene, "--level", level)["levels"][level]
        row |= {"real_path_Q_cr_ml_min": real["Q_cr_ml_min"], "real_path_snap_n": real["snap_n"]}
    row["loop_has_sealed_branch"] = "sealed" in loop["branch"]
    if loop.get("reset_Q_ml_min") is not None:
        # the valve's hysteresis: from its closing flow rate (skfsi snap's, along the real
        # path) to the loop's reset; the loop's own is from its axisymmetric snap (the fold)
        loop["hysteresis_ml_min"] = q_snap - loop["reset_Q_ml_min"]
    for mine, theirs in LOOP_KEYS:
        a, b = v[mine], loop.get(theirs)
        row[f"loop_{theirs}"] = b
        row[f"loop_vs_design_{mine}"] = None if a is None or b is None else b / a - 1.0
    row["loop_notes"] = " | ".join(loop["notes"])
    return row


def checks(spec, v: dict, again: dict) -> list[str]:
    """What a design and its re-check fail of the issue's acceptance (empty: passed)."""
    out = []
    miss = v["Q_cr_ml_min"] / spec.Q_ml_min - 1.0
    if not abs(miss) < TARGET_TOL:
        out.append(f"the valve closes {miss:+.2%} off the target")
    if not abs(again["snap_vs_design"]) < AGREE_TOL:
        out.append(f"skfsi snap differs by {again['snap_vs_design']:+.2e}")
    if not (v["seals"] and again["loop_has_sealed_branch"]):
        out.append("no sealed branch")
    for mine, _ in LOOP_KEYS:
        rel = again[f"loop_vs_design_{mine}"]
        if v[mine] is None and again[f"loop_{dict(LOOP_KEYS)[mine]}"] is None:
            continue  # neither has it (the reset not found): the same computation
        if rel is None or not abs(rel) < LOOP_TOL:
            out.append(f"{mine}: loop {again[f'loop_vs_design_{mine}']}")
    for key, ok in (
        ("seal_force_N", lambda x: x is not None and x > 0.0),
        ("S_Pa_per_m", lambda x: x is not None and x > 0.0),
        ("reset_Q_ml_min", lambda x: x is not None and x < 0.0),
    ):
        if not ok(v[key]) and not (key == "reset_Q_ml_min" and reset_unknown(v, spec)):
            out.append(f"{key} = {v[key]}")
    return out


def reset_unknown(v: dict, spec) -> bool:
    """A reset the loop did not find, said so (stays_inverted null and a warning), away
    from the acceptance target (which must have one): recorded, not failed."""
    return v["stays_inverted"] is None and spec.Q_ml_min != 50.0


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument(
        "--real",
        action="store_true",
        help="only the rows of a shell that ovalises (design_real.csv)",
    )
    args = p.parse_args()
    # a deep cap ovalises before its fold: designed along the path it takes (the default)
    # and on the fold (--axisymmetric), whose shell the real path then snaps below target
    real = [
        dict(Q_ml_min=50.0, theta_deg=55.0),
        dict(Q_ml_min=50.0, theta_deg=55.0, axisymmetric=True),
    ]
    targets = [] if args.real else [dict(Q_ml_min=50.0)]
    if args.real:
        targets += real
    elif not args.quick:
        targets += [
            dict(Q_ml_min=20.0),
            dict(Q_ml_min=120.0),
            dict(Q_ml_min=200.0),
            dict(Q_ml_min=50.0, theta_deg=25.0),  # infeasible in the valve: a refusal
            dict(Q_ml_min=20.0, theta_deg=25.0),
            dict(Q_ml_min=50.0, level=2),
            dict(Q_ml_min=50.0, lip=0.5e-3),
            *real,
        ]
    rows = []
    for t in targets:
        spec = DesignSpec.from_lab(Rc_mm=12.5, E_MPa=1.1, **t)
        t0, c0, load = time.perf_counter(), time.process_time(), os.getloadavg()[0]
        with warnings.catch_warnings(record=True) as said:
            warnings.simplefilter("always")
            try:
                d = design_valve(spec)
            except ValueError as exc:  # an infeasible target: a named refusal
                print(f"Q = {spec.Q_ml_min:5.0f} mL/min{' ' + str(t) if len(t) > 1 else ''}: {exc}")
                rows.append({"target_ml_min": spec.Q_ml_min, "refused": str(exc)})
                continue
        seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
        v = d.as_dict()
        t1 = time.perf_counter()
        again = recheck(v)
        recheck_seconds = time.perf_counter() - t1
        failed = checks(spec, v, again)
        row = {
            "target_ml_min": spec.Q_ml_min,
            "theta_fixed_deg": t.get("theta_deg", ""),
            "level_asked": t.get("level", ""),
            "axisymmetric_asked": t.get("axisymmetric", ""),
            "lip_mm": v["lip_mm"],
        }
        row |= {k: v[k] for k in KEYS}
        row |= {k: v["sensitivity"][k] for k in ("h", "R", "theta", "Rc")}
        row |= again
        row |= {"seconds": seconds, "cpu_seconds": cpu, "load_1min": load}
        row |= {"recheck_seconds": recheck_seconds}
        row["warnings"] = " | ".join(str(w.message) for w in said)
        row["failed"] = "; ".join(failed)
        rows.append(row)
        g = {
            k: ("-" if x is None else f"{x:.4g}")
            for k, x in v.items()
            if not isinstance(x, (dict, list, str))
        }
        print(
            f"Q = {spec.Q_ml_min:5.0f} mL/min{' ' + str(t) if len(t) > 1 else ''}: R = "
            f"{g['R_mm']} mm, h = {g['h_mm']} mm, theta = {g['theta_deg']} deg, delta "
            f"{g['delta']}; level {v['level']} in the valve {v['Q_cr_ml_min']:.3f} (n = "
            f"{v['snap_n']}, fold {v['axisymmetric_Q_cr_ml_min']:.3f}; snap "
            f"{again['snap_Q_cr_ml_min']:.3f}, open channel {g['open_channel_Q_cr_ml_min']}); "
            f"seal {g['seal_force_N']} N ({v['seal_mode']}), S {g['S_Pa_per_m']} Pa/m, lift-off "
            f"{g['lift_Q_ml_min']}, reset {g['reset_Q_ml_min']} mL/min; {seconds:.1f} s "
            f"({cpu:.1f} s CPU at load {load:.1f}; +{recheck_seconds:.1f} s re-check)"
            + (f"; FAILED: {row['failed']}" if failed else ""),
            flush=True,
        )
    write_csv(args.out / ("design_real.csv" if args.real else "design.csv"), rows)
    seconds = math.fsum(r.get("seconds", 0.0) for r in rows)
    print(f"machine: {machine()}; {seconds:.0f} s in all")
    bad = [f"{r['target_ml_min']:g} mL/min: {r['failed']}" for r in rows if r.get("failed")]
    assert not bad, bad


if __name__ == "__main__":
    main()

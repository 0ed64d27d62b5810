"""Helpers shared by the validation scripts: output folder, CSV, timing, arguments."""

from __future__ import annotations

import argparse
import csv
import os
import platform
import time
from pathlib import Path

RESULTS = Path(__file__).parent / "results"


def parser(description: str, cls=argparse.ArgumentParser) -> argparse.ArgumentParser:
    p = cls(description=description, allow_abbrev=False)
    p.add_argument("--quick", action="store_true", help="a reduced run for CI (seconds)")
    p.add_argument("--out", type=Path, default=RESULTS, help=f"output folder ({RESULTS})")
    return p


def write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        # every row's columns, in the order they first appear (rows may differ)
        w = csv.DictWriter(f, fieldnames=list(dict.fromkeys(k for r in rows for k in r)))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {path}")


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def machine() -> str:
    return (
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}"
    )


def timed(fn, *args, repeat: int = 5, **kw):
    """Median wall time of ``repeat`` calls and the last result."""
    ts = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn(*args, **kw)
        ts.append(time.perf_counter() - t)
    ts.sort()
    return ts[len(ts) // 2], out


class _SweepParser(argparse.ArgumentParser):
    """``--workers`` defaults to 2, or to 0 with ``--quick``: a quick run's few cases cost
    less than two spawned workers' start (~2.5 s CPU each: imports and numba's cache);
    the pool itself is tested in tests/test_sweep.py."""

    def parse_known_args(self, args=None, namespace=None):
        ns, rest = super().parse_known_args(args, namespace)
        if getattr(ns, "workers", 0) is None:
            ns.workers = 0 if ns.quick else 2
        return ns, rest


def sweep_parser(description: str) -> argparse.ArgumentParser:
    """:func:`parser` with ``--workers`` for the scripts that run their cases as a sweep."""
    p = parser(description, _SweepParser)
    p.add_argument(
        "--workers", type=int, default=None, help="sweep processes (2, --quick 0: in this one)"
    )
    return p


def run_sweep(name: str, rows: list[dict], levels, out: Path, workers: int = 2, task=None):
    """The cases ``rows x levels`` through :mod:`skfsi.sweep`, in ``out/sweeps/<name>``.

    Resumable: a case with a record is not recomputed (a killed run resumes where it
    stopped), and scripts sharing ``name`` share the records. Returns ``[(case,
    record)]`` in the grid's order, the grid's cases only (the folder may hold others).
    Rows are grid rows in lab units (``theta-deg``, ``h-mm``, ``Rc-mm``, ...).
    """
    from skfsi.sweep import records, sweep

    folder = out / "sweeps" / name
    r = sweep(rows, levels, folder, workers=workers, task=task)  # progress: on a terminal
    print(f"sweep {name}: {r['message']} ({r['executor']}, {r['seconds']:.1f} s)", flush=True)
    return records(rows, levels, folder, task=task)


def coupled_grid(quick: bool) -> list[dict]:
    """The coupled shells of Fig. 4 and Fig. S2a as sweep rows (lab units).

    theta 25-90 deg, delta 0.1-0.95, R/h 33-100, bistable only (theta sqrt(R/h) > 3.4);
    R = 15 mm, E = 1.1 MPa, nu = 0.5, Rc = R sin(theta) / delta. ``--quick``: two shells.
    """
    import math

    if quick:
        cases = [(30.0, 0.6, 65.2), (45.0, 0.3, 50.0)]
    else:
        cases = [
            (theta, delta, R_over_h)
            for theta in (25.0, 35.0, 45.0, 60.0, 75.0, 90.0)
            for delta in (0.1, 0.4, 0.7, 0.95)
            for R_over_h in (33.0, 50.0, 100.0)
            if math.radians(theta) * math.sqrt(R_over_h) > 3.4
        ]
    R = 15.0
    return [
        {
            "R-mm": R,
            "h-mm": R / Rh,
            "theta-deg": th,
            "Rc-mm": R * math.sin(math.radians(th)) / d,
            "E-MPa": 1.1,
            "nu": 0.5,
        }
        for th, d, Rh in cases
    ]


def threshold_rows(pairs, levels=(0, 1, 2, 3)) -> list[dict]:
    """One row per scene from sweep ``(case, record)`` pairs of ``levels`` (in that order).

    Columns: ``theta_deg, delta, R_over_h, F`` (eq. 3's closed form) and per level
    ``C_<lv>`` (C_Y^cr), ``Q_ml_min_<lv>``, ``w_<lv>``, ``solves_<lv>``, ``dp_mean_<lv>``
    (drag / pi R_p^2 at the threshold, Pa), ``dp_w_<lv>`` (eq. 2 at the threshold's
    Umax, Pa), ``error_<lv>``, ``seconds_<lv>``. A failed case keeps its row, with
    ``C = nan`` and its error.
    """
    import math

    from skfsi import theory

    rows = []
    for i in range(0, len(pairs), len(levels)):
        si = pairs[i][0].si
        R_p = si["R"] * math.sin(si["theta"])
        delta = R_p / si["Rc"]
        row = dict(
            theta_deg=round(math.degrees(si["theta"]), 6),
            delta=round(delta, 6),
            R_over_h=round(si["R"] / si["h"], 6),
            F=theory.critical_cauchy(si["theta"], delta, si["h"] / si["R"]),
        )
        for (case, rec), lv in zip(pairs[i : i + len(levels)], levels, strict=True):
            assert case.level == lv and case.si == si
            res = (rec or {}).get("result") or {}
            err = (rec or {}).get("error") or ({} if rec else {"type": "missing", "message": ""})
            drag, Umax = res.get("drag_cr"), res.get("Umax_cr")
            row.update(
                {
                    f"C_{lv}": res.get("cauchy_cr", math.nan),
                    f"Q_ml_min_{lv}": res.get("Q_cr_ml_min", ""),
                    f"w_{lv}": res.get("w_cr_over_R", ""),
                    f"solves_{lv}": res.get("iterations", ""),
                    f"dp_mean_{lv}": "" if drag is None else drag / (math.pi * R_p**2),
                    f"dp_w_{lv}": ""
                    if drag is None
                    else theory.dp_w(si["mu"], Umax, R_p, min(delta, 0.99)),
                    f"error_{lv}": f"{err['type']}: {err['message']}"[:200] if err else "",
                    f"seconds_{lv}": res.get("seconds", (rec or {}).get("seconds", "")),
                }
            )
        rows.append(row)
    return rows


def fig1c_experiment() -> dict:
    """The Fig. 1c experiment: its scene, flow rate, measured C_Y and its uncertainty."""
    from skfsi import theory
    from skfsi.scene import fig1c_scene

    C, dC = theory.fig1c_cauchy()
    return dict(scene=fig1c_scene(), Q_ml_min=100.0, cauchy=C, cauchy_std=dC)

"""What `skfsi design` costs, warm: the wall and CPU time of a design and where it goes.

Three designs of the acceptance target (Q = 50 mL/min, Rc = 12.5 mm, E = 1.1 MPa):
``default`` (``skfsi design``: level 3 in the valve along the path the shell takes, the
valve's loop at level 3), ``level1`` (``--level 1 --reset-level 1``: the real path at
level 1) and ``level1_axisymmetric`` (``--level 1 --reset-level 1 --axisymmetric``: the
fold). Each is run once to warm up (numba, the flow's caches), then ``--repeat`` times
(median wall and CPU seconds; the 1-minute load beside it). Each run counts the
thresholds it evaluates (:func:`skfsi.coupling.predict_threshold` by level and by
fold / real path) and the valve's loops, the Stokes solves (``n_stokes``, of which the
loop's ``n_stokes_loop``: the loop takes over the design's threshold in its valve,
:func:`skfsi.coupling.coupled.keep_thresholds`, whose solves it does not repeat), and
records the designed ``h_mm``, ``Q_cr_ml_min`` (``bench_design.csv``).

``--quick`` (CI, <= 8 s warm): the level-1 fold design only, one timed run.

    python bench_design.py [--quick] [--repeat N] [--cases a,b] [--out DIR]
"""

from __future__ import annotations

import collections
import os
import statistics
import sys
import time
import warnings
from pathlib import Path

from _common import machine, parser, write_csv

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import skfsi.design.evaluate as evaluate  # noqa: E402
import skfsi.design.seal as seal  # noqa: E402
from skfsi.design import DesignSpec, design_valve  # noqa: E402
from skfsi.flow import StokesSolver  # noqa: E402

CASES = {
    "default": {},
    "level1": {"level": 1, "reset_level": 1},
    "level1_axisymmetric": {"level": 1, "reset_level": 1, "axisymmetric": True},
}


def load() -> float:
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except OSError:
        return float("nan")


class Counter:
    """Counts and times the design's thresholds and loops (wraps the names the design
    modules call)."""

    def __init__(self):
        self.n = collections.Counter()
        self.t = collections.Counter()
        self._orig = (evaluate.predict_threshold, seal.predict_loop)
        self._solve = StokesSolver.solve
        self._in_loop = False

    def __enter__(self):
        pt, pl = self._orig

        def threshold(scene, level, *a, axisymmetric=True, **kw):
            key = f"L{level}_{'fold' if axisymmetric else 'real'}"
            t0 = time.process_time()
            try:
                return pt(scene, level, *a, axisymmetric=axisymmetric, **kw)
            finally:
                self.n[key] += 1
                self.t[key] += time.process_time() - t0

        def loop(*a, **kw):
            t0 = time.process_time()
            self._in_loop = True
            try:
                return pl(*a, **kw)
            finally:
                self._in_loop = False
                self.n["loop"] += 1
                self.t["loop"] += time.process_time() - t0

        solve = self._solve

        def stokes(solver, *a, **kw):
            self.n["stokes"] += 1
            self.n["stokes_loop"] += self._in_loop
            return solve(solver, *a, **kw)

        evaluate.predict_threshold, seal.predict_loop = threshold, loop
        StokesSolver.solve = stokes
        return self

    def __exit__(self, *exc):
        evaluate.predict_threshold, seal.predict_loop = self._orig
        StokesSolver.solve = self._solve


def run(name: str, spec: DesignSpec) -> dict:
    with Counter() as c, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        w0, c0, l0 = time.perf_counter(), time.process_time(), load()
        d = design_valve(spec, progress=False)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    return {
        "case": name,
        "wall_s": wall,
        "cpu_s": cpu,
        "load": l0,
        "thresholds": sum(v for k, v in c.n.items() if k.startswith("L")),
        **{f"n_{k}": v for k, v in sorted(c.n.items())},
        **{f"cpu_{k}_s": round(v, 3) for k, v in sorted(c.t.items())},
        "h_mm": d.h_mm,
        "R_mm": d.R_mm,
        "Q_cr_ml_min": d.Q_cr_ml_min,
        "Q_cr_rel_error": d.Q_cr_rel_error,
        "lift_Q_ml_min": d.lift_Q_ml_min,
        "reset_Q_ml_min": d.reset_Q_ml_min,
        "S_bar": d.S_bar,
    }


def main(argv=None) -> int:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3, help="timed runs per case (3)")
    p.add_argument("--cases", default=",".join(CASES), help=f"of {', '.join(CASES)}")
    args = p.parse_args(argv)
    names = ["level1_axisymmetric"] if args.quick else args.cases.split(",")
    repeat = 1 if args.quick else args.repeat
    rows, summary = [], []
    for name in names:
        spec = DesignSpec.from_lab(50.0, 12.5, 1.1, **CASES[name])
        run(name, spec)  # warm-up: numba's cache, the flow's set-up
        mine = [run(name, spec) for _ in range(repeat)]
        rows += mine
        med = {k: statistics.median(r[k] for r in mine) for k in ("wall_s", "cpu_s", "load")}
        summary.append((name, med, mine[-1]))
        print(
            f"{name:20s} wall {med['wall_s']:6.2f} s  cpu {med['cpu_s']:6.2f} s  "
            f"load {med['load']:4.1f}  thresholds {mine[-1]['thresholds']:3d} "
            + " ".join(f"{k[2:]}={v}" for k, v in mine[-1].items() if k.startswith("n_"))
            + f"  h = {mine[-1]['h_mm']:.6g} mm, Q_cr = {mine[-1]['Q_cr_ml_min']:.6g} mL/min",
            flush=True,
        )
    print(f"machine: {machine()}")
    if not args.quick:
        write_csv(args.out / "bench_design.csv", rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())

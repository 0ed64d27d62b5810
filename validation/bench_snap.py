"""The main job's stages, warm (issue 23): CPU seconds of ``skfsi snap --plot snap.png``.

The README's main job (the Fig. 1c shell, levels 0-3, each level 1-3 checked for
harmonic bifurcation along its path) is run in this process once to warm up (imports,
numba's cache, first-call set-up) and then ``repeat`` times; each call's CPU seconds
(``time.process_time``: it depends much less on the load than the wall time on 2 shared
cores) are split into stages by timing the functions the command calls:

* per level its total (``predict_threshold``); at level 1 the shell's path (``snap``)
  and its harmonic scan (``shell_harmonics``); at levels 2, 3 the coupled threshold
  (``coupled_threshold``) and the harmonic check along its path (``_coupled_modes``),
  and the flow solves of both (``CoupledCap.unit_traction``: mesh or move, Stokes
  solve, traction transfer);
* the figure (``snap_chart``), and the rest of the command (parser, JSON-ready output,
  report: ``main`` less the levels and the figure).

Medians of 5 calls (``--quick``: 1), one BLAS thread (set here before numpy loads), the
load average beside them. Writes ``bench_snap_stages.csv``. New processes and the first
run are :mod:`bench_compile`'s.

    python validation/bench_snap.py [--quick] [--out DIR]
"""

from __future__ import annotations

import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"  # noqa: E402 (before numpy loads)

import contextlib
import io
import statistics
import tempfile
import time
from collections import defaultdict

from _common import machine, parser, write_csv


class _Stages:
    """CPU seconds per stage label, the level being computed appended to its label."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.level: list[int] = []

    def wrap(self, owner, name: str, label: str) -> None:
        f = getattr(owner, name)

        def timed(*args, **kw):
            c = time.process_time()
            try:
                return f(*args, **kw)
            finally:
                where = f" (level {self.level[-1]})" if self.level else ""
                self.seconds[label + where] += time.process_time() - c

        setattr(owner, name, timed)

    def wrap_levels(self, owner) -> None:
        f = owner.predict_threshold

        def per_level(scene, level, **kw):
            self.level.append(level)
            c = time.process_time()
            try:
                return f(scene, level, **kw)
            finally:
                self.seconds[f"level {level}"] += time.process_time() - c
                self.level.pop()

        owner.predict_threshold = per_level


def main() -> int:
    args = parser(__doc__.splitlines()[0]).parse_args()
    import skfsi.coupling as coupling
    import skfsi.coupling.levels as levels
    import skfsi.plot as plot
    from skfsi.cli import main as skfsi
    from skfsi.coupling.problem import CoupledCap

    st = _Stages()
    st.wrap_levels(coupling)  # what skfsi.cli.snap calls
    st.wrap(levels, "snap", "shell path")
    st.wrap(levels, "shell_harmonics", "harmonic scan")
    st.wrap(levels, "coupled_threshold", "coupled threshold")
    st.wrap(levels, "_coupled_modes", "harmonic check")
    st.wrap(CoupledCap, "unit_traction", "flow solves")
    st.wrap(plot, "snap_chart", "figure")
    repeat = 1 if args.quick else 5
    tmp = tempfile.mkdtemp()
    argv = ["snap", "--plot", os.path.join(tmp, "snap.png")]
    calls, loads = [], []
    for k in range(repeat + 1):
        st.seconds.clear()
        load = os.getloadavg()[0]
        c = time.process_time()
        with contextlib.redirect_stdout(io.StringIO()):
            if skfsi(argv):
                raise RuntimeError("skfsi snap --plot failed")
        total = time.process_time() - c
        if k:  # the first call warms up
            s = dict(st.seconds)
            shown = [v for lab, v in s.items() if lab.startswith(("level", "figure"))]
            s["rest (parser, output, report)"] = total - sum(shown)
            s["main job"] = total
            calls.append(s)
            loads.append(0.5 * (load + os.getloadavg()[0]))
    rows = []
    for stage in calls[0]:
        v = [c.get(stage, 0.0) for c in calls]
        rows.append(
            {
                "stage": stage,
                "cpu_s": round(statistics.median(v), 4),
                "cpu_s_all": " ".join(f"{x:.3f}" for x in v),
                "load": f"{min(loads):.1f}-{max(loads):.1f}",
                "machine": machine(),
            }
        )
        print(f"{stage:40s} {rows[-1]['cpu_s']:7.3f} s  [{rows[-1]['cpu_s_all']}]")
    print(f"load {rows[0]['load']}")
    write_csv(args.out / "bench_snap_stages.csv", rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

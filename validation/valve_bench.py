"""What the valve costs (issue 14, 6): the threshold with the inner tube against the open
tube's, and the whole loop, warm (medians), with the machine's load.

The Fig. 1c shell, the inner tube xi = delta = 0.6 (the lip at the mirror image of the
rim, L = 10 Rc): ``predict_threshold`` at levels 2 and 3 with and without it, and
``predict_loop`` (``skfsi loop --xi 0.6``'s computation) at level 3, each repeated in one
process after a warm-up; the 1-minute load average before and after each (2-core
machine: above ~1 other jobs share the cores), and the CPU seconds of this process (what
the load does not inflate; the goal of issue 23, 5: the valve within 2x the open tube's),
with the flow solves, the fresh flow meshes (``graded_mesh`` calls: the first and every
remesh) and the sparse LU factorisations (``splu`` in :mod:`skfsi.flow.system`) of each
run. Also the level-3 threshold with the inner tube cut to L = 2.5 Rc (no outlet resistance:
the most a cut tube could save; its threshold is not the long tube's). ``--quick``: the
level-3 thresholds once each. ``valve_bench.csv``.

    python valve_bench.py [--quick] [--out DIR]
"""

from __future__ import annotations

import os
import statistics
import time
import warnings
from dataclasses import replace

from _common import machine, parser, write_csv

import skfsi.flow.domain as domain_module
import skfsi.flow.system as system_module
import skfsi.mesh.delaunay as delaunay_module
from skfsi import InnerTube, fig1c_scene
from skfsi.coupling import predict_threshold
from skfsi.coupling.valve import predict_loop


class _Counts:
    """Counts the fresh flow meshes and the sparse LU factorisations while active."""

    def __init__(self) -> None:
        self.meshes = 0
        self.factorisations = 0
        self._mesh = delaunay_module.graded_mesh
        self._splu = system_module.splu

    def __enter__(self):
        def mesh(*a, **k):
            self.meshes += 1
            return self._mesh(*a, **k)

        def splu(*a, **k):
            self.factorisations += 1
            return self._splu(*a, **k)

        delaunay_module.graded_mesh = domain_module.graded_mesh = mesh
        system_module.splu = splu
        return self

    def __exit__(self, *exc) -> None:
        delaunay_module.graded_mesh = domain_module.graded_mesh = self._mesh
        system_module.splu = self._splu


def _median(fn, repeat: int):
    walls, cpus, out, counts = [], [], None, None
    for _ in range(repeat):
        with warnings.catch_warnings(), _Counts() as c:
            warnings.simplefilter("ignore")
            t0, c0 = time.perf_counter(), time.process_time()
            out = fn()
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        counts = c
    return statistics.median(walls), walls, statistics.median(cpus), cpus, out, counts


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    repeat = 1 if args.quick else 3
    sc = fig1c_scene()
    valve = replace(sc, inner_tube=InnerTube.from_xi(0.6, sc.channel, 10 * sc.channel.Rc))
    rows = []
    levels = (3,) if args.quick else (2, 3)
    cases = [
        (f"threshold level {lv}, {name}", lambda s=s, lv=lv: predict_threshold(s, lv))
        for lv in levels
        for name, s in (("open tube", sc), ("inner tube", valve))
    ]
    # the tube cut at the shortest validated length: the most that cutting the inner tube
    # (with an outlet resistance for the rest, not built) could save per solve; its
    # threshold is not the long tube's (L_VALVE_MIN: S_bar and Q_cr depend on L)
    short = replace(sc, inner_tube=InnerTube.from_xi(0.6, sc.channel, 2.5 * sc.channel.Rc))
    cases.append(("threshold level 3, inner tube L 2.5 Rc", lambda: predict_threshold(short, 3)))
    if not args.quick:
        cases.append(("loop level 3", lambda: predict_loop(valve, 3)))
    cpu = {}
    for name, fn in cases:
        fn()  # warm: numba's cache, the first meshes
        load0 = os.getloadavg()[0]
        med, walls, med_cpu, cpus, out, counts = _median(fn, repeat)
        load1 = os.getloadavg()[0]
        solves = getattr(out, "iterations", None) or getattr(out, "flow_solves", None)
        cpu[name] = med_cpu
        open_name = name.replace(" L 2.5 Rc", "").replace("inner tube", "open tube")
        ratio = med_cpu / cpu[open_name] if open_name != name and open_name in cpu else None
        rows.append(
            dict(
                case=name,
                median_seconds=med,
                all_seconds=" ".join(f"{t:.2f}" for t in walls),
                median_cpu_seconds=med_cpu,
                all_cpu_seconds=" ".join(f"{t:.2f}" for t in cpus),
                cpu_over_open_tube=ratio,
                flow_solves=solves,
                Q_ml_min=getattr(out, "Q_cr_ml_min", None) or getattr(out, "snap_Q_ml_min", None),
                fresh_meshes=counts.meshes,
                factorisations=counts.factorisations,
                load_before=load0,
                load_after=load1,
            )
        )
        print(
            f"{name}: {med:.2f} s wall, {med_cpu:.2f} s CPU (medians of {repeat}"
            + (f"; {ratio:.2f}x the open tube's CPU" if ratio else "")
            + f"; {solves} flow solves, {counts.meshes} fresh meshes, {counts.factorisations}"
            f" LU; load {load0:.2f} -> {load1:.2f})"
        )
    write_csv(args.out / "valve_bench.csv", rows)
    print(f"machine: {machine()}")


if __name__ == "__main__":
    main()

"""What the valve costs (issue 14, 6; issue 23, 5): the threshold with the inner tube against
the open tube's, and the whole loop, warm (medians), with the machine's load; and the
inner tube cut short (the outlet resistance) against the long tube.

The Fig. 1c shell, the inner tube xi = delta = 0.6 (the lip at the mirror image of the
rim, L = 10 Rc): ``predict_threshold`` at levels 2 and 3 with and without it, and
``predict_loop`` (``skfsi loop --xi 0.6``'s computation) at level 3, each repeated in one
process after a warm-up; the 1-minute load average before and after each (2-core
machine: above ~1 other jobs share the cores), and the CPU seconds of this process (what
the load does not inflate; the goal of issue 23, 5: the valve within 2x the open tube's),
with the flow solves, the fresh flow meshes (``graded_mesh`` calls: the first and every
remesh) and the sparse LU factorisations (``splu`` in :mod:`skfsi.flow.system`) of each
run. The coupled valve meshes its inner tube and annulus ``VALVE_CUT`` Rc past the lip
(:data:`skfsi.flow.domain.VALVE_CUT`), the rest their outlets' Poiseuille resistances;
the rows "uncut" mesh all of it. ``valve_bench.csv``.

The cut's accuracy (``valve_cut.csv``): per cut length (and uncut), L = 10 Rc (and 20 in
the full run, level 3), the mesh's nodes, the undeformed cap's pressure drops
(``dp_total``, ``dp_inner``, / (mu Umax / Rc)) and the coupled thresholds at levels 2
and 3, with their relative differences from the uncut tube's; in the full run the loop's
snap, lift-off, reset and S_bar cut and uncut (rows of ``valve_bench.csv``).

``--quick``: the level-3 thresholds once each (open tube, cut valve) and the cut table's
pressure drops for the default cut (it fails if they are off by more than ``DP_RTOL``).

    python valve_bench.py [--quick] [--out DIR]
"""

from __future__ import annotations

import math
import os
import statistics
import time
import warnings
from contextlib import contextmanager
from dataclasses import replace

import numpy as np
from _common import machine, parser, write_csv

import skfsi.flow.domain as domain_module
import skfsi.flow.system as system_module
import skfsi.mesh.delaunay as delaunay_module
from skfsi import InnerTube, fig1c_scene
from skfsi.coupling import predict_threshold
from skfsi.coupling.transfer import meridian
from skfsi.coupling.valve import predict_loop
from skfsi.coupling.valve_flow import valve_pressures
from skfsi.flow import FlowDomain, solve_stokes
from skfsi.shell.model import CapModel

#: The cut lengths of the accuracy table (Rc past the lip).
CUTS = (6.0, 4.0, 3.0, 2.0, 1.5)
#: The undeformed cap's pressure drops, cut against uncut (relative): the Poiseuille
#: resistance is exact for fully developed flow, the meshes differ (measured: < 1e-5).
DP_RTOL = 1e-4


@contextmanager
def _cut(length: float):
    """The coupled valve's domain cut ``length`` Rc past the lip (inf: uncut)."""
    kept = domain_module.VALVE_CUT
    domain_module.VALVE_CUT = length
    try:
        yield
    finally:
        domain_module.VALVE_CUT = kept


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


def _rest_flow(scene) -> tuple[int, float, float]:
    """The nodes and ``(dp_total, dp_inner)`` of the undeformed cap on the coupled mesh."""
    domain = FlowDomain.from_scene(scene)
    model = CapModel.from_shell(scene.shell)
    curve = meridian(model, np.zeros(model.ndof), scene.scales.R_over_Rc)[0]
    tube = domain.mesh(curve)
    dp_total, dp_inner = valve_pressures(solve_stokes(tube), domain.inner)
    return tube.mesh.p.shape[1], dp_total, dp_inner


def _cut_table(sc, quick: bool) -> list[dict]:
    """The cut lengths against the uncut tube (``valve_cut.csv``)."""
    rows = []
    lengths = (10.0,) if quick else (10.0, 20.0)
    for L in lengths:
        valve = replace(sc, inner_tube=InnerTube.from_xi(0.6, sc.channel, L * sc.channel.Rc))
        levels = () if quick else (3,) if L != 10.0 else (2, 3)
        cuts = (domain_module.VALVE_CUT,) if quick else CUTS
        ref = {}
        for cut in (math.inf, *cuts):
            with _cut(cut), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                nodes, dpt, dpi = _rest_flow(valve)
                row = dict(L=L, cut="uncut" if cut == math.inf else cut, nodes=nodes)
                row.update(dp_total=dpt, dp_inner=dpi)
                for lv in levels:
                    c0 = time.process_time()
                    th = predict_threshold(valve, lv)
                    row[f"Q_cr_L{lv}_ml_min"] = th.Q_cr_ml_min
                    row[f"cpu_L{lv}_seconds"] = time.process_time() - c0
                    row[f"solves_L{lv}"] = th.iterations
            if cut == math.inf:
                ref = row
            for key in ("dp_total", "dp_inner", *(f"Q_cr_L{lv}_ml_min" for lv in levels)):
                row[f"{key}_rel_diff"] = row[key] / ref[key] - 1.0
            rows.append(row)
            if abs(row["dp_total_rel_diff"]) > DP_RTOL or abs(row["dp_inner_rel_diff"]) > DP_RTOL:
                raise SystemExit(
                    f"the cut tube's pressure drops are off the long tube's by more than "
                    f"{DP_RTOL:g}: {row}"
                )
            print(
                f"L {L:g}, cut {row['cut']}: {nodes} nodes; dp_total {dpt:.5f} ("
                f"{row['dp_total_rel_diff']:+.1e}), dp_inner {dpi:.5f} "
                f"({row['dp_inner_rel_diff']:+.1e}); "
                + "; ".join(
                    f"Q_cr L{lv} {row[f'Q_cr_L{lv}_ml_min']:.5f} "
                    f"({row[f'Q_cr_L{lv}_ml_min_rel_diff']:+.1e}, "
                    f"{row[f'cpu_L{lv}_seconds']:.2f} s CPU, {row[f'solves_L{lv}']} solves)"
                    for lv in levels
                )
            )
    return rows


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    repeat = 1 if args.quick else 3
    sc = fig1c_scene()
    valve = replace(sc, inner_tube=InnerTube.from_xi(0.6, sc.channel, 10 * sc.channel.Rc))
    rows = []
    levels = (3,) if args.quick else (2, 3)

    def uncut(fn):
        def run():
            with _cut(math.inf):
                return fn()

        return run

    cases = []
    for lv in levels:
        cases.append((f"threshold level {lv}, open tube", lambda lv=lv: predict_threshold(sc, lv)))
        cases.append(
            (f"threshold level {lv}, inner tube", lambda lv=lv: predict_threshold(valve, lv))
        )
        if not args.quick:
            cases.append(
                (
                    f"threshold level {lv}, inner tube uncut",
                    uncut(lambda lv=lv: predict_threshold(valve, lv)),
                )
            )
    if not args.quick:
        cases.append(("loop level 3", lambda: predict_loop(valve, 3)))
        cases.append(("loop level 3 uncut", uncut(lambda: predict_loop(valve, 3))))
    cpu = {}
    for name, fn in cases:
        fn()  # warm: numba's cache, the first meshes
        load0 = os.getloadavg()[0]
        med, walls, med_cpu, cpus, out, counts = _median(fn, repeat)
        load1 = os.getloadavg()[0]
        solves = getattr(out, "iterations", None) or getattr(out, "flow_solves", None)
        cpu[name] = med_cpu
        open_name = name.replace(" uncut", "").replace("inner tube", "open tube")
        ratio = None  # a threshold's CPU over the open tube's (a loop has no open tube)
        if "inner tube" in name and open_name in cpu:
            ratio = med_cpu / cpu[open_name]
        row = dict(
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
        if name.startswith("loop"):
            row.update(
                lift_Q_ml_min=out.lift_Q_ml_min,
                reset_Q_ml_min=out.reset_Q_ml_min,
                S_bar=out.S_bar,
            )
        rows.append(row)
        print(
            f"{name}: {med:.2f} s wall, {med_cpu:.2f} s CPU (medians of {repeat}"
            + (f"; {ratio:.2f}x the open tube's CPU" if ratio else "")
            + f"; {solves} flow solves, {counts.meshes} fresh meshes, {counts.factorisations}"
            f" LU; load {load0:.2f} -> {load1:.2f})"
            + (
                f"; snap {row['Q_ml_min']:.4f}, lift {out.lift_Q_ml_min:.4f}, reset "
                f"{out.reset_Q_ml_min:.4f} mL/min, S_bar {out.S_bar:.2f}"
                if name.startswith("loop")
                else ""
            )
        )
    write_csv(args.out / "valve_bench.csv", rows)
    write_csv(args.out / "valve_cut.csv", _cut_table(sc, args.quick))
    print(f"machine: {machine()}")


if __name__ == "__main__":
    main()

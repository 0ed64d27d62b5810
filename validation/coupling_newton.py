"""The coupled threshold by secant steps on the exact slope dlam/dw (issue 23, 4 and 5):
``CouplingOptions(search="slope")`` against today's search, warm (medians), with the
machine's load.

The Fig. 1c shell in the open tube and with the inner tube xi = 0.6 (L = 10 Rc, as
``valve_bench.py`` builds it), ``predict_threshold`` at levels 2 and 3 with each search:
the CPU seconds of this process, the flow solves (the coupled fixed points'), the sparse
LU factorisations (``splu`` in :mod:`skfsi.flow.system`, the flow solves', and in
:mod:`skfsi.flow.fourier` and :mod:`skfsi.flow.shape_derivative`, the slope's mode-0
system and extension), Q_cr and its relative difference from today's search. With
``--valves`` also the valve shells of ``valve_threshold.py`` at level 3. ``--quick``:
level 3 once each. ``coupling_newton.csv``.

    python coupling_newton.py [--quick] [--valves] [--out DIR]
"""

from __future__ import annotations

import os
import statistics
import time
import warnings
from dataclasses import replace

from _common import machine, parser, write_csv

import skfsi.flow.fourier as fourier_module
import skfsi.flow.shape_derivative as sd_module
import skfsi.flow.system as system_module
from skfsi import InnerTube, fig1c_scene
from skfsi.coupling import CouplingOptions, predict_threshold

MODULES = (system_module, fourier_module, sd_module)


class _Counts:
    """Counts the sparse LU factorisations (``splu`` wherever the flow calls it)."""

    def __enter__(self):
        self.factorisations = 0
        self._saved = [(m, getattr(m, "splu", None)) for m in MODULES]
        import scipy.sparse.linalg as sla

        real = sla.splu

        def splu(*a, **k):
            self.factorisations += 1
            return real(*a, **k)

        self._sla, self._real = sla, real
        sla.splu = splu
        for m, _ in self._saved:
            m.splu = splu
        return self

    def __exit__(self, *exc) -> None:
        self._sla.splu = self._real
        for m, f in self._saved:
            if f is None:
                delattr(m, "splu")
            else:
                m.splu = f


def _median(fn, repeat: int):
    cpus, out, counts = [], None, None
    for _ in range(repeat):
        with warnings.catch_warnings(), _Counts() as c:
            warnings.simplefilter("ignore")
            c0 = time.process_time()
            out = fn()
            cpus.append(time.process_time() - c0)
        counts = c
    return statistics.median(cpus), cpus, out, counts


def _scenes(valves: bool):
    sc = fig1c_scene()
    yield "open tube", sc
    yield "inner tube xi 0.6", replace(
        sc, inner_tube=InnerTube.from_xi(0.6, sc.channel, 10 * sc.channel.Rc)
    )
    if valves:
        from valve_threshold import VALVES

        from skfsi.scene import Channel, Flow, Fluid, Scene, Shell

        for label, row, xi in VALVES:
            ch = Channel.from_lab(row["Rc-mm"])
            sh = Shell.from_lab(row["R-mm"], row["h-mm"], row["theta-deg"], row["E-MPa"], row["nu"])
            s = Scene(sh, ch, Fluid(), Flow.from_lab(100.0, ch))
            yield f"{label} xi {xi:g}", replace(
                s, inner_tube=InnerTube.from_xi(xi, ch, 10 * ch.Rc)
            )


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--valves", action="store_true", help="also valve_threshold.py's shells")
    args = p.parse_args()
    repeat = 1 if args.quick else 3
    levels = (3,) if args.quick else (2, 3)
    rows = []
    for name, scene in _scenes(args.valves):
        for lv in levels:
            ref = None
            for search in ("default", "slope"):
                opts = CouplingOptions() if search == "default" else CouplingOptions(search=search)

                def fn(scene=scene, lv=lv, opts=opts):
                    return predict_threshold(scene, lv, options=opts)

                fn()  # warm: numba's cache, the first meshes
                load0 = os.getloadavg()[0]
                med, cpus, out, counts = _median(fn, repeat)
                load1 = os.getloadavg()[0]
                Q = out.Q_cr_ml_min
                ref = Q if ref is None else ref
                rows.append(
                    dict(
                        case=name,
                        level=lv,
                        search=search,
                        median_cpu_seconds=med,
                        all_cpu_seconds=" ".join(f"{t:.2f}" for t in cpus),
                        flow_solves=out.iterations,
                        factorisations=counts.factorisations,
                        Q_cr_ml_min=Q,
                        rel_diff_from_default=(Q - ref) / ref,
                        load_before=load0,
                        load_after=load1,
                    )
                )
                print(
                    f"{name}, level {lv}, {search}: {med:.2f} s CPU (median of {repeat}), "
                    f"{out.iterations} flow solves, {counts.factorisations} LU, Q_cr "
                    f"{Q:.6g} mL/min ({(Q - ref) / ref:+.2e}); load {load0:.2f} -> {load1:.2f}",
                    flush=True,
                )
    write_csv(args.out / "coupling_newton.csv", rows)
    print(f"machine: {machine()}")


if __name__ == "__main__":
    main()

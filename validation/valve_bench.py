"""What the valve costs (issue 14, 6): the threshold with the inner tube against the open
tube's, and the whole loop, warm (medians), with the machine's load.

The Fig. 1c shell, the inner tube xi = delta = 0.6 (the lip at the mirror image of the
rim, L = 10 Rc): ``predict_threshold`` at levels 2 and 3 with and without it, and
``predict_loop`` (``skfsi loop --xi 0.6``'s computation) at level 3, each repeated in one
process after a warm-up; the 1-minute load average before and after each (2-core
machine: above ~1 other jobs share the cores). ``valve_bench.csv``.

    python valve_bench.py [--quick] [--out DIR]
"""

from __future__ import annotations

import os
import time
import warnings
from dataclasses import replace

from _common import machine, parser, write_csv

from skfsi import InnerTube, fig1c_scene
from skfsi.coupling import predict_threshold
from skfsi.coupling.valve import predict_loop


def _median(fn, repeat: int):
    ts, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out = fn()
        ts.append(time.perf_counter() - t0)
    ts.sort()
    return ts[len(ts) // 2], ts, out


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    repeat = 1 if args.quick else 3
    sc = fig1c_scene()
    valve = replace(sc, inner_tube=InnerTube.from_xi(0.6, sc.channel, 10 * sc.channel.Rc))
    rows = []
    cases = [
        (f"threshold level {lv}, {name}", lambda s=s, lv=lv: predict_threshold(s, lv))
        for lv in (2, 3)
        for name, s in (("open tube", sc), ("inner tube", valve))
    ]
    if not args.quick:
        cases.append(("loop level 3", lambda: predict_loop(valve, 3)))
    for name, fn in cases:
        fn()  # warm: numba's cache, the first meshes
        load0 = os.getloadavg()[0]
        med, ts, out = _median(fn, repeat)
        load1 = os.getloadavg()[0]
        solves = getattr(out, "iterations", None) or getattr(out, "flow_solves", None)
        rows.append(
            dict(
                case=name,
                median_seconds=med,
                all_seconds=" ".join(f"{t:.2f}" for t in ts),
                flow_solves=solves,
                load_before=load0,
                load_after=load1,
            )
        )
        print(f"{name}: {med:.2f} s (median of {repeat}; load {load0:.2f} -> {load1:.2f})")
    write_csv(args.out / "valve_bench.csv", rows)
    print(f"machine: {machine()}")


if __name__ == "__main__":
    main()

"""Performance of the shell solver (issue 4, item 5). Prints medians; writes bench_shell.csv.

1. One full dp(w) path past the limit point with dp_s converged to 1e-4 (theta = 60 deg,
   R/h = 50, default elements), warm: median of 7 runs.
2. A new Python process with the numba cache warm: time to its first snapping pressure,
   split into the imports, the first ``shell_snap`` call (numba loads its cached kernel
   and initialises its target context there) and a second, warm call (median of 5
   processes).
3. The Fig. 2c sweep: 8 theta x 10 h/R snapping pressures, one process.
"""

import math
import subprocess
import sys
import time

import numpy as np
from _common import machine, parser, timed, write_csv

from skfsi.checks import ConvergenceError
from skfsi.shell import CapModel, default_elements, snap

FIRST = """
import time; t0 = time.perf_counter()
import math
from skfsi import Shell
from skfsi.shell import shell_snap
t1 = time.perf_counter()
sh = Shell(R=0.015, h=0.3e-3, theta=math.radians(60), E=1.1e6)
shell_snap(sh)
t2 = time.perf_counter()
shell_snap(sh)
print(t1 - t0, t2 - t1, time.perf_counter() - t2)
"""


def main() -> None:
    args = parser(__doc__).parse_args()
    rows = []
    th, hr = math.radians(60), 0.02
    m = CapModel(theta=th, h_over_R=hr, elements=default_elements(th, hr))
    ref = snap(CapModel(theta=th, h_over_R=hr, elements=256)).lam_s
    snap(m)
    t, res = timed(snap, m, repeat=3 if args.quick else 7)
    err = abs(res.lam_s - ref) / ref
    print(
        f"path + limit point: {t * 1e3:.1f} ms median, {m.elements} elements, "
        f"{len(res.path.states)} path points, dp_s error {err:.1e} (target 20 ms, 1e-4)"
    )
    rows.append(dict(benchmark="path to limit point", seconds=t, detail=f"error {err:.1e}"))

    ts = []
    for _ in range(2 if args.quick else 5):
        out = subprocess.run(
            [sys.executable, "-c", FIRST], capture_output=True, text=True, check=True
        )
        ts.append([float(x) for x in out.stdout.strip().splitlines()[-1].split()])
    imp, first, warm = np.median(ts, axis=0)
    print(
        f"new process to first result (numba cache warm): {imp + first:.2f} s median "
        f"(target 2 s): imports {imp:.2f} s, first shell_snap {first * 1e3:.0f} ms, "
        f"warm shell_snap {warm * 1e3:.0f} ms"
    )
    for name, t1 in (("imports", imp), ("first shell_snap", first), ("warm shell_snap", warm)):
        rows.append(dict(benchmark=f"new process, {name}", seconds=t1, detail="cache warm"))

    thetas = np.linspace(25, 90, 8)
    hrs = np.geomspace(0.005, 0.05, 3 if args.quick else 10)
    t0 = time.perf_counter()
    refused = 0
    for deg in thetas:
        for h in hrs:
            tt = math.radians(deg)
            try:
                snap(CapModel(theta=tt, h_over_R=h, elements=default_elements(tt, h)))
            except ConvergenceError:  # shallow, thick caps: no maximum before inversion
                refused += 1
    t2 = time.perf_counter() - t0
    print(
        f"Fig. 2c sweep, {len(thetas) * len(hrs)} snapping pressures ({refused} caps without "
        f"a maximum before inversion): {t2:.2f} s (target 10 s)"
    )
    rows.append(
        dict(
            benchmark=f"Fig. 2c sweep ({len(thetas) * len(hrs)} cases)",
            seconds=t2,
            detail="one process",
        )
    )
    print(f"machine: {machine()}")
    for r in rows:
        r["machine"] = machine()
    write_csv(args.out / "bench_shell.csv", rows)


if __name__ == "__main__":
    main()

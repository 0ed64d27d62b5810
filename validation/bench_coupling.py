"""What a user waits for: the snapping threshold per level, warm and in a new process.

Warm: ``predict_threshold`` repeated in one process (median). New process: the wall time
of ``skfsi snap --json --level L`` from the shell, imports and the numba cache load
included (median). The paper's ramp-and-bisect protocol is timed in
``coupling_convergence.py``.

    python bench_coupling.py [--quick] [--out DIR]
"""

from __future__ import annotations

import subprocess
import sys
import time

from _common import machine, parser, timed, write_csv

from skfsi import fig1c_scene
from skfsi.coupling import predict_threshold


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    scene = fig1c_scene()
    repeat = 1 if args.quick else 3
    rows = []
    for level in (0, 1, 2, 3):
        predict_threshold(scene, level)  # compile / warm the caches once
        warm, r = timed(predict_threshold, scene, level, repeat=repeat)
        walls = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            subprocess.run(
                [sys.executable, "-m", "skfsi", "snap", "--json", "--level", str(level)],
                check=True,
                capture_output=True,
            )
            walls.append(time.perf_counter() - t0)
        walls.sort()
        rows.append(
            dict(
                level=level,
                Q_cr_ml_min=r.Q_cr_ml_min,
                warm_seconds=warm,
                new_process_seconds=walls[len(walls) // 2],
                flow_solves=r.iterations if level >= 2 else 0,
            )
        )
        print(
            f"level {level}: Q_cr = {r.Q_cr_ml_min:.2f} mL/min, warm {warm:.3f} s, "
            f"new process {rows[-1]['new_process_seconds']:.2f} s (median of {repeat})"
        )
    write_csv(args.out / "bench_coupling.csv", rows)
    print(f"machine: {machine()}")


if __name__ == "__main__":
    main()

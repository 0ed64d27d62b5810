"""Cost of the snap along the ovalised branch against the axisymmetric path (issue 21, item 6).

Level 1 (uniform follower pressure), the paper's theta = 60 deg, R/h = 50, nu = 0.5 cap
held at a point (38 elements): the axisymmetric path to its fold (``snap``), its harmonic
scan (n = 1-8 and on), and the ovalised branch from the first crossing (n = 2) to its first
instability with the other symmetry classes watched (``path_snap``), for K harmonics.
Medians of ``--repeat`` warm runs, wall and CPU time (``time.process_time``: the machine
is shared, the CPU time is the cost the load does not inflate); the 1-minute load average
is recorded. The goal: the branch within 10x the axisymmetric path. Also the Fig. 1c shell
(theta 30 deg, nothing crosses): its harmonic scan against its axisymmetric path (the goal:
the level-1 threshold with the scan within 1.2x the path alone), in ``bench_scan.csv``.

Writes ``bench_ovalised.csv`` and ``bench_scan.csv``. ``--quick``: K = 4, one run, and it
fails unless that branch ends as documented (a secondary bifurcation at 0.4248 of the fold,
to 1e-3) and the Fig. 1c scan finds axisymmetry holding.
"""

from __future__ import annotations

import math
import os
import statistics
import time
import warnings

from _common import machine, parser, write_csv

from skfsi.shell import CapModel, snap
from skfsi.shell import harmonic as hm
from skfsi.shell import ovalised as ov


def clock(fn):
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - t, time.process_time() - c, out


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args()
    repeat = 1 if args.quick else args.repeat
    ks = (4,) if args.quick else (4, 6, 8)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = CapModel(theta=math.radians(60.0), h_over_R=0.02, nu=0.5, elements=38)
    res = snap(m)  # warm the kernels
    chk = hm.shell_harmonics(res, 8)
    ov.path_snap(chk, harmonics=4)
    rows = []
    path = [clock(lambda: snap(m)) for _ in range(repeat)]
    scan = [clock(lambda: hm.shell_harmonics(res, 8)) for _ in range(repeat)]
    axi_wall = statistics.median(a[0] for a in path)
    axi_cpu = statistics.median(a[1] for a in path)
    for K in ks:
        runs = [clock(lambda K=K: ov.path_snap(chk, harmonics=K)) for _ in range(repeat)]
        ps = runs[-1][2]
        row = {
            "K": K,
            "snap_over_fold": ps.ratio,
            "end": ps.end,
            "branch_evaluations": ps.branch.evaluations,
            "branch_states": len(ps.branch.states),
            "axisymmetric_path_wall_s": axi_wall,
            "axisymmetric_path_cpu_s": axi_cpu,
            "scan_wall_s": statistics.median(a[0] for a in scan),
            "scan_cpu_s": statistics.median(a[1] for a in scan),
            "branch_wall_s": statistics.median(r[0] for r in runs),
            "branch_cpu_s": statistics.median(r[1] for r in runs),
        }
        row["branch_over_path_cpu"] = row["branch_cpu_s"] / axi_cpu
        row["branch_over_path_wall"] = row["branch_wall_s"] / axi_wall
        row["load"] = os.getloadavg()[0]
        row["repeat"] = repeat
        row["machine"] = machine()
        print({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in row.items()})
        rows.append(row)
    write_csv(args.out / "bench_ovalised.csv", rows)
    scan_row = fig1c_scan(repeat)
    write_csv(args.out / "bench_scan.csv", [scan_row])
    if args.quick:
        check(rows[0], scan_row)


#: The K = 4 branch's first instability over the fold (docs/guide/harmonic.md: the odd
#: class's spurious secondary bifurcation of this truncation).
SNAP_K4 = 0.4248


def check(row: dict, scan_row: dict) -> None:
    """``--quick``'s checks (CI): the K = 4 branch and the Fig. 1c scan as documented."""
    failed = []
    if row["end"] != "secondary bifurcation" or abs(row["snap_over_fold"] - SNAP_K4) > 1e-3:
        failed.append(f"K = 4: {row['end']} at {row['snap_over_fold']:.5g} of the fold")
    if not scan_row["axisymmetric_holds"]:
        failed.append("the Fig. 1c scan found a wave number crossing before the fold")
    if failed:
        raise SystemExit("bench_ovalised --quick: " + "; ".join(failed))


def fig1c_scan(repeat: int) -> dict:
    """The Fig. 1c shell's harmonic scan (nothing crosses) against its axisymmetric path."""
    from skfsi.scene import fig1c_scene

    m = CapModel.from_shell(fig1c_scene().shell, None)
    res = snap(m)
    hm.shell_harmonics(res, 8)
    n = max(5, 3 * repeat)
    path = [clock(lambda: snap(m)) for _ in range(n)]
    scan = [clock(lambda: hm.shell_harmonics(res, 8)) for _ in range(n)]
    row = {
        "shell": "fig1c",
        "axisymmetric_holds": scan[-1][2].axisymmetric_holds,
        "path_cpu_s": statistics.median(a[1] for a in path),
        "scan_cpu_s": statistics.median(a[1] for a in scan),
        "path_wall_s": statistics.median(a[0] for a in path),
        "scan_wall_s": statistics.median(a[0] for a in scan),
    }
    row["path_and_scan_over_path_cpu"] = 1.0 + row["scan_cpu_s"] / row["path_cpu_s"]
    row["load"] = os.getloadavg()[0]
    row["repeat"] = n
    row["machine"] = machine()
    print({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in row.items()})
    return row


if __name__ == "__main__":
    main()

"""Cost of the harmonic bifurcation check (issue 16, item 6).

* Level 1: the check along the path (n = 1-8 and on while the eigenvalue at the fold
  falls) against the path itself (``snap``), medians of 5 warm runs, for the Fig. 1c
  shell, deeper and thinner free-rim caps and a clamped cap; the target is 10x.
* Level 3: the check along the coupled path (the unloaded cap's traction, the path
  below the coupled march estimated without flow solves, coupled solves only to correct
  a crossing) against the level-3 threshold itself: the target is at most 1x. Medians
  of 3.
* What a user waits for: ``skfsi shell`` in a new process, with and without
  ``--modes 8``.

Timings are of the machine at hand (2 cores shared with other jobs: the load average
is printed); rerun on a quiet machine for clean numbers. Writes ``bench_harmonic.csv``.

``--quick`` (CI): the Fig. 1c shell only, one run each, the level-3 threshold without a
warm-up run (its first call's set-up counted), the new process with ``--modes 8`` only;
it fails unless the Fig. 1c shell stays axisymmetric at levels 1 and 3 and the new
process reports ``snap_n`` 0 and ``snap_dp_over_dp_s`` 1 (the acceptance command of
issue 21).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time

from _common import machine, parser, timed, write_csv

from skfsi import Channel, Flow, Fluid, Scene, Shell
from skfsi.coupling import predict_threshold
from skfsi.shell import CapModel, snap
from skfsi.shell import harmonic as hm


def _free(h_mm: float, theta_deg: float) -> CapModel:
    return CapModel.from_shell(Shell.from_lab(15.0, h_mm, theta_deg, 1.1, 0.5))


def level1_cases(quick: bool):
    out = [("Fig. 1c shell: theta 30 deg, R/h 65.2", _free(0.23, 30.0))]
    if not quick:
        theta = math.acos(1 - 64 / (4 * math.sqrt(3 * (8 / 9))) * 0.01)  # lambda = 8
        out += [
            ("theta 60 deg, R/h 50", _free(0.3, 60.0)),
            ("theta 45 deg, R/h 200", _free(0.075, 45.0)),
            (
                "clamped lambda 8, R/h 100",
                CapModel(theta=theta, h_over_R=0.01, nu=1 / 3, elements=40, rim="clamped"),
            ),
        ]
    return out


def scene(theta_deg: float, h_mm: float, delta: float = 0.6) -> Scene:
    R = 15e-3
    channel = Channel(Rc=R * math.sin(math.radians(theta_deg)) / delta)
    return Scene(
        shell=Shell(R=R, h=h_mm * 1e-3, theta=math.radians(theta_deg), E=1.1e6, nu=0.5),
        channel=channel,
        fluid=Fluid(mu=1.0, rho=970.0),
        flow=Flow.from_lab(Q_ml_min=10.0, channel=channel),
    )


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    rows = []
    failed = []
    load = os.getloadavg()[0]
    print(f"machine: {machine()}, 1-minute load average {load:.2f}")
    for name, m in level1_cases(args.quick):
        res = snap(m)
        hm.shell_harmonics(res, 8)  # warm
        t_path, res = timed(snap, m, repeat=5)
        t_check, c = timed(hm.shell_harmonics, res, 8, repeat=5)
        if name.startswith("Fig. 1c") and not c.axisymmetric_holds:
            failed.append(f"level 1, {name}: {c}")
        rows.append(
            dict(
                case=name,
                level=1,
                path_s=t_path,
                check_s=t_check,
                ratio=t_check / t_path,
                modes_scanned=c.n_scanned,
                verdict=repr(c),
                load_average=load,
                harmonic_seconds=c.seconds,
            )  # fmt: skip
        )
        print(
            f"level 1, {name}: path {t_path:.4f} s, check {t_check:.4f} s "
            f"({t_check / t_path:.1f}x), {c}"
        )
    cases3 = [("Fig. 1c scene", None)] + (
        [] if args.quick else [("theta 60 deg, R/h 50, delta 0.6", (60.0, 0.3))]
    )
    for name, geo in cases3:
        sc = None
        if geo is None:
            from skfsi.scene import fig1c_scene

            sc = fig1c_scene()
        else:
            sc = scene(*geo)
        if not args.quick:
            predict_threshold(sc, 3, modes=8, flow_response=False)  # warm (the traction held)
        rep = 1 if args.quick else 3
        t_plain, th = timed(predict_threshold, sc, 3, repeat=rep)
        t_with, thm = timed(predict_threshold, sc, 3, modes=8, flow_response=False, repeat=rep)
        extra = t_with - t_plain
        if geo is None and not thm.harmonic.axisymmetric_holds:
            failed.append(f"level 3, {name}: {thm.harmonic}")
        rows.append(dict(case=name, level=3, path_s=t_plain, check_s=extra, ratio=extra / t_plain,
                         modes_scanned=thm.harmonic.n_scanned, verdict=repr(thm.harmonic),
                         load_average=load, harmonic_seconds=thm.harmonic.seconds))  # fmt: skip
        print(
            f"level 3, {name}: threshold {t_plain:.2f} s ({th.iterations} flow solves), with the "
            f"check {t_with:.2f} s: +{extra:.2f} s ({extra / t_plain:.2f}x; the check's own "
            f"{thm.harmonic.seconds:.2f} s), {thm.harmonic}"
        )
    # a new process, as a user runs it
    for flags in [["--modes", "8"]] if args.quick else [[], ["--modes", "8"]]:
        argv = [
            sys.executable,
            "-m",
            "skfsi",
            "shell",
            "--theta-deg",
            "30",
            "--R-over-h",
            "65.22",
            "--json",
        ] + flags
        ts = []
        for _ in range(1 if args.quick else 3):
            t = time.perf_counter()
            out = subprocess.run(argv, check=True, capture_output=True, text=True)
            ts.append(time.perf_counter() - t)
        if flags:
            d = json.loads(out.stdout)
            if d["snap_n"] != 0 or d["snap_dp_over_dp_s"] != 1.0:
                failed.append(f"skfsi shell --modes 8: snap_n {d['snap_n']}, "
                              f"snap_dp_over_dp_s {d['snap_dp_over_dp_s']}")  # fmt: skip
        t = sorted(ts)[len(ts) // 2]
        rows.append(
            dict(case="skfsi shell " + " ".join(flags), level=1, path_s=t, load_average=load)
        )
        print(f"new process: skfsi shell {' '.join(flags)}: {t:.2f} s")
    write_csv(args.out / "bench_harmonic.csv", rows)
    if failed:
        raise SystemExit("bench_harmonic: " + "; ".join(failed))


if __name__ == "__main__":
    main()

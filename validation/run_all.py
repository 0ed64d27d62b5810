"""Run every validation script: ``--quick`` (CI-sized) or full, resumable.

One script per figure of the paper (``FIGURES``), then the other checks. The scripts
that sweep many cases (fig1c, fig2c, fig4, fig5, figS2a) keep one record per case in
``OUT/sweeps/<name>`` (:mod:`skfsi.sweep`): a script killed midway recomputes only the
cases without a record when it is run again, with or without ``--force``.

Each script runs in its own process with the same ``--quick``/``--out``; its output goes
to ``OUT/logs/<script>.log``. In full mode a script that finished before (its marker
``OUT/logs/<script>.done`` exists) is skipped unless ``--force``, so a killed run resumes
where it stopped. Exits non-zero if any script failed, after running the others.

    python run_all.py [--quick] [--out DIR] [--force] [--only NAME ...]
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from _common import machine, parser

from skfsi.progress import Progress, duration

HERE = Path(__file__).parent
#: The paper's figures in its order (one script each), then the checks against exact
#: solutions, benchmarks and converged references, the timings last. Not here:
#: ``prefactor_table.py``, whose full run rewrites the package's data table
#: ``skfsi/data/snap_prefactor.csv`` (run it deliberately).
FIGURES = ("fig1b", "fig1c", "fig2a", "fig2b", "fig2c", "fig4", "fig5", "figS2a", "figS2b")
SCRIPTS = FIGURES + (
    "design_valve",
    "valve_threshold",
    "valve_loop",
    "valve_face",
    "shell_convergence",
    "shell_benchmarks",
    "shell_limit_points",
    "flow_disks",
    "flow_convergence",
    "flow_fourier",
    "coupling_convergence",
    "coupling_acceleration",
    "coupling_search",
    "harmonic_sphere",
    "harmonic_clamped",
    "harmonic_convergence",
    "harmonic_koiter",
    "harmonic_map",
    "ovalised_convergence",
    "ovalised_map",
    "ovalised_imperfection",
    "ovalised_map_coupled",
    "coupled_ovalised",
    "ovalised_shape",
    "harmonic_flow",
    "bench_shell",
    "bench_flow",
    "bench_coupling",
    "bench_harmonic",
    "bench_ovalised",
    "valve_bench",
    "bench_compile",
)


def main() -> int:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--force", action="store_true", help="rerun scripts that finished before")
    p.add_argument("--only", nargs="+", choices=SCRIPTS, help="run only these scripts")
    args = p.parse_args()
    logs = args.out / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    failed = []
    t_all = time.perf_counter()
    names = args.only or SCRIPTS
    # a progress line on a terminal (skfsi.progress: nothing in CI's logs)
    bar = Progress(len(names), "validation", unit="scripts", keep=False)
    for name in names:
        done = logs / f"{name}.done"
        if not args.quick and done.exists() and not args.force:
            bar.write(f"{name}: done before, skipped")
            bar.update()
            continue
        argv = [sys.executable, str(HERE / f"{name}.py"), "--out", str(args.out)]
        argv += ["--quick"] if args.quick else []
        t0 = time.perf_counter()
        with open(logs / f"{name}.log", "w") as log:
            proc = subprocess.Popen(argv, cwd=HERE, stdout=log, stderr=subprocess.STDOUT)
            while True:
                try:
                    code = proc.wait(timeout=1.0)
                    break
                except subprocess.TimeoutExpired:
                    bar.note(f"{name} ({duration(time.perf_counter() - t0)})")
        seconds = time.perf_counter() - t0
        if code == 0:
            if not args.quick:
                done.write_text(f"{seconds:.1f} s\n")
            bar.write(f"{name}: ok ({seconds:.1f} s)")
        else:
            failed.append(name)
            bar.write(
                f"{name}: FAILED with exit status {code} ({seconds:.1f} s); the end of its log:"
            )
            bar.write("".join((logs / f"{name}.log").read_text().splitlines(True)[-15:]))
        bar.update()
    bar.close()
    print(
        f"{'quick' if args.quick else 'full'} run: {time.perf_counter() - t_all:.0f} s "
        f"on {machine()}; failed: {', '.join(failed) or 'none'}"
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

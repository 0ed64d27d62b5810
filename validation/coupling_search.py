"""The coupled threshold's search: the surrogate against the march (issue 23, item 4).

``coupled_threshold`` finds the maximum of ``lam(w)`` along the coupled path. The march
(``CouplingOptions(search="march")``) converges coupled states at 0.85, 1.0, 1.15 w1 (the
one-way limit point) and refines the bracketed maximum by parabolas; the surrogate (the
default) converges states at w1 and 0.98 w1 and then places each next one at the maximum
of the shell under the traction interpolated in ``w`` through the states so far (shell
solves only). Both stop on the same rule (a predicted gain below ``lam_rtol``); each
coupled state is converged to the same ``tol``.

1. The Fig. 1c shell, levels 2 and 3, warm in one process (``coupling_search.csv``):
   Q_cr, flow solves, LU factorisations and the median seconds of each search,
   alternating, with the 1-minute load; the relative difference of the two Q_cr against
   the coupling's tolerance.
2. Shells of the Fig. 4 grid (``coupling_search_grid.csv``; ``_common.coupled_grid``,
   theta 25-90 deg, delta 0.1-0.95, R/h 50; ``--quick``: its two shells), level 3: the
   same columns, once each.

    python coupling_search.py [--quick] [--out DIR]
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

from _common import coupled_grid, machine, parser, write_csv

import skfsi.flow.system as flow_system
from skfsi import Scene, fig1c_scene
from skfsi.coupling import CouplingOptions, predict_threshold

SEARCHES = ("march", "surrogate")


def load() -> float:
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except OSError:
        return float("nan")


def _counting_splu():
    """Count the flow's sparse LU factorisations (``skfsi.flow.system.splu``)."""
    count = [0]
    splu = flow_system.splu

    def counted(*args, **kw):
        count[0] += 1
        return splu(*args, **kw)

    flow_system.splu = counted
    return count


def compare(scene, level: int, repeat: int, lu: list[int], label: str) -> list[dict]:
    times: dict[str, list[float]] = {s: [] for s in SEARCHES}
    last: dict[str, tuple] = {}
    for _ in range(repeat):
        for search in SEARCHES:
            lu[0] = 0
            t0 = time.perf_counter()
            res = predict_threshold(scene, level, options=CouplingOptions(search=search))
            times[search].append(time.perf_counter() - t0)
            last[search] = (res, lu[0])
    q_march = last["march"][0].Q_cr_ml_min
    rows = []
    for search in SEARCHES:
        res, n_lu = last[search]
        rows.append(
            dict(
                case=label,
                level=level,
                search=search,
                Q_cr_ml_min=res.Q_cr_ml_min,
                rel_diff_to_march=res.Q_cr_ml_min / q_march - 1.0,
                flow_solves=res.iterations,
                lu_factorisations=n_lu,
                seconds_median=statistics.median(times[search]),
                repeats=repeat,
                load_1min=load(),
            )
        )
        r = rows[-1]
        print(
            f"{label} level {level} {search:9s}: Q_cr {r['Q_cr_ml_min']:.6f} mL/min "
            f"({r['rel_diff_to_march']:+.1e}), {r['flow_solves']} flow solves, "
            f"{n_lu} LU, {r['seconds_median']:.3f} s (load {r['load_1min']:.1f})",
            flush=True,
        )
    return rows


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    print(machine())
    lu = _counting_splu()
    scene = fig1c_scene()
    predict_threshold(scene, 3)  # warm: numba's cache and the first imports
    rows = []
    for level in (2, 3):
        # --quick: one run of each search (a check of their agreement, not a median)
        rows += compare(scene, level, 1 if args.quick else 5, lu, "fig1c")
    write_csv(args.out / "coupling_search.csv", rows)

    grid = [r for r in coupled_grid(args.quick) if args.quick or r["h-mm"] == 15.0 / 50.0]
    grid_rows = []
    for row in grid:
        case = Scene.from_lab({k: v for k, v in row.items() if k != "label"})
        label = f"theta {row['theta-deg']:g} Rc {row['Rc-mm']:.3g} mm h {row['h-mm']:.3g} mm"
        try:
            grid_rows += compare(case, 3, 1, lu, label)
        except Exception as exc:  # a failed case is a row, not the end of the run
            grid_rows.append(dict(case=label, level=3, error=" ".join(str(exc).split())[:200]))
            print(f"{label}: {grid_rows[-1]['error']}")
    write_csv(args.out / "coupling_search_grid.csv", grid_rows)


if __name__ == "__main__":
    main()

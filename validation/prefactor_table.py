"""Measure the snapping-pressure prefactor c(theta, h/R) = dp_s / (theta dp_b) on a grid.

Writes ``skfsi/data/snap_prefactor.csv``, the table behind
:func:`skfsi.theory.snap_prefactor` and the default :data:`skfsi.theory.SNAP_PREFACTOR`
(the median over bistable shells of the paper's experimental range,
theta in [25, 90] deg and h/R in [0.01, 0.03]). nu = 0.5, point-held pole,
uniform live pressure, default elements (dp_s to ~1e-5).
"""

import math
import time
from pathlib import Path

import numpy as np
from _common import machine, parser

from skfsi.checks import ConvergenceError
from skfsi.shell import CapModel, default_elements, is_bistable, snap

TABLE = Path(__file__).parents[1] / "skfsi" / "data" / "snap_prefactor.csv"
THETAS = np.arange(20.0, 91.0, 5.0)
SLENDER = np.geomspace(0.002, 0.05, 9)


def main() -> None:
    args = parser(__doc__).parse_args()
    thetas, hrs = (THETAS[::5], SLENDER[::4]) if args.quick else (THETAS, SLENDER)
    t0 = time.perf_counter()
    lines = []
    for th in thetas:
        for hr in hrs:
            m = CapModel(
                theta=math.radians(th), h_over_R=hr, elements=default_elements(math.radians(th), hr)
            )
            try:
                c = snap(m).prefactor
            except ConvergenceError:
                c = float("nan")
            bi = is_bistable(m)[0]
            lines.append(f"{th:g},{hr:.6g},{c:.6g},{int(bi)}")
            print(lines[-1])
    out = TABLE if not args.quick else args.out / "snap_prefactor_quick.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    head = [
        "# Snapping-pressure prefactor c = dp_s / (theta dp_b) of a pole-held spherical cap",
        "# with a free rim under uniform live pressure on its concave side (skfsi 1D Koiter",
        "# shell, nu = 0.5, s_c = 0, default elements: dp_s to ~1e-5).",
        f"# Written by validation/prefactor_table.py in {time.perf_counter() - t0:.1f} s "
        f"({machine()}).",
        "# bistable: 1 if the inverted cap is stable at zero load. c = nan: no load maximum.",
        "theta_deg,h_over_R,prefactor,bistable",
    ]
    out.write_text("\n".join(head + lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()

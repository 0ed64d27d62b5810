"""`skfsi design`: the valve engineer's inverse problem, the numbers the docs quote.

The acceptance design (Q = 50 mL/min, Rc = 12.5 mm, E = 1.1 MPa; theta 35 deg and the rim
on the xi = 0.76 inner tube by default), and in full mode targets of 20 and 200 mL/min
and a fixed theta = 25 deg, and the acceptance target designed in the valve
(``in_valve``): each design's thresholds per level, margins, sensitivities, valve jump S
and reset, one row each in ``design.csv``; the level-2 threshold is re-computed
independently (``predict_threshold`` on a fresh scene of the returned shell, on a finer
flow mesh, size 0.71: the design's mesh error shows) and must meet the target within 5 %.
"""

from __future__ import annotations

import math
import time
import warnings

from _common import machine, parser, write_csv

from skfsi import Channel, Flow, Fluid, InnerTube, Scene, Shell
from skfsi.coupling import CouplingOptions, predict_threshold
from skfsi.design import DesignSpec, design_valve
from skfsi.limits import DESIGN_ACCEPT, VALVE_L
from skfsi.mesh import GradedSpec

#: The independent re-check's flow mesh (the design's is size 1).
FINER = CouplingOptions(mesh=GradedSpec(size=0.71))

KEYS = (
    "R_mm", "h_mm", "theta_deg", "delta", "Q_cr_ml_min", "Q_cr_level0_ml_min",
    "Q_cr_level1_ml_min", "Q_cr_level3_ml_min", "Q_cr_valve_ml_min", "thin_margin", "Re_margin",
    "bistability", "bistability_margin", "Q_cr_h_minus_3pct_ml_min",
    "Q_cr_h_plus_3pct_ml_min", "S_bar", "S_Pa_per_m", "stays_inverted", "reset_Q_ml_min",
    "reset_Q_level1_ml_min", "reset_level", "reset_w_over_R", "w_inverted_zero_over_R",
    "hysteresis_ml_min", "reset_flow_solves", "in_valve", "valve_rim_reaches_lip",
)  # fmt: skip


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    targets = [dict(Q_ml_min=50.0)]
    if not args.quick:
        targets += [dict(Q_ml_min=20.0), dict(Q_ml_min=200.0), dict(Q_ml_min=50.0, theta_deg=25.0)]
        targets += [dict(Q_ml_min=50.0, in_valve=True)]
    rows = []
    for t in targets:
        spec = DesignSpec.from_lab(Rc_mm=12.5, E_MPa=1.1, **t)
        t0 = time.perf_counter()
        with warnings.catch_warnings(record=True) as said:
            warnings.simplefilter("always")
            d = design_valve(spec)
        seconds = time.perf_counter() - t0
        v = d.as_dict()
        ch = Channel(spec.Rc)
        scene = Scene(
            Shell(R=v["R"], h=v["h"], theta=v["theta"], E=spec.E, nu=spec.nu),
            ch,
            Fluid(spec.mu, spec.rho),
            Flow.from_Q(spec.Q, ch),
            InnerTube.from_xi(spec.xi, ch, VALVE_L * spec.Rc) if spec.in_valve else None,
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            again = predict_threshold(scene, 2, options=FINER).Q_cr_ml_min
        miss = again / spec.Q_ml_min - 1.0
        assert abs(miss) < DESIGN_ACCEPT, f"{t}: the level-2 threshold misses by {miss:+.2%}"
        row = {"target_ml_min": spec.Q_ml_min, "theta_fixed_deg": t.get("theta_deg", "")}
        row["independent_vs_design"] = again / v["Q_cr_ml_min"] - 1.0
        row |= {k: v[k] for k in KEYS}
        row |= {k: v["sensitivity"][k] for k in ("h", "R", "theta", "Rc")}
        row |= {"Q_cr_level2_independent_ml_min": again, "seconds": seconds}
        row["warnings"] = " | ".join(str(w.message) for w in said)
        rows.append(row)
        print(
            f"Q = {spec.Q_ml_min:5.0f} mL/min: R = {v['R_mm']:.3f} mm, h = {v['h_mm']:.4f} mm, "
            f"theta = {v['theta_deg']:.1f} deg; level 2 {v['Q_cr_ml_min']:.3f} (independent "
            f"{again:.3f}), level 3 {v['Q_cr_level3_ml_min']:.2f}; reset "
            f"{v['reset_Q_ml_min']:.2f} mL/min (level {v['reset_level']}); {seconds:.1f} s"
        )
    write_csv(args.out / "design.csv", rows)
    print(f"machine: {machine()}; {math.fsum(r['seconds'] for r in rows):.0f} s in all")


if __name__ == "__main__":
    main()

"""``skfsi loop``: the valve's pressure-flow loop."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence

from .. import schema
from ..progress import Progress
from ..scales import MM
from ..schema import Output
from .command import Command
from .files import _write, plot_file
from .flags import (
    add_scene_arguments,
    coupling_arguments,
    coupling_options,
    scene_from_arguments,
    seat_arguments,
)
from .output import Result, _said_in_flow_rates, in_flow_rates, print_report

LOOP_OUTPUTS: tuple[Output, ...] = (
    ("delta", "", "confinement R sin(theta) / Rc"),
    ("xi", "", "inner tube radius ratio Ri / Rc (--xi)"),
    ("gap_mm", "mm", "axial distance from the undeformed rim to the lip (--gap-mm)"),
    ("L_mm", "mm", "inner tube length, lip to outlet (--L-mm)"),
    ("level", "", "2 (coupled, pressure) or 3 (coupled, pressure and shear; --level)"),
    ("contact", "", "the shell's contact with the lip: face (default) or mid-surface (--contact)"),
    ("lip_mm", "mm", "the lip's wall thickness, centred on Ri, its edge a full round (--lip-mm)"),
    ("snap_Q_ml_min", "mL/min", "the open valve snaps onto the lip (or closes, see next)"),
    ("rim_reaches_lip", "", "the shell reaches the lip before snapping: closes unsnapped"),
    ("lift_Q_ml_min", "mL/min", "falling flow rate at which the seal force reaches zero"),
    ("reset_Q_ml_min", "mL/min", "reverse flow (negative) at which the cap snaps back"),
    ("hysteresis_ml_min", "mL/min", "snap_Q_ml_min - reset_Q_ml_min"),
    ("S_Pa_per_m", "Pa/m", "jump of the whole valve's pressure drop at the snap per tube length"),
    ("S_bar", "", "S / (mu Umax / Rc^2), the deformable valve (two-way coupled FE)"),
    ("S_bar_theory", "", "eq. 4 (Poiseuille in both channels) at xi, for comparison"),
    (
        "seal_force_snap_N",
        "N",
        "the lip's ring force on the sealed cap at the snap (null: no seal)",
    ),
    (
        "seal_mode",
        "",
        "where the sealed cap touches the lip at the snap: face, pin (its rim on a sharp "
        "lip) or round (its rim on the lip's round edge); null: no seal",
    ),
    ("w_snap_over_R", "", "rim displacement / R at the snap"),
    ("w_reset_over_R", "", "rim displacement / R of the inverted cap at the reset"),
    ("flow_solves", "", "Stokes solves of the whole loop"),
    ("seconds", "s", "time of the computation"),
    ("Q_ml_min", "mL/min", "per state, in the loop's order: the flow rate (array)"),
    ("branch", "", "per state: open, sealed (on the lip), lifted (inverted, off it), reset"),
    ("w_over_R", "", "per state: rim displacement / R"),
    (
        "dp_inner_Pa",
        "Pa",
        "per state: the annulus's mean pressure 0.25 Rc past the lip less the outlet's "
        "(once sealed, the pressure drop along the coaxial section)",
    ),
    ("dp_total_Pa", "Pa", "per state: pressure drop across the whole valve, inlet to outlet"),
    ("seal_force_N", "N", "per state: the lip's ring force on the cap"),
    (
        "leak_ml_min",
        "mL/min",
        "per state: the flow through the window between cap and lip into the inner tube "
        "(the lifted cap's leak; 0 sealed)",
    ),
    ("notes", "", "what the quasi-static model could not follow, and why"),
    ("plot", "", "the figure written (with --plot)"),
)


def _loop_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(
        p,
        refused={
            "Q-ml-min": "skfsi loop sweeps the flow rate itself, up to the snap and down to "
            "the reset: it takes no --Q-ml-min"
        },
    )
    p.add_argument(
        "--level",
        type=int,
        choices=(2, 3),
        default=3,
        metavar="level",
        help="2 (two-way coupled, pressure) or 3 (pressure and shear; default)",
    )
    seat_arguments(p)
    coupling_arguments(p)
    p.add_argument(
        "--plot",
        metavar="FILE",
        type=plot_file,
        default=None,
        help="write the hysteresis loop: pressure against flow rate, the branches marked",
    )


def _loop_run(args: argparse.Namespace) -> Result:
    from .. import theory
    from ..coupling.valve import predict_loop

    scene = scene_from_arguments(args)
    options = coupling_options(args)
    if scene.inner_tube is None:
        raise ValueError(
            "xi = None: skfsi loop follows the valve, it needs the inner tube's radius ratio "
            f"--xi in {schema.field('xi').scene_range}"
        )
    from ..coupling.coupled import CouplingError

    with Progress(None, "loop", keep=False) as bar:
        try:
            res = predict_loop(
                scene,
                args.level,
                options,
                progress=bar.note,
                contact=args.contact,
                lip=args.lip_mm * MM,
            )
        except CouplingError as exc:
            raise _said_in_flow_rates(exc, scene) from None
    out: Result = {
        "delta": scene.delta,
        "xi": scene.xi,
        "gap_mm": scene.gap / MM,
        "L_mm": scene.inner_tube.length / MM,
        **res.as_dict(),
    }
    out.pop("notes")
    if res.reset_Q_ml_min is not None:
        out["hysteresis_ml_min"] = res.snap_Q_ml_min - res.reset_Q_ml_min
    # the comparison with eq. 4 is the caller's: the solver does not grade itself
    out["S_bar_theory"] = theory.valve_S_bar(scene.xi)
    # said once: under "notes" (the report's "note:" lines), not again as warnings
    out["notes"] = [in_flow_rates(n, scene) for n in res.notes]
    if args.plot:
        from ..plot import loop_chart

        _write("plot", args.plot, lambda: loop_chart(res, args.plot), out)
    return out


_ARRAYS = (
    "Q_ml_min",
    "branch",
    "w_over_R",
    "dp_inner_Pa",
    "dp_total_Pa",
    "seal_force_N",
    "leak_ml_min",
)


def _loop_report(title: str, result: Result, outputs: Sequence[Output]) -> None:
    rows = {k: result.pop(k) for k in _ARRAYS}
    notes = result.pop("notes", [])
    print_report(title, result, [o for o in outputs if o[0] not in _ARRAYS + ("notes",)])
    print("  branch   Q (mL/min)   w/R      dp_inner (Pa)  dp_total (Pa)  seal (N)  leak (mL/min)")
    leak = rows["leak_ml_min"] or [math.nan] * len(rows["branch"])
    for i, br in enumerate(rows["branch"]):
        print(
            f"  {br:<7}  {rows['Q_ml_min'][i]:10.4g}  {rows['w_over_R'][i]:7.4f}  "
            f"{rows['dp_inner_Pa'][i]:13.4g}  {rows['dp_total_Pa'][i]:13.4g}  "
            f"{rows['seal_force_N'][i]:8.3g}  {leak[i]:13.4g}"
        )
    for note in notes:
        print(f"  note: {note}")


COMMAND = Command(
    "loop",
    "the valve's pressure-flow loop: open, snapped onto the lip, lifted, reset under "
    "reverse flow (needs --xi)",
    _loop_arguments,
    _loop_run,
    LOOP_OUTPUTS,
    _loop_report,
)

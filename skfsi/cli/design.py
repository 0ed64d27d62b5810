"""``skfsi design``: the valve shell that closes and seals at a target flow rate."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from .. import limits
from ..result import Output, outputs
from ..scales import MM
from .command import Command
from .flags import (
    add_scene_arguments,
    coupling_arguments,
    coupling_options,
    scene_values,
    seat_arguments,
)
from .output import Result, print_report


def design_outputs() -> tuple[Output, ...]:
    """``skfsi design``'s outputs: a :class:`~skfsi.design.Design`'s (its metadata)."""
    from ..design import Design

    return outputs(Design)


def _design_arguments(p: argparse.ArgumentParser) -> None:
    lo, hi = limits.DESIGN_THETA_RANGE_DEG
    dlo, dhi = limits.DESIGN_DELTA_RANGE
    add_scene_arguments(
        p,
        ("Q-ml-min", "Rc-mm", "E-MPa", "nu", "mu", "rho", "xi"),
        defaults={"Q-ml-min": 50.0, "xi": limits.DESIGN_XI},
        notes={
            "Q-ml-min": "the target: the valve's closing flow rate (the designed shell snaps onto "
            "the lip, in the valve)",
            "rho": "for the Reynolds number only",
            "xi": "of the valve",
        },
        ranges={"xi": f"[{limits.XI_VALVE_MIN:g}, {limits.XI_VALVE_MAX:g}]"},
        title="target, channel, material and fluid",
    )
    add_scene_arguments(
        p,
        ("R-mm", "h-mm", "theta-deg", "delta"),
        defaults={
            "R-mm": "none: free",
            "h-mm": "none: solved for",
            "theta-deg": f"none: {limits.DESIGN_THETA_DEG:g} where R is free",
            "delta": f"none: the designer's, xi + {limits.DESIGN_OVERLAP:g} and wider until the "
            "valve's loop seals",
        },
        notes={
            "R-mm": "fixes it",
            "h-mm": "fixes it",
            "theta-deg": "fixes it",
            "delta": "where R or theta is free; with both fixed and no --Rc-mm, it sets Rc",
        },
        ranges={"theta-deg": f"[{lo:g}, {hi:g}]", "delta": f"[max({dlo:g}, xi), {dhi:g}]"},
        title="the shell: fix up to two of R, h, theta (default: h is solved for)",
    )
    g = p.add_argument_group("the valve's seat")
    seat_arguments(g)
    _numerics_arguments(p.add_argument_group("numerics"))


def _numerics_arguments(g) -> None:
    """``skfsi design``'s numerics: the confirming level (or ``--within``), the reset's,
    the valve or the open channel, the correction's tolerance and the coupling's flags."""
    lv = g.add_mutually_exclusive_group()
    lv.add_argument(
        "--level",
        type=int,
        choices=(1, 2, 3),
        default=None,
        metavar="level",
        help="confirming level: 1 (shell, disk pressure; the open channel only), 2 (two-way "
        "coupled, pressure), 3 (with shear: the hierarchy's prediction; default)",
    )
    lv.add_argument(
        "--within",
        type=float,
        default=None,
        metavar="within",
        help="instead of --level: the cheapest of levels 2, 3 whose threshold is within this "
        "fraction of level 3's (from the deviations measured over the Fig. 4 grid)",
    )
    g.add_argument(
        "--reset-level",
        type=int,
        choices=(1, 2),
        default=2,
        metavar="reset_level",
        help="2 (default): the valve's loop at the confirming level gives the seal, the "
        "lift-off and the reset; 1: the shell's own reset only, no loop",
    )
    g.add_argument(
        "--in-valve",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="design on the valve's closing flow rate (the inner tube in the flow at the "
        "confirming level, 2 or 3): the default; --no-in-valve: on the open channel's",
    )
    g.add_argument(
        "--rtol",
        type=float,
        default=limits.DESIGN_RTOL,
        metavar="rtol",
        help=f"relative tolerance of the confirming correction, in (0, "
        f"{limits.DESIGN_ACCEPT}] ({limits.DESIGN_RTOL})",
    )
    g.add_argument(
        "--axisymmetric",
        action="store_true",
        help="design on the axisymmetric fold (the design of skfsi before the real path); "
        "default: on the snap along the path the shell takes (the ovalised branch's snap "
        "where the cap ovalises first, checked at the confirming level and corrected by "
        "secant steps on it; the fold stays as axisymmetric_Q_cr_ml_min)",
    )
    coupling_arguments(g)


def _design_run(args: argparse.Namespace) -> Result:
    from ..design import DesignSpec, design_valve

    spec = DesignSpec.from_columns(
        scene_values(args),
        level=args.level,
        within=args.within,
        reset_level=args.reset_level,
        rtol=args.rtol,
        in_valve=args.in_valve,
        contact=args.contact,
        lip=args.lip_mm * MM,
        axisymmetric=args.axisymmetric,
    )
    return design_valve(spec, coupling_options(args)).as_dict()


def _design_report(title: str, result: Result, outputs: Sequence[Output]) -> None:
    shown = dict(result)
    free = shown.get("free", "")
    unit = "rad" if free == "theta" else "m"
    shown["confirm_history"] = "; ".join(
        f"{r[free]:.5g} {unit} -> {r['Q_cr_ml_min']:.4g} mL/min"
        + ("" if "snap_n" not in r else f" (real path, n = {r['snap_n']})")
        for r in result.get("confirm_history", [])
    )
    sol = result.get("level1_solution") or {}
    shown["level1_solution"] = ", ".join(f"{k} {v:.5g} {unit}" for k, v in sol.items())
    print_report(title, shown, outputs)


COMMAND = Command(
    "design",
    "the valve shell that closes (snaps onto the lip, in the valve, level 3) and seals "
    "at a target flow rate: bistable, thin, Stokes; its margins, sensitivities, and "
    "from its loop the seal, S, the lift-off and the reset",
    _design_arguments,
    _design_run,
    design_outputs,
    _design_report,
)

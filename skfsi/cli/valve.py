"""``skfsi valve``: the pressure-drop jump S of the coaxial valve, rigid caps."""

from __future__ import annotations

import argparse

from .. import limits, schema
from ..checks import in_range
from ..result import Output, outputs
from ..scene import _L_WHY
from .command import Command
from .flags import (
    _CAP_RANGE,
    _cap_theta,
    _h_rim_argument,
    _mesh_spec,
    add_scene_arguments,
    scene_values,
)
from .output import Result, _warn


def valve_outputs() -> tuple[Output, ...]:
    """``skfsi valve``'s outputs: a :class:`~skfsi.reports.ValveReport`'s (its metadata)."""
    from ..reports import ValveReport

    return outputs(ValveReport)


def _valve_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(
        p,
        ("theta-deg", "Rc-mm", "xi", "L-mm"),
        defaults={"xi": 0.76, "theta-deg": 53.0},
        notes={
            "theta-deg": "of the rigid cap, whose rim sits on the inner tube (delta = xi); "
            "53: the paper's shell for xi = 0.76",
            "Rc-mm": "only the unit of --L-mm: the valve is solved in Rc",
        },
        ranges={
            "theta-deg": _CAP_RANGE,
            "xi": f"[{limits.XI_VALVE_MIN:g}, {limits.XI_VALVE_MAX:g}] (delta = xi here)",
        },
        title="the valve (dimensionless: lengths in Rc)",
    )
    p.add_argument(
        "--L",
        type=float,
        default=None,
        metavar="L",
        help=f"inner tube length / Rc, in [{limits.L_VALVE_MIN:g}, {limits.L_VALVE_MAX:g}]: "
        "the same as --L-mm L Rc, kept for scripts (10)",
    )
    _h_rim_argument(p)


def _valve_length(args: argparse.Namespace) -> float:
    """The inner tube's length in Rc: ``--L-mm`` (checked in mm, as ``skfsi loop``'s) or
    ``--L`` (in Rc), not both; default :data:`~skfsi.limits.VALVE_L`."""
    values = scene_values(args)
    L_mm, L = values["L-mm"], args.L
    if L_mm is not None and L is not None:
        raise ValueError(
            f"L = {L_mm:.6g} mm and L = {L:.6g} Rc are both given (--L-mm, --L): give one"
        )
    if L_mm is None:
        return limits.VALVE_L if L is None else L  # checked in Rc by the valve
    Rc_mm = values["Rc-mm"]
    Rc_mm = schema.check("Rc", schema.column("Rc-mm").default if Rc_mm is None else Rc_mm, lab=True)

    L_mm = in_range(
        "L",
        L_mm,
        limits.L_VALVE_MIN * Rc_mm,
        limits.L_VALVE_MAX * Rc_mm,
        lo_open=False,
        hi_open=False,
        unit=" mm",
        why=_L_WHY,
    )
    return L_mm / Rc_mm


def _valve_run(args: argparse.Namespace) -> Result:
    values = scene_values(args)
    xi = schema.check("xi", values["xi"])  # the scene's one range: the valve's
    theta = _cap_theta(values["theta-deg"])
    L = _valve_length(args)
    spec = _mesh_spec(args)
    from .. import theory
    from ..flow import valve
    from ..reports import ValveReport

    res = valve(xi, theta, L, spec)
    # the comparison with eq. 4 is the caller's: the flow solver does not grade itself
    s_th = theory.valve_S_bar(res.xi)
    out: Result = ValveReport.of(res, values["theta-deg"], s_th).as_dict()
    if abs(res.S_bar - s_th) > 0.1 * s_th:
        _warn(
            f"S_bar = {res.S_bar:.4g} over this L = {res.L:g} tube is "
            f"{100 * abs(res.S_bar / s_th - 1):.0f} % off eq. 4's {s_th:.4g}: the part that "
            f"does not grow with L (entrance = {out['entrance']:.3g} mu Umax / Rc: the two "
            "caps' different drag and the tube's ends) dominates; S_bar tends to eq. 4 for "
            f"L >> {abs(out['entrance']) / s_th:.3g}"
        )
    return out


COMMAND = Command(
    "valve",
    "pressure-drop jump S of the coaxial snapping valve, rigid caps (Stokes FE)",
    _valve_arguments,
    _valve_run,
    valve_outputs,
)

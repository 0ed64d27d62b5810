"""``skfsi theory``: the closed form's groups and critical flow rate of a scene."""

from __future__ import annotations

import argparse

from .. import schema
from ..schema import Output
from .command import Command
from .files import _write, plot_file
from .flags import (
    add_scene_arguments,
    scene_from_arguments,
)
from .output import Result


def theory_outputs() -> tuple[Output, ...]:
    """``skfsi theory``'s outputs: the scene's flow rate, a :class:`~skfsi.theory.TheoryResult`'s
    (its metadata), then the inner tube's and the chart."""
    from ..theory import TheoryResult

    return (
        Output("Q_ml_min", "mL/min", "flow rate of the scene (--Q-ml-min)"),
        *schema.outputs(TheoryResult),
        Output("xi", "", "inner tube radius ratio Ri / Rc (with --xi)"),
        Output(
            "S_bar_theory",
            "",
            "eq. 4's pressure-drop jump per length / (mu Umax / Rc^2) (with --xi)",
        ),
        Output("plot", "", "the chart written (with --plot)"),
    )


def _theory_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(p)
    p.add_argument(
        "--prefactor",
        default=None,
        metavar="prefactor",
        help="c in dp_s = c theta dp_b: a number in (0, 10], or 'table' for the measured "
        "c(theta, h/R) (default: skfsi.theory.SNAP_PREFACTOR = 0.20; the paper's is 0.16)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        type=plot_file,
        default=None,
        help="write the pressure-drop-versus-flow-rate chart (PNG, PDF, SVG, ...)",
    )


def _theory_run(args: argparse.Namespace) -> Result:
    from .. import theory

    scene = scene_from_arguments(args, levels=(0,))
    prefactor: float | str = theory.SNAP_PREFACTOR
    if args.prefactor == "table":
        prefactor = "table"
    elif args.prefactor is not None:
        try:
            prefactor = float(args.prefactor)
        except ValueError:
            raise ValueError(
                f"prefactor = {args.prefactor!r} must be a number or 'table'"
            ) from None
    res = theory.predict(scene, prefactor)
    out: Result = {"Q_ml_min": scene.scales.Q_ml_min(scene.flow.Umax), **res.as_dict()}
    if scene.xi is not None:
        out["xi"] = scene.xi
        out["S_bar_theory"] = theory.valve_S_bar(scene.xi)
    if args.plot:
        from ..plot import theory_chart

        _write("plot", args.plot, lambda: theory_chart(scene, res, args.plot), out)
    return out


COMMAND = Command(
    "theory",
    "closed-form groups and critical flow rate of a scene (microseconds)",
    _theory_arguments,
    _theory_run,
    theory_outputs,
)

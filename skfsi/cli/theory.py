"""``skfsi theory``: the closed form's groups and critical flow rate of a scene."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..result import Output, outputs, part, quantity
from ..result import Result as Report
from .command import Command
from .files import _write, plot_file
from .flags import (
    add_scene_arguments,
    scene_from_arguments,
)
from .output import PLOT, Result

if TYPE_CHECKING:
    from ..scene import Scene
    from ..theory import TheoryResult


def _theory_result() -> type:
    from ..theory import TheoryResult  # when the outputs are asked for: numpy

    return TheoryResult


@dataclass(frozen=True)
class TheoryReport(Report):
    """``skfsi theory``: a :class:`~skfsi.theory.TheoryResult` with the scene's flow rate
    in mL/min and, with an inner tube, eq. 4's jump of the valve (here, not in
    :mod:`skfsi.reports`: the command imports no FE stack)."""

    Q_ml_min: float = quantity("mL/min", "flow rate of the scene (--Q-ml-min)")
    prediction: TheoryResult = part(_theory_result)
    xi: float | None = quantity(
        "", "inner tube radius ratio Ri / Rc (with --xi)", optional=True
    )
    S_bar_theory: float | None = quantity(
        "",
        "eq. 4's pressure-drop jump per length / (mu Umax / Rc^2) (with --xi)",
        optional=True,
    )

    @classmethod
    def of(cls, res: TheoryResult, scene: Scene) -> TheoryReport:
        """The report of ``res``, the prediction for ``scene``."""
        from ..theory import valve_S_bar

        xi = scene.xi
        return cls(
            Q_ml_min=scene.scales.Q_ml_min(scene.flow.Umax),
            prediction=res,
            xi=xi,
            S_bar_theory=None if xi is None else valve_S_bar(xi),
        )


def theory_outputs() -> tuple[Output, ...]:
    """``skfsi theory``'s outputs: a :class:`TheoryReport`'s, then the chart."""
    return (*outputs(TheoryReport), PLOT)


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
    out: Result = TheoryReport.of(res, scene).as_dict()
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

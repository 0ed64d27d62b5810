"""``skfsi loop``: the valve's pressure-flow loop."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from .. import schema
from ..progress import Progress
from ..result import Output, outputs
from ..scales import MM
from .command import Command
from .files import _write, plot_file
from .flags import (
    add_scene_arguments,
    coupling_arguments,
    coupling_options,
    scene_from_arguments,
    seat_arguments,
)
from .output import Result, _said_in_flow_rates, in_flow_rates, print_report, print_table


def loop_outputs() -> tuple[Output, ...]:
    """``skfsi loop``'s outputs: a :class:`~skfsi.reports.LoopReport`'s, then the figure."""
    from ..reports import LoopReport

    return (*outputs(LoopReport), Output("plot", "", "the figure written (with --plot)"))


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
    from ..coupling.valve import predict_loop
    from ..reports import LoopReport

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
    # said once: under "notes" (the report's "note:" lines), not again as warnings
    notes = tuple(in_flow_rates(n, scene) for n in res.notes)
    out: Result = LoopReport.of(res, scene, notes).as_dict()
    if args.plot:
        from ..plot import loop_chart

        _write("plot", args.plot, lambda: loop_chart(res, args.plot), out)
    return out


_ARRAYS = (
    "branch",
    "Q_ml_min",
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
    n = len(rows["branch"])
    rows["leak_ml_min"] = rows["leak_ml_min"] or [None] * n  # none without a seal
    per_state = {o.key: o for o in outputs}
    print_table(
        [per_state[k] for k in _ARRAYS],
        [[rows[k][i] for k in _ARRAYS] for i in range(n)],
    )
    for note in notes:
        print(f"  note: {note}")


COMMAND = Command(
    "loop",
    "the valve's pressure-flow loop: open, snapped onto the lip, lifted, reset under "
    "reverse flow (needs --xi)",
    _loop_arguments,
    _loop_run,
    loop_outputs,
    _loop_report,
)

"""``skfsi sweep`` (and ``python -m skfsi.sweep``): the command of :func:`skfsi.sweep.sweep`."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from typing import Any

from ..result import Output, outputs
from ..sweep import read_grid, records, sweep
from ..sweep.summary import SweepSummary
from .command import Command
from .files import _writable, _write, figure_name, out_dir
from .flags import coupling_arguments, setting_argument
from .output import Result

HELP = "sweep a grid of scenes (CSV/TOML) over model levels; resumable, local pool or Dask"
#: What an interrupted sweep leaves (``skfsi: interrupted: ...``).
INTERRUPTED = (
    "the finished cases' records are kept and results.csv lists them; rerun the same "
    "command to compute the rest"
)


#: The outputs of :func:`run`, for the report and --help: the summary's, then the figure.
OUTPUTS = (
    *outputs(SweepSummary),
    Output("plot", "", "the figure of Q_cr against the varied columns (with --plot)"),
)


def report(title: str, result: dict[str, Any], outputs=OUTPUTS) -> None:
    """Print :func:`run`'s result for people (the command's report hook; ``--json`` for all)."""
    r = result
    levels = ", ".join(str(lv) for lv in r["levels"])
    print(f"skfsi {title}")
    if not r["computed"]:  # otherwise the counts below say what the message says
        print(f"  {r['message']}")
    print(
        f"  {r['cases']} cases (levels {levels}): {r['computed']} computed "
        f"({r['failed']} failed), {r['skipped']} skipped with records "
        f"({r['skipped_failed']} of them failures)"
    )
    if r["invalid"] or r["duplicates"]:
        print(f"  {r['invalid']} torn records recomputed, {r['duplicates']} duplicate rows")
    print(f"  records   {os.path.join(r['out'], 'records')}")
    print(f"  table     {r['results_csv']} ({r['records']} rows)")
    print(f"  executor  {r['executor']}, {r['seconds']:.3g} s")
    if r.get("warned"):
        print(f"  warnings  {r['warned']} cases (summarised above; each in its record)")
    if r.get("plot"):
        print(f"  plot      {r['plot']}")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of ``skfsi sweep`` but the coupling's (levels 2, 3), which the command
    adds (:func:`skfsi.cli.flags.coupling_arguments`: ``--acceleration``, ``--omega``,
    ``--tol``, ``--flow-size``)."""
    p.add_argument(
        "grid",
        metavar="GRID",
        help="CSV (one scene per row) or TOML file; columns are the scene flags of "
        "'skfsi theory' without the dashes, lab units (e.g. theta-deg,h-mm,Rc-mm); "
        "missing columns take the defaults (the paper's Fig. 1c experiment)",
    )
    p.add_argument(
        "--level",
        type=int,
        nargs="+",
        choices=(0, 1, 2, 3),
        default=[1],
        metavar="level",
        help="model levels, any of 0 (closed form), 1 (shell under the disk's FE pressure), "
        "2 (two-way coupled, pressure), 3 (two-way coupled, pressure and shear); default 1",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        type=out_dir,
        required=True,
        help="sweep directory: DIR/records/<key>.json per case, DIR/summary.jsonl, "
        "DIR/results.csv; rerunning on DIR computes only what has no record",
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="workers",
        help="local process pool size (default: CPU count, or this process for a sweep "
        "too small to gain from a pool); 0 runs in this process",
    )
    g.add_argument(
        "--scheduler",
        metavar="scheduler",
        default=None,
        help="address of a Dask scheduler (tcp://host:port) to run the cases on",
    )
    g.add_argument(
        "--local-cluster",
        metavar="local_cluster",
        type=int,
        default=None,
        help="start a Dask LocalCluster of this many single-threaded worker processes",
    )
    setting_argument(p, "elements")
    p.add_argument(
        "--axisymmetric",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="levels 1-3: the axisymmetric fold as the threshold (the default); "
        "--no-axisymmetric: the threshold along the path the shell takes, as skfsi snap's "
        "default (the ovalised branch's snap where a wave number crosses first; the records "
        "hold snap_n and axisymmetric_Q_cr_ml_min; about 15 times the cost where a mode "
        "crosses; part of the cases' keys)",
    )
    p.add_argument(
        "--retry-failed",
        action="store_true",
        help="recompute cases whose record is a failure (default: skip them)",
    )


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Run ``skfsi sweep`` from parsed :func:`add_arguments` flags; a JSON-ready dict."""
    return sweep(
        args.grid,
        args.level,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        local_cluster=args.local_cluster,
        elements=args.elements,
        acceleration=args.acceleration,
        tol=args.tol,
        omega=args.omega,
        flow_size=args.flow_size,
        axisymmetric=args.axisymmetric,
        retry_failed=args.retry_failed,
    )


def _sweep_arguments(p: argparse.ArgumentParser) -> None:
    add_arguments(p)
    p.add_argument(
        "--plot",
        metavar="FILE",
        type=figure_name,  # its folder may be DIR, which the sweep creates: checked in run
        default=None,
        help="draw Q_cr against the grid's varied column(s), one curve per level (PNG, PDF, "
        "SVG, ...; it may go into DIR); on a finished DIR the sweep computes nothing and "
        "only draws",
    )
    coupling_arguments(p.add_argument_group("levels 2, 3: the coupling"))


def _sweep_run(args: argparse.Namespace) -> Result:
    plot_dir = None if args.plot is None else os.path.dirname(os.path.abspath(args.plot))
    if plot_dir is not None and plot_dir != os.path.abspath(args.out):
        try:  # checked before the sweep as a FILE flag is (DIR is checked by --out)
            _writable(args.plot)
        except argparse.ArgumentTypeError as exc:
            raise ValueError(f"plot: {exc}") from None
    out = run(args)
    if args.plot:
        from ..plot import sweep_chart

        rows = read_grid(args.grid)
        varied, fixed = [], {}
        for col in dict.fromkeys(c for values, _ in rows for c in values):
            seen = {values.get(col) for values, _ in rows}
            if len(seen) > 1:
                varied.append(col)
            elif None not in seen:
                fixed[col] = seen.pop()
        pairs = records(
            args.grid,
            args.level,
            args.out,
            elements=args.elements,
            acceleration=args.acceleration,
            tol=args.tol,
            omega=args.omega,
            flow_size=args.flow_size,
            axisymmetric=args.axisymmetric,
        )
        _write("plot", args.plot, lambda: sweep_chart(pairs, varied, args.plot, fixed), out)
    return out


COMMAND = Command(
    "sweep",
    HELP,
    _sweep_arguments,
    _sweep_run,
    OUTPUTS,
    report,
    interrupted=INTERRUPTED,
)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m skfsi.sweep GRID --out DIR ...``: the ``skfsi sweep`` command on its own.

    Prints the result of :func:`run` as one JSON object; an error prints one line on
    stderr and exits with status 2, as ``skfsi`` does.
    """
    p = argparse.ArgumentParser(prog="python -m skfsi.sweep", description=HELP, allow_abbrev=False)
    add_arguments(p)
    coupling_arguments(p)
    args = p.parse_args(argv)
    try:
        result = run(args)
    except ValueError as exc:
        print(f"skfsi sweep: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result))
    return 0

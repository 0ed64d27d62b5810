"""``skfsi drag``: drag and mean pressure drop of a rigid disk or cap (Stokes FE)."""

from __future__ import annotations

import argparse
import os
import time

from .. import limits
from ..result import Output, outputs
from ..settings import setting
from .command import Command
from .files import _write, plot_file, vtu_file, vtu_names
from .flags import (
    _CAP_RANGE,
    _cap_theta,
    _h_rim_argument,
    _mesh_spec,
    add_scene_arguments,
    scene_values,
    setting_argument,
)
from .output import PLOT, VTU, Result

FLOW_UNITS = "flow quantities in units of Rc, Umax and mu Umax / Rc"


def drag_outputs() -> tuple[Output, ...]:
    """``skfsi drag``'s outputs: a :class:`~skfsi.drag_report.DragReport`'s, then the files."""
    from ..drag_report import DragReport  # on demand: it imports the flow

    return (*outputs(DragReport), VTU, PLOT)


def _drag_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(
        p,
        ("theta-deg", "delta"),
        defaults={"delta": 0.6, "theta-deg": "none: a flat disk"},
        notes={
            "delta": "the rim's radius R_p / Rc of the disk or cap",
            "theta-deg": "a spherical cap of this opening instead of a flat disk",
        },
        ranges={"delta": f"(0, {limits.DELTA_FE_MAX:g}]", "theta-deg": _CAP_RANGE},
        title="the obstacle (dimensionless: lengths in Rc)",
    )
    setting_argument(p, "rtol")
    _h_rim_argument(p)
    p.add_argument(
        "--vtu",
        metavar="PATH",
        type=vtu_file,
        default=None,
        help="write mesh and fields to PATH.vtu, or to PATH/drag.vtu for a folder",
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        type=plot_file,
        default=None,
        help="write streamlines over |u| and pressure contours (Fig. 1b style)",
    )


def _drag_run(args: argparse.Namespace) -> Result:
    # the flow models' ranges, narrower than the scene's: checked first, so that an
    # error states one range whatever the value
    values = scene_values(args)
    delta = limits.flow_delta(values["delta"])
    theta = _cap_theta(values["theta-deg"])
    rtol = setting("rtol").check(args.rtol)
    from ..drag_report import DragReport
    from ..flow import drag, drag_to_tolerance
    from ..mesh import write_vtu

    t0 = time.perf_counter()
    est = None
    if args.h_rim is None:  # graded meshes, refined to rtol
        est = drag_to_tolerance(delta, theta, rtol)
        sol = est.solution
    else:  # the structured mesh asked for: one solve, no estimate
        spec = _mesh_spec(args)
        sol = drag(delta, theta, spec)
    seconds = time.perf_counter() - t0
    out: Result = DragReport.of(
        sol, est, delta, values["theta-deg"], args.h_rim, rtol, seconds
    ).as_dict()
    if args.vtu:
        fields = {
            "u_x": sol.u[sol.basis_u.nodal_dofs[0]],
            "u_r": sol.u[sol.basis_u.nodal_dofs[1]],
            "p": sol.p_vertices,
        }
        (path,) = vtu_names(args.vtu, "drag", [""])
        if path != args.vtu:  # a folder: made as --out is
            os.makedirs(args.vtu, exist_ok=True)
        _write("vtu", path, lambda: write_vtu(path, sol.tube, fields), out)
    if args.plot:
        from ..plot import flow_chart

        _write("plot", args.plot, lambda: flow_chart(sol, args.plot), out)
    return out


COMMAND = Command(
    "drag",
    "drag and mean pressure drop of a rigid disk or cap in Poiseuille flow (Stokes FE)",
    _drag_arguments,
    _drag_run,
    drag_outputs,
)

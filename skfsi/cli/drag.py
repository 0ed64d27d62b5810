"""``skfsi drag``: drag and mean pressure drop of a rigid disk or cap (Stokes FE)."""

from __future__ import annotations

import argparse
import os
import time

from .. import limits
from ..checks import in_range
from ..schema import Output
from .command import Command
from .files import _write, plot_file, vtu_file, vtu_names
from .flags import (
    _CAP_RANGE,
    _cap_theta,
    _h_rim_argument,
    _mesh_spec,
    add_scene_arguments,
    scene_values,
)
from .output import Result

FLOW_UNITS = "flow quantities in units of Rc, Umax and mu Umax / Rc"

DRAG_OUTPUTS: tuple[Output, ...] = (
    ("delta", "", "confinement R_p / Rc"),
    ("theta_deg", "deg", "opening of the cap (null: the flat disk)"),
    ("mesh", "", "graded (Delaunay, refined to rtol) or structured (with --h-rim)"),
    ("h_rim", "Rc", "element size at the rim of the structured mesh (with --h-rim)"),
    ("rtol", "", "the target relative error of Gamma (graded meshes)"),
    (
        "gamma",
        "",
        "measured confinement factor drag / (16 mu Umax R_p): on the graded meshes the "
        "adjoint-corrected one (the next element degree's drag)",
    ),
    ("gamma_error_estimate", "", "estimated relative error of gamma (null: structured)"),
    ("gamma_uncorrected", "", "the mesh's own Gamma, before the adjoint correction"),
    (
        "gamma_uncorrected_error_estimate",
        "",
        "estimated relative error of gamma_uncorrected (null: structured)",
    ),
    ("gamma_corrected", "", "gamma, the adjoint-corrected drag (null: structured)"),
    ("gamma_pressure", "", "the part of gamma_uncorrected from the pressure (projected)"),
    ("gamma_shear", "", "the part of gamma_uncorrected from the viscous traction"),
    ("gamma_series", "", "eq. 2's series for the disk, for comparison"),
    ("gamma_traction", "", "Gamma from integrating the traction over the obstacle"),
    ("dp", "mu Umax/Rc", "mean pressure drop across the obstacle, drag / (pi R_p^2)"),
    ("dp_inlet_outlet", "mu Umax/Rc", "mean inlet pressure minus mean outlet pressure"),
    ("dofs", "", "velocity and pressure unknowns (of the finest mesh)"),
    ("mesh_min_angle_deg", "deg", "smallest angle of the mesh's triangles"),
    ("seconds", "s", "time of meshing and solving (all meshes)"),
    ("seconds_stages", "s", "time per stage"),
    ("vtu", "", "the mesh and fields written (with --vtu)"),
    ("plot", "", "the chart written (with --plot)"),
)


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
    p.add_argument(
        "--rtol",
        type=float,
        default=1e-3,
        metavar="rtol",
        help="target relative error of Gamma on the graded meshes, in [1e-5, 0.1] (1e-3): "
        "the mesh is refined until the estimate is below it",
    )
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
    rtol = in_range("rtol", args.rtol, 1e-5, 0.1, lo_open=False, hi_open=False)
    from .. import theory
    from ..flow import drag, drag_parts, drag_to_tolerance
    from ..mesh import write_vtu

    t0 = time.perf_counter()
    est = None
    if args.h_rim is None:  # graded meshes, refined to rtol
        est = drag_to_tolerance(delta, theta, rtol)
        sol, mesh = est.solution, "graded"
    else:  # the structured mesh asked for: one solve, no estimate
        spec = _mesh_spec(args)
        sol, mesh = drag(delta, theta, spec), "structured"
    seconds = time.perf_counter() - t0
    pressure, shear = drag_parts(sol)
    scale = 16 * sol.R_p
    out: Result = {
        "delta": delta,
        "theta_deg": values["theta-deg"],
        "mesh": mesh,
        "h_rim": args.h_rim,
        "rtol": rtol if args.h_rim is None else None,
        "gamma": sol.gamma if est is None else est.gamma,
        "gamma_error_estimate": None if est is None else est.gamma_error_estimate,
        "gamma_uncorrected": sol.gamma,
        "gamma_uncorrected_error_estimate": (
            None if est is None else est.gamma_uncorrected_error_estimate
        ),
        "gamma_corrected": None if est is None else est.gamma_corrected,
        "gamma_pressure": pressure / scale,
        "gamma_shear": shear / scale,
        "gamma_series": theory.gamma(delta),
        "gamma_traction": sol.drag_traction / scale,
        "dp": sol.dp,
        "dp_inlet_outlet": sol.pressure_drop(),
        "dofs": sol.dofs,
        "mesh_min_angle_deg": sol.tube.quality()["min_angle_deg"],
        "seconds": seconds,
        "seconds_stages": sol.seconds,
    }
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
    DRAG_OUTPUTS,
)

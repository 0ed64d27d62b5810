"""The ``skfsi`` command.

Each subcommand is one ``(name, help, add_arguments, run)`` entry of ``COMMANDS``;
``run(args)`` returns a JSON-serialisable dict, which is printed as JSON with
``--json`` or as an aligned table otherwise. Errors print one line
``skfsi: error: ...`` on stderr and exit with status 2, warnings print
``skfsi: warning: ...`` and are also listed under ``"warnings"`` in the JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

from . import __version__
from .scene import Channel, Flow, Fluid, InnerTube, Scene, Shell

Result = dict[str, Any]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage dump
        self.exit(2, f"skfsi: error: {message} (see '{self.prog} --help')\n")


def add_scene_arguments(p: argparse.ArgumentParser) -> None:
    """Scene flags in lab units; defaults are the paper's Fig. 1c experiment."""
    g = p.add_argument_group("scene (defaults: the paper's Fig. 1c experiment)")
    g.add_argument("--R-mm", type=float, default=15.0, help="shell radius R, mm (15)")
    g.add_argument("--h-mm", type=float, default=0.23, help="shell thickness h, mm (0.23)")
    g.add_argument(
        "--theta-deg", type=float, default=30.0, help="opening half-angle theta, deg (30)"
    )
    g.add_argument("--Rc-mm", type=float, default=12.5, help="tube radius Rc, mm (12.5)")
    g.add_argument("--E-MPa", type=float, default=1.1, help="Young's modulus E, MPa (1.1)")
    g.add_argument("--nu", type=float, default=0.5, help="Poisson ratio nu (0.5)")
    g.add_argument(
        "--sc-deg",
        type=float,
        default=0.0,
        help="colatitude of the rod-clamped pole region s_c, deg (0)",
    )
    g.add_argument("--mu", type=float, default=1.0, help="viscosity mu, Pa s (1)")
    g.add_argument("--rho", type=float, default=970.0, help="density rho, kg/m^3 (970)")
    g.add_argument("--Q-ml-min", type=float, default=100.0, help="flow rate Q, mL/min (100)")
    g.add_argument(
        "--xi", type=float, default=None, help="coaxial inner tube radius ratio xi = Ri/Rc (none)"
    )
    g.add_argument("--L-mm", type=float, default=None, help="inner tube length, mm (default 10 Rc)")


def scene_from_arguments(args: argparse.Namespace) -> Scene:
    channel = Channel.from_lab(args.Rc_mm)
    inner = None
    if args.xi is not None:
        length = 10.0 * channel.Rc if args.L_mm is None else args.L_mm * 1e-3
        inner = InnerTube.from_xi(args.xi, channel, length)
    return Scene(
        shell=Shell.from_lab(
            args.R_mm, args.h_mm, args.theta_deg, args.E_MPa, args.nu, args.sc_deg
        ),
        channel=channel,
        fluid=Fluid(mu=args.mu, rho=args.rho),
        flow=Flow.from_lab(args.Q_ml_min, channel),
        inner_tube=inner,
    )


# --- theory -----------------------------------------------------------------


def _theory_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(p)
    p.add_argument(
        "--prefactor",
        default=None,
        help="c in dp_s = c theta dp_b: a number, or 'table' for the measured c(theta, h/R) "
        "(default: skfsi.theory.SNAP_PREFACTOR = 0.20; the paper's is 0.16)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        default=None,
        help="write the pressure-drop-versus-flow-rate chart (PNG, PDF, SVG)",
    )


def _theory_run(args: argparse.Namespace) -> Result:
    from . import theory

    scene = scene_from_arguments(args)
    if args.prefactor is None:
        prefactor = theory.SNAP_PREFACTOR
    elif args.prefactor == "table":
        prefactor = theory.snap_prefactor(scene.shell.theta, scene.h_over_R)
    else:
        try:
            prefactor = float(args.prefactor)
        except ValueError:
            raise ValueError(
                f"prefactor = {args.prefactor!r} must be a number or 'table'"
            ) from None
    res = theory.predict(scene, prefactor)
    out: Result = res.as_dict()
    if scene.xi is not None:
        out["xi"] = scene.xi
        out["S_bar_theory"] = theory.valve_S_bar(scene.xi)
    if args.plot:
        from .plot import theory_chart

        theory_chart(scene, res, args.plot)
        out["plot"] = args.plot
    return out


# --- shell ------------------------------------------------------------------


def _shell_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--theta-deg", type=float, default=60.0, help="opening half-angle, deg (60)")
    p.add_argument("--R-over-h", type=float, default=50.0, help="R/h (50)")
    p.add_argument("--nu", type=float, default=0.5, help="Poisson ratio (0.5)")
    p.add_argument(
        "--sc-deg",
        type=float,
        default=0.0,
        help="colatitude of the rod-clamped pole region, deg (0: point support)",
    )
    p.add_argument(
        "--elements",
        type=int,
        default=None,
        help="number of elements (default: resolves sqrt(h R), see docs)",
    )
    p.add_argument(
        "--rim",
        choices=("free", "clamped"),
        default="free",
        help="free: the paper's pole-held cap, pressure on the concave side; "
        "clamped: the classical clamped cap, pressure on the convex side",
    )
    p.add_argument("--E-MPa", type=float, default=1.1, help="E for the output in Pa, MPa (1.1)")
    p.add_argument("--R-mm", type=float, default=15.0, help="R for the output in mm (15)")
    p.add_argument(
        "--plot",
        metavar="FILE",
        default=None,
        help="write the dp(w) curve with shapes (PNG, PDF, SVG)",
    )


def _shell_run(args: argparse.Namespace) -> Result:
    from .checks import in_range, positive
    from .shell import shell_snap

    R_over_h = in_range("R/h", args.R_over_h, 5.0, 1e5, lo_open=False, hi_open=False)
    R_mm = positive("R", args.R_mm, " mm")
    shell = Shell.from_lab(R_mm, R_mm / R_over_h, args.theta_deg, args.E_MPa, args.nu, args.sc_deg)
    res = shell_snap(shell, elements=args.elements, rim=args.rim)
    snap = res.snapping
    out: Result = {
        "theta_deg": args.theta_deg,
        "R_over_h": R_over_h,
        "nu": args.nu,
        "sc_deg": args.sc_deg,
        "rim": args.rim,
        "elements": snap.model.elements,
        "dp_s_over_E": res.dp_s_over_E,
        "dp_s_over_dp_b": snap.lam_s,
        "prefactor": res.prefactor,
        "w_s_over_R": res.w_s_over_R,
        "bistable": res.bistable,
        "w_snapped_over_R": res.w_snapped_over_R,
        "dp_s_Pa": res.dp_s,
        "seconds": res.seconds,
    }
    if args.plot:
        from .plot import shell_chart

        shell_chart(snap, args.plot)
        out["plot"] = args.plot
    return out


# --- drag -------------------------------------------------------------------


def _mesh_spec(args: argparse.Namespace):
    """The flow mesh of ``--h-rim`` (default: skfsi.mesh.MeshSpec())."""
    from .mesh import MeshSpec

    return MeshSpec() if args.h_rim is None else MeshSpec(h_rim=args.h_rim)


def _drag_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--delta", type=float, default=0.6, help="confinement R_p / Rc (0.6)")
    p.add_argument(
        "--theta-deg",
        type=float,
        default=None,
        help="a spherical cap of this opening instead of a flat disk, deg",
    )
    p.add_argument(
        "--h-rim",
        type=float,
        default=None,
        help="element size at the rim / Rc (default skfsi.mesh.MeshSpec)",
    )
    p.add_argument("--vtu", metavar="FILE", default=None, help="write mesh and fields (VTU)")
    p.add_argument(
        "--plot",
        metavar="FILE",
        default=None,
        help="write streamlines over |u| and pressure contours (Fig. 1b style)",
    )


def _drag_run(args: argparse.Namespace) -> Result:
    import math

    from . import theory
    from .flow import drag
    from .mesh import write_vtu

    theta = None if args.theta_deg is None else math.radians(args.theta_deg)
    spec = _mesh_spec(args)
    t0 = time.perf_counter()
    sol = drag(args.delta, theta, spec)
    seconds = time.perf_counter() - t0
    out: Result = {
        "delta": args.delta,
        "theta_deg": args.theta_deg,
        "gamma": sol.gamma,
        "gamma_series": theory.gamma(args.delta),
        "gamma_traction": sol.drag_traction / (16 * args.delta),
        "gamma_pressure": sol.drag_pressure / (16 * args.delta),
        "dp": sol.dp,
        "dp_inlet_outlet": sol.pressure_drop(),
        "dofs": sol.dofs,
        "seconds": seconds,
        "seconds_stages": sol.seconds,
    }
    if args.vtu:
        write_vtu(
            args.vtu,
            sol.tube,
            {
                "u_x": sol.u[sol.basis_u.nodal_dofs[0]],
                "u_r": sol.u[sol.basis_u.nodal_dofs[1]],
                "p": sol.p,
            },
        )
        out["vtu"] = args.vtu
    if args.plot:
        from .plot import flow_chart

        flow_chart(sol, args.plot)
        out["plot"] = args.plot
    return out


# --- valve ------------------------------------------------------------------


def _valve_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--xi", type=float, default=0.76, help="inner tube radius ratio Ri/Rc (0.76)")
    p.add_argument(
        "--theta-deg",
        type=float,
        default=53.0,
        help="opening of the rigid cap, deg (53, the paper's shell for xi = 0.76)",
    )
    p.add_argument("--L", type=float, default=10.0, help="inner tube length / Rc (10)")
    p.add_argument("--h-rim", type=float, default=None, help="element size at the rim / Rc")


def _valve_run(args: argparse.Namespace) -> Result:
    import math

    from . import theory
    from .flow import valve

    spec = _mesh_spec(args)
    res = valve(args.xi, math.radians(args.theta_deg), args.L, spec)
    out: Result = res.as_dict()
    out["theta_deg"] = args.theta_deg
    del out["theta"]
    # the comparison with eq. 4 is the caller's: the flow solver does not grade itself
    out["S_bar_theory"] = theory.valve_S_bar(res.xi)
    out["entrance"] = (res.S_bar - out["S_bar_theory"]) * res.L
    return out


# --- snap -------------------------------------------------------------------


def _snap_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(p)
    p.add_argument(
        "--level",
        type=int,
        nargs="+",
        choices=(0, 1, 2, 3),
        default=[0, 1, 2, 3],
        help="model levels (0 closed form, 1 shell under the disk's FE pressure, 2 two-way "
        "coupled pressure, 3 two-way coupled pressure and shear); default all",
    )
    p.add_argument(
        "--acceleration",
        choices=("iqn-ils", "aitken", "constant"),
        default="iqn-ils",
        help="relaxation of the coupling's fixed point (iqn-ils)",
    )
    p.add_argument(
        "--tol",
        type=float,
        default=1e-4,
        help="coupling tolerance: relative change of the interface traction per pass (1e-4)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        default=None,
        help="write the flow rate along the coupled path, shapes and traction at the threshold",
    )


def _snap_run(args: argparse.Namespace) -> Result:
    from .coupling import CouplingOptions, predict_threshold

    scene = scene_from_arguments(args)
    options = CouplingOptions(acceleration=args.acceleration, tol=args.tol)
    results = {lv: predict_threshold(scene, lv, options=options) for lv in sorted(set(args.level))}
    out: Result = {
        "delta": scene.delta,
        "h_over_R": scene.h_over_R,
        "theta_deg": args.theta_deg,
        "Q_ml_min": args.Q_ml_min,
        "cauchy": scene.cauchy,
        "levels": {str(lv): r.as_dict() for lv, r in results.items()},
    }
    for lv, r in results.items():
        # does the scene's own flow rate exceed this level's threshold?
        out["levels"][str(lv)]["snaps_at_Q"] = bool(scene.flow.Umax >= r.Umax_cr)
    if args.plot:
        from .plot import snap_chart

        snap_chart(scene, results, args.plot)
        out["plot"] = args.plot
    return out


Command = tuple[
    str, str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], Result]
]

COMMANDS: list[Command] = [
    (
        "snap",
        "snapping threshold of a scene per model level, up to the two-way coupled FSI",
        _snap_arguments,
        _snap_run,
    ),
    (
        "theory",
        "closed-form groups and critical flow rate of a scene (microseconds)",
        _theory_arguments,
        _theory_run,
    ),
    (
        "shell",
        "snapping pressure of the cap under uniform live pressure (milliseconds)",
        _shell_arguments,
        _shell_run,
    ),
    (
        "drag",
        "drag and mean pressure drop of a rigid disk or cap in Poiseuille flow (Stokes FE)",
        _drag_arguments,
        _drag_run,
    ),
    (
        "valve",
        "pressure-drop jump S of the coaxial snapping valve, rigid caps (Stokes FE)",
        _valve_arguments,
        _valve_run,
    ),
]


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="skfsi",
        description="Flow-induced snap-through of a pole-held spherical shell in Stokes pipe "
        "flow (Ledda et al.). SI inside; lab units (mm, MPa, mL/min, deg) in flag names.",
    )
    parser.add_argument("--version", action="version", version=f"skfsi {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name, help_, add_arguments, run in COMMANDS:
        p = sub.add_parser(name, help=help_, description=help_)
        p.add_argument("--json", action="store_true", help="print one JSON object")
        add_arguments(p)
        p.set_defaults(run=run)
    return parser


def _format(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def _print_table(result: Result) -> None:
    width = max(len(k) for k in result)
    for key, value in result.items():
        if key == "warnings":
            continue
        print(f"{key:<{width}}  {_format(value)}")


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result = args.run(args)
        except (ValueError, ArithmeticError) as exc:
            # ArithmeticError covers skfsi's ConvergenceError and float overflows.
            print(f"skfsi: error: {exc}", file=sys.stderr)
            return 2
    messages = [str(w.message) for w in caught if w.category.__module__.startswith("skfsi")]
    for m in messages:
        print(f"skfsi: warning: {m}", file=sys.stderr)
    if args.json:
        result["warnings"] = messages
        print(json.dumps(result, default=str))
    else:
        _print_table(result)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

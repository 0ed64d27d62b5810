"""The ``skfsi`` command.

Each subcommand is one :class:`Command` of ``COMMANDS`` (name, help, arguments, run,
outputs, report); ``run(args)`` returns a JSON-serialisable dict. With ``--json`` it is
printed as one strict JSON object (no NaN or Infinity: a non-finite number becomes
``null`` with a warning); without, as a short report with units and a one-line meaning
per quantity, taken from ``outputs`` (:class:`skfsi.schema.Output` records: key, unit,
meaning; also listed in the command's ``--help``). A command without ``outputs`` prints
its keys and values.

Every input gets an answer: errors print one line ``skfsi: error: ...`` on stderr and
exit with status 2 (bad input is a ``ValueError`` naming the parameter; a solver that
does not converge is a :class:`~skfsi.checks.ConvergenceError`), warnings print
``skfsi: warning: ...`` and are also listed under ``"warnings"`` in the JSON. Output
files are checked (directory, permission, suffix) while the flags are parsed, before
anything is computed; one that still fails to write (disk full) leaves the result
printed, an error line and exit status 1. Ctrl-C prints one line ``skfsi: interrupted``
and exits with 130. Work that takes more than a few seconds (coupled levels, sweeps,
designs) shows a progress line on stderr where stdout and stderr are terminals, never
with ``--json`` (:mod:`skfsi.progress`). Any other exception is a bug and shows its
traceback.

Flags carry their parameter symbol as ``metavar`` (``--R-mm R``): error messages start
with it, and ``tests/test_cli_fuzz.py`` relies on that to fuzz every flag of every
command in ``COMMANDS``. Path flags use the ``metavar`` ``FILE``.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import math
import os
import re
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from . import __version__, limits, progress, schema
from . import sweep as _sweep
from .checks import ConvergenceError, SkfsiWarning, in_range, integer
from .progress import Progress
from .scales import MM
from .scene import Scene, Shell, resolve_lab
from .schema import Output
from .sweep import out_dir

Result = dict[str, Any]


class _Parser(argparse.ArgumentParser):
    #: The subcommand whose outputs the epilog lists, built when help is asked for
    #: (a result type's metadata may live in a module slow to import).
    command: Command | None = None

    def error(self, message: str) -> None:  # one line, no usage dump
        self.exit(2, f"skfsi: error: {message} (see '{self.prog} --help')\n")

    def format_help(self) -> str:
        if self.command is not None and self.epilog is None:
            self.epilog = epilog(self.command.output_list())
        return super().format_help()


def coupling_arguments(p) -> None:
    """The two-way coupling's flags (levels 2 and 3): ``--acceleration``, ``--omega``,
    ``--tol`` and the flow mesh's ``--flow-size``."""
    p.add_argument(
        "--acceleration",
        choices=limits.ACCELERATIONS,
        default=limits.ACCELERATION,
        help=f"relaxation of the coupling's fixed point ({limits.ACCELERATION})",
    )
    lo, hi = limits.OMEGA_RANGE
    p.add_argument(
        "--omega",
        type=float,
        default=None,
        metavar="omega",
        help=f"relaxation factor, in ({lo:g}, {hi:g}): constant's fixed factor, aitken's and "
        "iqn-ils's first (default 1: a plain first pass; constant 1 is unrelaxed staggering)",
    )
    p.add_argument(
        "--tol",
        type=float,
        default=limits.COUPLING_TOL,
        metavar="tol",
        help=f"coupling tolerance, in (0, {limits.COUPLING_TOL_MAX}): change of the "
        f"interface traction per pass, relative ({limits.COUPLING_TOL})",
    )
    lo, hi = limits.FLOW_SIZE_RANGE
    p.add_argument(
        "--flow-size",
        type=float,
        default=None,
        metavar="flow_size",
        help=f"size factor of the graded flow mesh, in [{lo:g}, {hi:g}]: all elements scale "
        "with it, halve it to refine (default 1: the drag to ~1e-4; dofs ~ size^-2)",
    )


def coupling_options(args: argparse.Namespace):
    """The :class:`~skfsi.coupling.CouplingOptions` of :func:`coupling_arguments`' flags."""
    from .coupling import CouplingOptions
    from .mesh import GradedSpec

    mesh = None
    if args.flow_size is not None:
        lo, hi = limits.FLOW_SIZE_RANGE
        size = in_range(
            "flow_size",
            args.flow_size,
            lo,
            hi,
            lo_open=False,
            hi_open=False,
            why="skfsi.limits.FLOW_SIZE_RANGE",
        )
        mesh = GradedSpec(size=size)
    return CouplingOptions(
        acceleration=args.acceleration, omega=args.omega, tol=args.tol, mesh=mesh
    )


def modes_argument(p, what: str) -> None:
    """``--modes N``: the harmonic bifurcation check (:mod:`skfsi.shell.harmonic`)."""
    p.add_argument(
        "--modes",
        type=int,
        nargs="?",
        const=limits.HARMONIC_MODES,
        default=None,
        metavar="modes",
        help=f"also check {what} for harmonic bifurcation: wave numbers n = 1 to N (and on "
        "while the eigenvalue at the fold still falls), in [1, "
        f"{limits.HARMONIC_MODES_MAX}] (skfsi.limits.HARMONIC_MODES_MAX); --modes alone: "
        f"N = {limits.HARMONIC_MODES}; default: no check",
    )


def _modes(args: argparse.Namespace) -> int | None:
    """``--modes`` checked (None: not given)."""
    if args.modes is None:
        return None
    from .shell.harmonic import check_modes

    return check_modes(args.modes)


def _warn(message: str) -> None:
    warnings.warn(message, SkfsiWarning, stacklevel=2)


# --- output files: checked while parsing, before computing ---------------------------


def _writable(path: str) -> str:
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise argparse.ArgumentTypeError(f"{path!r} is a directory, not a file")
    if not os.path.isdir(folder):
        raise argparse.ArgumentTypeError(f"directory {folder!r} of {path!r} does not exist")
    if not os.access(folder, os.W_OK) or (os.path.exists(path) and not os.access(path, os.W_OK)):
        raise argparse.ArgumentTypeError(f"{path!r} is not writable")
    return path


def plot_file(path: str) -> str:
    """A writable figure path whose suffix matplotlib can write (PNG, PDF, SVG, ...)."""
    return _writable(figure_name(path))


def figure_name(path: str) -> str:
    """``path`` if its suffix names a figure format matplotlib writes."""
    from matplotlib.backend_bases import FigureCanvasBase  # only when --plot is given

    kinds = sorted(FigureCanvasBase.get_supported_filetypes())
    suffix = os.path.splitext(path)[1].lower().lstrip(".")
    if suffix not in kinds:
        raise argparse.ArgumentTypeError(
            f"{path!r}: the suffix must name a figure format ({', '.join(kinds)})"
        )
    return path


def vtu_file(path: str) -> str:
    """A writable ``.vtu`` path (the format :func:`skfsi.mesh.read_vtu` reads back)."""
    if os.path.splitext(path)[1].lower() != ".vtu":
        raise argparse.ArgumentTypeError(f"{path!r}: the suffix must be .vtu")
    return _writable(path)


def _write(
    kind: str, path: str, write: Callable[[], None], out: Result, many: bool = False
) -> None:
    """Write an output file and note it in ``out[kind]`` (a list with ``many``). A failure
    (disk full, ...) keeps the result but is an error: ``main`` prints it and exits 1."""
    try:
        write()
    except OSError as exc:
        _FAILED_WRITES.append(f"the {kind} {path!r} was not written: {exc}")
    else:
        if many:
            out.setdefault(kind, []).append(path)
        else:
            out[kind] = path


#: The output files that failed to write during the current command (``main`` resets it).
_FAILED_WRITES: list[str] = []


# --- scene flags ----------------------------------------------------------------------


def add_scene_arguments(p: argparse.ArgumentParser) -> None:
    """The scene flags, one per column of :data:`skfsi.schema.COLUMNS`, in lab units.

    Their defaults (the paper's Fig. 1c experiment) are the schema's, applied by
    :func:`scene_from_arguments`: the parsed value of a flag not given is None, so that a
    derived input (``--delta``) can tell whether the field it solves (``--Rc-mm``) was
    given too.
    """
    g = p.add_argument_group("scene (defaults: the paper's Fig. 1c experiment)")
    for c in schema.COLUMNS:
        g.add_argument(
            f"--{c.flag}", type=float, default=None, metavar=c.symbol, help=schema.help_text(c)
        )


def scene_inputs(args: argparse.Namespace) -> tuple[dict[str, float | None], Scene]:
    """``(lab, scene)`` of the scene flags (:func:`skfsi.scene.resolve_lab`)."""
    return resolve_lab({c.flag: getattr(args, c.flag.replace("-", "_")) for c in schema.COLUMNS})


def scene_from_arguments(args: argparse.Namespace) -> Scene:
    """The scene of the flags of :func:`add_scene_arguments`."""
    return scene_inputs(args)[1]


# --- theory -----------------------------------------------------------------


def theory_outputs() -> tuple[Output, ...]:
    """``skfsi theory``'s outputs: the scene's flow rate, a :class:`~skfsi.theory.TheoryResult`'s
    (its metadata), then the inner tube's and the chart."""
    from .theory import TheoryResult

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
    from . import theory

    scene = scene_from_arguments(args)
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
        from .plot import theory_chart

        _write("plot", args.plot, lambda: theory_chart(scene, res, args.plot), out)
    return out


# --- shell ------------------------------------------------------------------

_SHELL_INPUTS: tuple[Output, ...] = (
    ("theta_deg", "deg", "opening half-angle"),
    ("R_over_h", "", "radius over thickness"),
    ("nu", "", "Poisson ratio"),
    ("sc_deg", "deg", "colatitude of the rod-clamped pole region"),
    ("rim", "", "free: pole-held cap, pressure on the concave side; clamped: classical cap"),
)
#: The outputs of a ShellSnap that ``skfsi shell`` reports as they are.
_SHELL_SNAP_KEYS = (
    "elements",
    "dp_s_over_E",
    "dp_s_over_dp_b",
    "prefactor",
    "w_s_over_R",
    "bistable",
    "w_snapped_over_R",
)
_SHELL_LAB: tuple[Output, ...] = (
    ("R_mm", "mm", "shell radius (--R-mm)"),
    ("h_mm", "mm", "shell thickness R / (R/h)"),
    ("E_MPa", "MPa", "Young's modulus (--E-MPa)"),
    ("dp_s_Pa", "Pa", "snapping pressure for this E"),
    ("w_s_mm", "mm", "displacement at the snap for this R"),
    ("w_snapped_mm", "mm", "displacement of the snapped state for this R"),
)
_SHELL_HARMONIC: tuple[Output, ...] = (
    (
        "axisymmetric_holds",
        "",
        "with --modes: no wave number n >= 1 becomes unstable before the snap",
    ),
    ("asymmetric_n", "", "with --modes: the wave number that becomes unstable first (null: none)"),
    (
        "asymmetric_dp_over_dp_s",
        "",
        "with --modes: its bifurcation pressure over the axisymmetric snapping pressure",
    ),
    ("asymmetric_dp_Pa", "Pa", "with --modes: the bifurcation pressure for this E"),
    ("asymmetric_w_over_R", "", "with --modes: rim (free) or apex displacement there / R"),
    (
        "koiter_b",
        "",
        "with --modes: Koiter's post-buckling coefficient of that bifurcation, lam/lam_c = 1 + "
        "b xi^2 with xi the mode's largest normal deflection over h (< 0: unstable)",
    ),
    ("koiter_alpha", "", "with --modes: its imperfection factor (1 for membrane prebuckling)"),
    ("imperfection_over_h", "", "with --modes: the imperfection amplitude of the estimate, / h"),
    (
        "imperfect_dp_over_dp_s",
        "",
        "with --modes, b < 0: Koiter's 2/3-power estimate of the snap of a shell with that "
        "imperfection in the mode's shape, over the axisymmetric snapping pressure",
    ),
    ("modes_scanned", "", "with --modes: the highest wave number checked"),
    ("scan_stopped", "", "with --modes: where and why the scan over n stopped"),
    (
        "eigenvalues_at_fold",
        "E h/R^2",
        "with --modes: each n's smallest eigenvalue of its tangent at the snap (n = 0: zero, "
        "the fold)",
    ),
    ("harmonic_seconds", "s", "with --modes: time of the check"),
)
_SHELL_AFTER: tuple[Output, ...] = (
    ("seconds", "s", "time of the computation"),
    ("plot", "", "the chart written (with --plot)"),
)


def shell_outputs() -> tuple[Output, ...]:
    """``skfsi shell``'s outputs: its inputs, a :class:`~skfsi.shell.ShellSnap`'s outputs
    (their metadata), the same in the lab units of ``--R-mm`` and ``--E-MPa``."""
    from .shell import ShellSnap

    snap = {o.key: o for o in schema.outputs(ShellSnap)}
    return (
        *_SHELL_INPUTS,
        *(snap[k] for k in _SHELL_SNAP_KEYS),
        *_SHELL_LAB,
        *_SHELL_HARMONIC,
        *_SHELL_AFTER,
    )


def _shell_arguments(p: argparse.ArgumentParser) -> None:
    lo, hi = 1.0 / limits.H_OVER_R_MAX, 1.0 / limits.H_OVER_R_MIN
    p.add_argument(
        "--theta-deg",
        type=float,
        default=60.0,
        metavar="theta",
        help="opening half-angle, deg, in (0, 180) (60)",
    )
    p.add_argument(
        "--R-over-h", type=float, default=50.0, metavar="R/h", help=f"R/h, in [{lo:g}, {hi:g}] (50)"
    )
    p.add_argument("--nu", type=float, default=0.5, metavar="nu", help="Poisson ratio (0.5)")
    p.add_argument(
        "--sc-deg",
        type=float,
        default=0.0,
        metavar="s_c",
        help="colatitude of the rod-clamped pole region, deg (0: point support)",
    )
    p.add_argument(
        "--elements",
        type=int,
        default=None,
        metavar="elements",
        help="number of elements, at most skfsi.limits.SHELL_ELEMENTS_MAX = "
        f"{limits.SHELL_ELEMENTS_MAX} (default: 5 per bending length sqrt(h R) and at least "
        "32, which gives dp_s to ~1e-5: skfsi.shell.default_elements)",
    )
    p.add_argument(
        "--rim",
        choices=("free", "clamped"),
        default="free",
        help="free: the paper's pole-held cap, pressure on the concave side; "
        "clamped: the classical clamped cap, pressure on the convex side",
    )
    p.add_argument(
        "--E-MPa",
        type=float,
        default=1.1,
        metavar="E",
        help="Young's modulus, MPa, for the outputs in Pa (1.1)",
    )
    p.add_argument(
        "--R-mm",
        type=float,
        default=15.0,
        metavar="R",
        help="shell radius, mm, for the outputs in mm (15)",
    )
    modes_argument(p, "the path up to the snap")
    p.add_argument(
        "--plot",
        metavar="FILE",
        type=plot_file,
        default=None,
        help="write the dp(w) curve with shapes (PNG, PDF, SVG, ...)",
    )


def _shell_run(args: argparse.Namespace) -> Result:
    R_over_h = in_range(
        "R/h",
        args.R_over_h,
        1.0 / limits.H_OVER_R_MAX,
        1.0 / limits.H_OVER_R_MIN,
        lo_open=False,
        hi_open=False,
        why="h/R must be in [skfsi.limits.H_OVER_R_MIN, H_OVER_R_MAX]: thinner is a "
        "membrane, thicker is not a thin shell",
    )
    shell = Shell.from_lab(
        args.R_mm, args.R_mm / R_over_h, args.theta_deg, args.E_MPa, args.nu, args.sc_deg
    )
    from .shell import shell_snap
    from .shell.model import MIN_ELEMENTS
    from .shell.snapping import default_elements

    if args.elements is None:
        n = default_elements(shell.theta, shell.h_over_R)
        why = (
            f"the default mesh for theta = {args.theta_deg:.6g} deg, R/h = {R_over_h:.6g} "
            "is too large"
        )
    else:
        n, why = args.elements, "the path's cost grows steeply with the elements"
    integer(
        "elements",
        n,
        MIN_ELEMENTS,
        limits.SHELL_ELEMENTS_MAX,
        why=f"{why} (skfsi.limits.SHELL_ELEMENTS_MAX: 400 take ~4 s, 800 ~1 min)",
    )
    modes = _modes(args)
    res = shell_snap(shell, elements=n, rim=args.rim)
    snap = res.snapping
    w_snapped = res.w_snapped_over_R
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
        "w_snapped_over_R": w_snapped,
        "R_mm": args.R_mm,
        "h_mm": args.R_mm / R_over_h,
        "E_MPa": args.E_MPa,
        "dp_s_Pa": res.dp_s,
        "w_s_mm": res.w_s_over_R * args.R_mm,
        "w_snapped_mm": None if w_snapped is None else w_snapped * args.R_mm,
        "seconds": res.seconds,
    }
    if modes is not None:
        out.update(_shell_harmonics(snap, modes, res.dp_s))
    if args.plot:
        from .plot import shell_chart
        from .shell import full_path, inverted_state

        try:  # the path past the limit point and the snapped state, for the figure
            tail = full_path(snap.model, steps=24)
        except ConvergenceError:
            tail = None
        inverted = None
        if args.rim == "free":
            try:
                inverted = inverted_state(snap.model, snap.lam_s)
            except ConvergenceError:
                pass
        _write("plot", args.plot, lambda: shell_chart(snap, args.plot, tail, inverted), out)
    return out


def _shell_harmonics(snap, modes: int, dp_s: float) -> Result:
    """The ``--modes`` keys of ``skfsi shell``: the check along the path and Koiter's b."""
    from .shell.harmonic import koiter, shell_harmonics

    check = shell_harmonics(snap, modes)
    first = check.first
    out: Result = {
        "axisymmetric_holds": check.axisymmetric_holds,
        "asymmetric_n": check.asymmetric_n,
        "asymmetric_dp_over_dp_s": check.lam_ratio,
        "asymmetric_dp_Pa": None if first is None else check.lam_ratio * dp_s,
        "asymmetric_w_over_R": None if first is None else first.crossing.w,
        "koiter_b": None,
        "koiter_alpha": None,
        "imperfection_over_h": None,
        "imperfect_dp_over_dp_s": None,
        "modes_scanned": check.n_scanned,
        "scan_stopped": check.scan_stopped,
        "eigenvalues_at_fold": check.eigenvalues_at_fold(),
        "harmonic_seconds": check.seconds,
    }
    if first is not None:
        k = koiter(first.crossing, first.n)
        out["koiter_b"] = k.b
        out["koiter_alpha"] = k.alpha
        out["imperfection_over_h"] = k.imperfection
        if k.knockdown is not None:
            out["imperfect_dp_over_dp_s"] = max(0.0, k.knockdown) * check.lam_ratio
        out["harmonic_seconds"] = check.seconds + k.seconds
    return out


# --- drag -------------------------------------------------------------------

FLOW_UNITS = "flow quantities in units of Rc, Umax and mu Umax / Rc"

DRAG_OUTPUTS: tuple[Output, ...] = (
    ("delta", "", "confinement R_p / Rc"),
    ("theta_deg", "deg", "opening of the cap (null: the flat disk)"),
    ("mesh", "", "graded (Delaunay, refined to rtol) or structured (with --h-rim)"),
    ("h_rim", "Rc", "element size at the rim of the structured mesh (with --h-rim)"),
    ("rtol", "", "the target relative error of Gamma (graded meshes)"),
    ("gamma", "", "measured confinement factor: drag / (16 mu Umax R_p)"),
    ("gamma_error_estimate", "", "estimated relative error of gamma (null: structured)"),
    (
        "gamma_corrected",
        "",
        "gamma plus its estimated error: the next element degree's drag (null: structured)",
    ),
    ("gamma_pressure", "", "the part of Gamma from the pressure (consistent, projected)"),
    ("gamma_shear", "", "the part of Gamma from the viscous traction"),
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


def _h_rim_argument(p: argparse.ArgumentParser) -> None:
    lo, hi = limits.H_RIM_CONVERGED
    p.add_argument(
        "--h-rim",
        type=float,
        default=None,
        metavar="h_rim",
        help=f"element size at the rim / Rc, in [{limits.H_RIM_MIN:g}, {limits.H_RIM_MAX:g}]; "
        f"Gamma converges to 0.1 %% for [{lo:g}, {hi:g}] (default skfsi.mesh.MeshSpec: 5e-4)",
    )


def _mesh_spec(args: argparse.Namespace):
    """The flow mesh of ``--h-rim`` (default: skfsi.mesh.MeshSpec())."""
    from .mesh import MeshSpec

    if args.h_rim is None:
        return MeshSpec()
    h = in_range(
        "h_rim",
        args.h_rim,
        limits.H_RIM_MIN,
        limits.H_RIM_MAX,
        lo_open=False,
        hi_open=False,
        why="below, the thin rows at the rim stall the convergence; above, the rim is "
        "coarser than the mesh (skfsi.limits.H_RIM_MIN/MAX)",
    )
    lo, hi = limits.H_RIM_CONVERGED
    if not lo <= h <= hi:
        _warn(
            f"h_rim = {h:.3g} is outside [{lo:g}, {hi:g}], where the mesher converges: "
            "Gamma is off by more than 0.1 % (delta = 0.6 disk: +0.5 % at 1e-5, -1 % at "
            "1e-2, -7 % at 0.08; skfsi.limits.H_RIM_CONVERGED)"
        )
    return MeshSpec(h_rim=h)


def _cap_theta(theta_deg: float | None) -> float | None:
    """The cap opening flag, checked in degrees, in radians (None: the disk)."""
    if theta_deg is None:
        return None
    deg = in_range(
        "theta",
        theta_deg,
        0.0,
        90.0,
        hi_open=False,
        unit=" deg",
        why="the flow mesh needs r to grow along the meridian",
    )
    return math.radians(deg)


def _drag_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--delta",
        type=float,
        default=0.6,
        metavar="delta",
        help=f"confinement R_p / Rc, in (0, {limits.DELTA_FE_MAX:g}] (0.6)",
    )
    p.add_argument(
        "--theta-deg",
        type=float,
        default=None,
        metavar="theta",
        help="a spherical cap of this opening, deg in (0, 90], instead of a flat disk",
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
        "--vtu", metavar="FILE", type=vtu_file, default=None, help="write mesh and fields (.vtu)"
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        type=plot_file,
        default=None,
        help="write streamlines over |u| and pressure contours (Fig. 1b style)",
    )


def _drag_run(args: argparse.Namespace) -> Result:
    theta = _cap_theta(args.theta_deg)
    rtol = in_range("rtol", args.rtol, 1e-5, 0.1, lo_open=False, hi_open=False)
    from . import theory
    from .flow import drag, drag_parts, drag_to_tolerance
    from .mesh import write_vtu

    t0 = time.perf_counter()
    corrected = None
    if args.h_rim is None:  # graded meshes, refined to rtol
        est = drag_to_tolerance(args.delta, theta, rtol)
        sol, error, mesh = est.solution, est.gamma_error_estimate, "graded"
        corrected = est.gamma_corrected
    else:  # the structured mesh asked for: one solve, no estimate
        spec = _mesh_spec(args)
        sol, error, mesh = drag(args.delta, theta, spec), None, "structured"
    seconds = time.perf_counter() - t0
    pressure, shear = drag_parts(sol)
    scale = 16 * sol.R_p
    out: Result = {
        "delta": args.delta,
        "theta_deg": args.theta_deg,
        "mesh": mesh,
        "h_rim": args.h_rim,
        "rtol": rtol if args.h_rim is None else None,
        "gamma": sol.gamma,
        "gamma_error_estimate": error,
        "gamma_corrected": corrected,
        "gamma_pressure": pressure / scale,
        "gamma_shear": shear / scale,
        "gamma_series": theory.gamma(args.delta),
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
        _write("vtu", args.vtu, lambda: write_vtu(args.vtu, sol.tube, fields), out)
    if args.plot:
        from .plot import flow_chart

        _write("plot", args.plot, lambda: flow_chart(sol, args.plot), out)
    return out


# --- valve ------------------------------------------------------------------

VALVE_OUTPUTS: tuple[Output, ...] = (
    ("xi", "", "inner tube radius ratio Ri / Rc (the cap's rim sits on it)"),
    ("theta_deg", "deg", "opening of the rigid cap"),
    ("L", "Rc", "inner tube length"),
    ("S_bar", "", "jump of the pressure drop per length, snapped minus open / (mu Umax/Rc^2)"),
    ("S_bar_theory", "", "eq. 4 (corrected): the fully developed jump per length"),
    ("entrance", "mu Umax/Rc", "(S_bar - S_bar_theory) L: the part that does not grow with L"),
    ("dp_before", "mu Umax/Rc", "inlet-to-outlet pressure drop with the open cap"),
    ("dp_after", "mu Umax/Rc", "pressure drop with the inverted cap closing the inner tube"),
    ("dofs", "", "velocity and pressure unknowns of the larger solve"),
    ("seconds", "s", "time of the two solves"),
)


def _valve_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--xi",
        type=float,
        default=0.76,
        metavar="xi",
        help=f"inner tube radius ratio Ri/Rc, in [{limits.XI_VALVE_MIN:g}, "
        f"{limits.XI_VALVE_MAX:g}] (0.76)",
    )
    p.add_argument(
        "--theta-deg",
        type=float,
        default=53.0,
        metavar="theta",
        help="opening of the rigid cap, deg in (0, 90] (53, the paper's shell for xi = 0.76)",
    )
    p.add_argument(
        "--L",
        type=float,
        default=10.0,
        metavar="L",
        help=f"inner tube length / Rc, in [{limits.L_VALVE_MIN:g}, {limits.L_VALVE_MAX:g}] (10)",
    )
    _h_rim_argument(p)


def _valve_run(args: argparse.Namespace) -> Result:
    theta = _cap_theta(args.theta_deg)
    spec = _mesh_spec(args)
    from . import theory
    from .flow import valve

    res = valve(args.xi, theta, args.L, spec)
    out: Result = res.as_dict()
    out["theta_deg"] = args.theta_deg
    del out["theta"]
    # the comparison with eq. 4 is the caller's: the flow solver does not grade itself
    s_th = theory.valve_S_bar(res.xi)
    out["S_bar_theory"] = s_th
    out["entrance"] = (res.S_bar - s_th) * res.L
    if abs(res.S_bar - s_th) > 0.1 * s_th:
        _warn(
            f"S_bar = {res.S_bar:.4g} over this L = {res.L:g} tube is "
            f"{100 * abs(res.S_bar / s_th - 1):.0f} % off eq. 4's {s_th:.4g}: the part that "
            f"does not grow with L (entrance = {out['entrance']:.3g} mu Umax / Rc: the two "
            "caps' different drag and the tube's ends) dominates; S_bar tends to eq. 4 for "
            f"L >> {abs(out['entrance']) / s_th:.3g}"
        )
    return out


# --- snap -------------------------------------------------------------------

_SNAP_SCENE: tuple[Output, ...] = (
    ("delta", "", "confinement R sin(theta) / Rc"),
    ("h_over_R", "", "slenderness h/R"),
    ("theta_deg", "deg", "opening half-angle"),
    ("Q_ml_min", "mL/min", "flow rate of the scene (--Q-ml-min), compared with each threshold"),
    ("cauchy", "", "Cauchy number of the scene at that flow rate"),
)
_SNAP_AFTER: tuple[Output, ...] = (
    ("within", "", "the accuracy asked for (with --within)"),
    ("deviation_bound", "", "the chosen level's largest deviation from level 3 over the grid"),
    ("plot", "", "the figure written (with --plot)"),
    ("vtu", "", "the files written (with --vtu): the flow and the shell at each threshold"),
)


def snap_outputs() -> tuple[Output, ...]:
    """``skfsi snap``'s outputs: the scene's, then per level the outputs of a
    :class:`~skfsi.coupling.Threshold` (its metadata) and ``snaps_at_Q``, then the rest."""
    from .coupling.levels import THRESHOLD_OUTPUTS

    per_level = [Output(f"levels.L.{o.key}", o.unit, o.doc) for o in THRESHOLD_OUTPUTS]
    per_level.append(
        Output("levels.L.snaps_at_Q", "", "whether the scene's flow rate reaches this Q_cr")
    )
    levels = Output(
        "levels",
        "",
        'per level L ("0" closed form, "1" shell under the disk\'s FE pressure, "2" '
        'coupled pressure, "3" coupled pressure and shear): its threshold, levels.L.*',
    )
    return (*_SNAP_SCENE, levels, *per_level, *_SNAP_AFTER)


def _snap_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(p)
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--level",
        type=int,
        nargs="+",
        choices=(0, 1, 2, 3),
        default=None,
        metavar="level",
        help="model levels, any of 0 (closed form), 1 (shell under the disk's FE pressure), "
        "2 (two-way coupled, pressure), 3 (two-way coupled, pressure and shear); default all",
    )
    g.add_argument(
        "--within",
        type=float,
        default=None,
        metavar="within",
        help="instead of --level: the cheapest level whose threshold is within this "
        "fraction of level 3's (from the deviations measured over the Fig. 4 grid)",
    )
    coupling_arguments(p)
    modes_argument(p, "each level's path (levels 1-3)")
    p.add_argument(
        "--plot",
        metavar="FILE",
        type=plot_file,
        default=None,
        help="write the flow rate along the coupled path, the shapes and the traction at "
        "the threshold (PNG, PDF, SVG, ...)",
    )
    p.add_argument(
        "--vtu",
        metavar="DIR",
        type=out_dir,
        default=None,
        help="write DIR/snap-level<L>.vtu per level 1-3: the flow (P2 velocity, pressure; SI) "
        "around the deformed shell at the threshold and the shell's meridian (meshio, "
        "ParaView; skfsi.coupling.export)",
    )


def _snap_run(args: argparse.Namespace) -> Result:
    from .coupling import LEVEL_NAMES, cheapest_level, predict_threshold

    lab, scene = scene_inputs(args)
    options = coupling_options(args)
    levels = sorted(set(args.level or (0, 1, 2, 3)))
    bound = None
    if args.within is not None:
        level, bound = cheapest_level(scene, args.within)
        levels = [level]
    modes = _modes(args)
    results = {}
    with Progress(len(levels), "snap", unit="levels", keep=False) as bar:
        for lv in levels:
            bar.note(f"level {lv}, {LEVEL_NAMES[lv]}")
            # level 0 has no path to check: its harmonic keys stay null
            m = None if lv == 0 else modes
            results[lv] = predict_threshold(scene, lv, options=options, modes=m)
            bar.update()
    out: Result = {
        "delta": scene.delta,
        "h_over_R": scene.h_over_R,
        "theta_deg": lab["theta-deg"],
        "Q_ml_min": scene.scales.Q_ml_min(scene.flow.Umax),
        "cauchy": scene.cauchy,
        "levels": {str(lv): r.as_dict() for lv, r in results.items()},
    }
    if bound is not None:
        out["within"] = args.within
        out["deviation_bound"] = bound  # the chosen level's largest measured deviation
    for lv, r in results.items():
        # does the scene's own flow rate exceed this level's threshold?
        out["levels"][str(lv)]["snaps_at_Q"] = bool(scene.flow.Umax >= r.Umax_cr)
    if args.vtu:
        _snap_vtu(args.vtu, scene, results, options, out)
    if args.plot:
        from .plot import snap_chart

        _write("plot", args.plot, lambda: snap_chart(scene, results, args.plot), out)
    return out


def _snap_vtu(folder: str, scene: Scene, results: dict, options, out: Result) -> None:
    """``--vtu DIR``: one file per level with a shape (levels 1-3)."""
    from .coupling.export import threshold_flow, write_threshold_vtu

    if 0 in results:
        _warn("level 0 (the closed form) has no shape at its threshold: no VTU file for it")
    for lv, r in results.items():
        if r.shape is None:
            continue
        os.makedirs(folder, exist_ok=True)
        path = os.path.join(folder, f"snap-level{lv}.vtu")
        sol = threshold_flow(scene, r, options.mesh)
        write = functools.partial(write_threshold_vtu, path, scene, r, sol)
        _write("vtu", path, write, out, many=True)


def _snap_report(title: str, result: Result, outputs: Sequence[Output]) -> None:
    levels = result.pop("levels")
    print_report(title, result, [o for o in outputs if not o.key.startswith("levels")])
    print("  level  Q_cr (mL/min)   C_Y^cr   w_cr/R   seconds  model")
    for lv, r in levels.items():
        w = "    -  " if r["w_cr_over_R"] is None else f"{r['w_cr_over_R']:7.4f}"
        print(
            f"  {lv:>5}  {r['Q_cr_ml_min']:#13.4g}  {r['cauchy_cr']:7.4g}  {w}  "
            f"{r['seconds']:7.2f}  {r['model']}"
        )
    for lv, r in levels.items():
        if r.get("axisymmetric_holds") is None:
            continue
        if r["axisymmetric_holds"]:
            verdict = f"axisymmetric up to the threshold (n = 1-{r['modes_scanned']} checked)"
        else:
            verdict = (
                f"n = {r['asymmetric_n']} becomes unstable first, at "
                f"{r['asymmetric_Q_cr_ml_min']:.4g} mL/min"
            )
        print(f"  level {lv}: {verdict}")


# --- loop ----------------------------------------------------------------------------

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
    add_scene_arguments(p)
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


def seat_arguments(p) -> None:
    """The valve's seat: the contact model and the lip's wall (``loop``, ``design``)."""
    p.add_argument(
        "--contact",
        choices=("face", "mid-surface"),
        default="face",
        help="the shell's contact with the lip: its face, the mid-surface offset by h/2 "
        "towards the lip (default), or its mid-surface",
    )
    p.add_argument(
        "--lip-mm",
        type=float,
        default=0.0,
        metavar="lip",
        help="the lip's wall thickness, mm, centred on Ri, its edge a full round of radius "
        "lip/2 (contact only: the flow's tube stays zero-thickness); in [0, Ri) (0: sharp)",
    )


def _loop_run(args: argparse.Namespace) -> Result:
    from . import theory
    from .coupling.valve import predict_loop

    scene = scene_from_arguments(args)
    options = coupling_options(args)
    if scene.inner_tube is None:
        raise ValueError(
            "xi = None: skfsi loop follows the valve, it needs the inner tube's radius ratio "
            "--xi in (0, delta]"
        )
    with Progress(None, "loop", keep=False) as bar:
        res = predict_loop(
            scene,
            args.level,
            options,
            progress=bar.note,
            contact=args.contact,
            lip=args.lip_mm * MM,
        )
    out: Result = {
        "delta": scene.delta,
        "xi": scene.xi,
        "gap_mm": scene.gap / MM,
        "L_mm": scene.inner_tube.length / MM,
        **res.as_dict(),
    }
    notes = out.pop("notes")
    if res.reset_Q_ml_min is not None:
        out["hysteresis_ml_min"] = res.snap_Q_ml_min - res.reset_Q_ml_min
    # the comparison with eq. 4 is the caller's: the solver does not grade itself
    out["S_bar_theory"] = theory.valve_S_bar(scene.xi)
    out["notes"] = list(notes)
    for note in notes:
        _warn(note)
    if args.plot:
        from .plot import loop_chart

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
    for i, br in enumerate(rows["branch"]):
        print(
            f"  {br:<7}  {rows['Q_ml_min'][i]:10.4g}  {rows['w_over_R'][i]:7.4f}  "
            f"{rows['dp_inner_Pa'][i]:13.4g}  {rows['dp_total_Pa'][i]:13.4g}  "
            f"{rows['seal_force_N'][i]:8.3g}  {rows['leak_ml_min'][i]:13.4g}"
        )
    for note in notes:
        print(f"  note: {note}")


# --- design -------------------------------------------------------------------------


def design_outputs() -> tuple[Output, ...]:
    """``skfsi design``'s outputs: a :class:`~skfsi.design.Design`'s (its metadata)."""
    from .design import Design

    return schema.outputs(Design)


def _design_arguments(p: argparse.ArgumentParser) -> None:
    f = float
    g = p.add_argument_group("target, channel, material and fluid")
    g.add_argument(
        "--Q-ml-min",
        type=f,
        default=50.0,
        metavar="Q",
        help="target: the valve's closing flow rate, mL/min (50)",
    )
    g.add_argument("--Rc-mm", type=f, default=12.5, metavar="Rc", help="channel radius, mm (12.5)")
    g.add_argument("--E-MPa", type=f, default=1.1, metavar="E", help="Young's modulus, MPa (1.1)")
    g.add_argument("--nu", type=f, default=0.5, metavar="nu", help="Poisson ratio, (-1, 0.5] (0.5)")
    g.add_argument("--mu", type=f, default=1.0, metavar="mu", help="viscosity, Pa s (1)")
    g.add_argument("--rho", type=f, default=970.0, metavar="rho", help="density, kg/m^3 (970)")
    g.add_argument(
        "--xi",
        type=f,
        default=limits.DESIGN_XI,
        metavar="xi",
        help=f"inner-tube ratio Ri/Rc of the valve, in [{limits.XI_VALVE_MIN}, "
        f"{limits.XI_VALVE_MAX}] ({limits.DESIGN_XI})",
    )
    g = p.add_argument_group("the shell: fix up to two of R, h, theta (default: h is solved for)")
    g.add_argument("--R-mm", type=f, default=None, metavar="R", help="fix the shell radius, mm")
    g.add_argument("--h-mm", type=f, default=None, metavar="h", help="fix the thickness, mm")
    lo, hi = limits.DESIGN_THETA_RANGE_DEG
    g.add_argument(
        "--theta-deg",
        type=f,
        default=None,
        metavar="theta",
        help=f"fix the opening half-angle, deg, in [{lo:g}, {hi:g}] "
        f"(default {limits.DESIGN_THETA_DEG:g} where R is not fixed)",
    )
    g.add_argument(
        "--delta",
        type=f,
        default=None,
        metavar="delta",
        help="confinement R sin(theta) / Rc where R or theta is free, in [xi, "
        f"{limits.DESIGN_DELTA_RANGE[1]}] (default: the designer's, xi + "
        f"{limits.DESIGN_OVERLAP:g} and wider until the valve's loop seals)",
    )
    g = p.add_argument_group("the valve's seat")
    seat_arguments(g)
    g = p.add_argument_group("numerics")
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
        type=f,
        default=limits.DESIGN_RTOL,
        metavar="rtol",
        help=f"relative tolerance of the confirming correction, in (0, "
        f"{limits.DESIGN_ACCEPT}] ({limits.DESIGN_RTOL})",
    )
    coupling_arguments(g)


def _design_run(args: argparse.Namespace) -> Result:
    from .design import DesignSpec, design_valve

    options = coupling_options(args)
    spec = DesignSpec.from_lab(
        args.Q_ml_min,
        args.Rc_mm,
        args.E_MPa,
        R_mm=args.R_mm,
        h_mm=args.h_mm,
        theta_deg=args.theta_deg,
        nu=args.nu,
        mu=args.mu,
        rho=args.rho,
        xi=args.xi,
        delta=args.delta,
        level=args.level,
        within=args.within,
        reset_level=args.reset_level,
        rtol=args.rtol,
        in_valve=args.in_valve,
        contact=args.contact,
        lip=args.lip_mm * MM,
    )
    return design_valve(spec, options).as_dict()


def _design_report(title: str, result: Result, outputs: Sequence[Output]) -> None:
    shown = dict(result)
    free = shown.get("free", "")
    unit = "rad" if free == "theta" else "m"
    shown["confirm_history"] = "; ".join(
        f"{r[free]:.5g} {unit} -> {r['Q_cr_ml_min']:.4g} mL/min"
        for r in result.get("confirm_history", [])
    )
    sol = result.get("level1_solution") or {}
    shown["level1_solution"] = ", ".join(f"{k} {v:.5g} {unit}" for k, v in sol.items())
    print_report(title, shown, outputs)


def _sweep_arguments(p: argparse.ArgumentParser) -> None:
    _sweep.add_arguments(p)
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
    out = _sweep.run(args)
    if args.plot:
        from .plot import sweep_chart

        rows = _sweep.read_grid(args.grid)
        varied, fixed = [], {}
        for col in dict.fromkeys(c for values, _ in rows for c in values):
            seen = {values.get(col) for values, _ in rows}
            if len(seen) > 1:
                varied.append(col)
            elif None not in seen:
                fixed[col] = seen.pop()
        pairs = _sweep.records(
            args.grid,
            args.level,
            args.out,
            elements=args.elements,
            acceleration=args.acceleration,
            tol=args.tol,
            omega=args.omega,
            flow_size=args.flow_size,
        )
        _write("plot", args.plot, lambda: sweep_chart(pairs, varied, args.plot, fixed), out)
    return out


# --- the table of commands ------------------------------------------------------------


@dataclass(frozen=True)
class Command:
    """One subcommand of ``skfsi``.

    Attributes
    ----------
    name, help : str
        ``skfsi NAME``, and its one-line description.
    arguments : callable
        ``arguments(parser)`` adds the command's flags.
    run : callable
        ``run(args) -> dict``: the result, JSON-serialisable.
    outputs : sequence of Output, or a callable returning one
        The result's keys with their unit and meaning: the ``--help`` epilog and the
        report (``tests/test_cli.py`` checks that every key is there). A callable is
        called when they are needed (a result type's metadata, :func:`skfsi.schema.outputs`,
        from a module that ``skfsi theory`` need not import).
    report : callable or None
        ``report(title, result, outputs)`` printing the result without ``--json``
        (None: one line per output, :func:`print_report`).
    interrupted : str
        What Ctrl-C leaves behind, said after ``skfsi: interrupted`` (exit status 130).
    """

    name: str
    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], Result]
    outputs: Sequence[Output] | Callable[[], Sequence[Output]] = ()
    report: Callable[[str, Result, Sequence[Output]], None] | None = None
    interrupted: str = ""

    def output_list(self) -> tuple[Output, ...]:
        """:attr:`outputs` as Output records (called if it is a callable)."""
        out = self.outputs() if callable(self.outputs) else self.outputs
        return tuple(Output(*o) for o in out)


COMMANDS: list[Command] = [
    Command(
        "snap",
        "snapping threshold of a scene per model level, up to the two-way coupled FSI",
        _snap_arguments,
        _snap_run,
        snap_outputs,
        _snap_report,
    ),
    Command(
        "sweep",
        _sweep.HELP,
        _sweep_arguments,
        _sweep_run,
        _sweep.OUTPUTS,
        _sweep.report,
        interrupted=_sweep.INTERRUPTED,
    ),
    Command(
        "theory",
        "closed-form groups and critical flow rate of a scene (microseconds)",
        _theory_arguments,
        _theory_run,
        theory_outputs,
    ),
    Command(
        "shell",
        "snapping pressure of the cap under uniform live pressure (milliseconds)",
        _shell_arguments,
        _shell_run,
        shell_outputs,
    ),
    Command(
        "drag",
        "drag and mean pressure drop of a rigid disk or cap in Poiseuille flow (Stokes FE)",
        _drag_arguments,
        _drag_run,
        DRAG_OUTPUTS,
    ),
    Command(
        "valve",
        "pressure-drop jump S of the coaxial snapping valve, rigid caps (Stokes FE)",
        _valve_arguments,
        _valve_run,
        VALVE_OUTPUTS,
    ),
    Command(
        "loop",
        "the valve's pressure-flow loop: open, snapped onto the lip, lifted, reset under "
        "reverse flow (needs --xi)",
        _loop_arguments,
        _loop_run,
        LOOP_OUTPUTS,
        _loop_report,
    ),
    Command(
        "design",
        "the valve shell that closes (snaps onto the lip, in the valve, level 3) and seals "
        "at a target flow rate: bistable, thin, Stokes; its margins, sensitivities, and "
        "from its loop the seal, S, the lift-off and the reset",
        _design_arguments,
        _design_run,
        design_outputs,
        _design_report,
    ),
]


def epilog(outputs: Sequence[Output]) -> str | None:
    """The ``--help`` epilog listing ``outputs``: key, [unit], meaning, one per line."""
    if not outputs:
        return None
    width = max(len(o.key) for o in outputs)
    lines = ["output (JSON keys with --json; the same as a report without; [unit]):"]
    for o in outputs:
        lines.append(f"  {o.key:<{width}}  [{o.unit or '-'}] {o.doc}")
    lines.append(f"  {'warnings':<{width}}  [-] the warnings, also printed on stderr")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="skfsi",
        description="Flow-induced snap-through of a pole-held spherical shell in Stokes pipe "
        "flow (Ledda et al.). SI inside; lab units (mm, MPa, mL/min, deg) in flag names.",
    )
    parser.add_argument("--version", action="version", version=f"skfsi {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for c in COMMANDS:
        p = sub.add_parser(
            c.name,
            help=c.help,
            description=c.help,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        p.command = c  # its epilog lists the outputs (format_help)
        p.add_argument("--json", action="store_true", help="print one JSON object")
        c.arguments(p)
        p.set_defaults(command_=c, parser_=p)
    return parser


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse; an unknown flag is the command's error, with the flag it resembles."""
    import difflib

    args, extra = build_parser().parse_known_args(argv)
    if extra:
        p = args.parser_
        flags = sorted(set(re.findall(r"(?<![\w-])--?[A-Za-z][\w-]*", p.format_help())))
        unknown = next((a for a in extra if a.startswith("-")), extra[0])
        close = difflib.get_close_matches(unknown.split("=")[0], flags, n=1, cutoff=0.75)
        hint = f" (did you mean {close[0]}?)" if close else ""
        p.error(f"unrecognized arguments: {' '.join(extra)}{hint}")
    return args


# --- printing ---------------------------------------------------------------------------


def _finite(value: Any, key: str, notes: list[str]) -> Any:
    """``value`` as plain JSON: numpy made Python, non-finite floats made None (noted)."""
    if hasattr(value, "tolist") and not isinstance(value, str):  # numpy scalars and arrays
        value = value.tolist()
    if isinstance(value, dict):
        return {k: _finite(v, f"{key}.{k}", notes) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v, f"{key}[{i}]", notes) for i, v in enumerate(value)]
    if isinstance(value, float) and not math.isfinite(value):
        notes.append(f"{key} = {value} is not a finite number and is reported as null")
        return None
    return value


def _format(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{k} {_format(v)}" for k, v in value.items())
    if isinstance(value, list | tuple):
        return ", ".join(_format(v) for v in value)
    return str(value)


def print_report(title: str, result: Result, outputs: Sequence[Output]) -> None:
    """The text report: one line per key of ``result``, with its unit and meaning."""
    print(f"skfsi {title}")
    known = {k: (u, m) for k, u, m in outputs}
    keys = [k for k, _, _ in outputs if k in result]
    keys += [k for k in result if k not in known and k != "warnings"]
    values = {k: _format(result[k]) for k in keys}
    wk = max(len(k) for k in keys)
    wv = min(max(len(v) for v in values.values()), 14)
    wu = max((len(known[k][0]) for k in keys if k in known), default=0)
    for k in keys:
        unit, meaning = known.get(k, ("", ""))
        line = f"  {k:<{wk}}  {values[k]:>{wv}} {unit:<{wu}}  {meaning}"
        print(line.rstrip())


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = _parse(argv)
    except SystemExit as exc:  # argparse: --help, --version, or one-line usage errors
        return exc.code if isinstance(exc.code, int) else 2
    _FAILED_WRITES.clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            with progress.quiet() if args.json else contextlib.nullcontext():
                result = args.command_.run(args)
        except (ValueError, ConvergenceError) as exc:
            # Bad input and solvers that do not converge; anything else is a bug.
            message = " ".join(str(exc).split())
            print(f"skfsi: error: {message}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:  # Ctrl-C: one line, no traceback
            note = args.command_.interrupted
            print(f"skfsi: interrupted{': ' + note if note else ''}", file=sys.stderr)
            return 130
    messages = [str(w.message) for w in caught if issubclass(w.category, SkfsiWarning)]
    notes: list[str] = []
    result = {k: _finite(v, k, notes) for k, v in result.items()}
    messages += notes
    for m in messages:
        print(f"skfsi: warning: {m}", file=sys.stderr)
    try:
        if args.json:
            result["warnings"] = messages + _FAILED_WRITES
            print(json.dumps(result, allow_nan=False))
        else:
            report = args.command_.report or print_report
            title = f"{args.command}: {args.command_.help}"
            report(title, result, args.command_.output_list())
        sys.stdout.flush()
    except BrokenPipeError:  # the reader went away (e.g. `| head`): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    for m in _FAILED_WRITES:  # the result is printed; the file the user asked for is not
        print(f"skfsi: error: {m}", file=sys.stderr)
    return 1 if _FAILED_WRITES else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

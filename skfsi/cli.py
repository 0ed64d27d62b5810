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
from .scene import _L_WHY, Scene, Shell, resolve_lab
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
    """``--vtu`` of every command: a writable ``.vtu`` file (the format
    :func:`skfsi.mesh.read_vtu` reads back), or a folder for the command's files (made, with
    its missing parents, as ``--out`` is: an output folder, where a file's folder, as
    ``--plot``'s, must exist). :func:`vtu_names` names the files written."""
    suffix = os.path.splitext(path)[1].lower()
    if suffix == ".vtu":
        return _writable(path)
    if suffix and not os.path.isdir(path):
        raise argparse.ArgumentTypeError(
            f"{path!r}: the suffix must be .vtu (a file), or none (a folder for the files)"
        )
    return out_dir(path)


def vtu_names(path: str, command: str, parts: Sequence[str]) -> list[str]:
    """The files ``--vtu path`` writes, one per part (``snap``: ``level1`` ...): in a folder
    ``path/<command>-<part>.vtu`` (``<command>.vtu`` for one unnamed part ``""``); a
    ``.vtu`` file ``path`` itself for one part, ``<stem>-<part>.vtu`` beside it for more."""
    if os.path.splitext(path)[1].lower() == ".vtu" and not os.path.isdir(path):
        if len(parts) == 1:
            return [path]
        stem = os.path.splitext(path)[0]
        return [f"{stem}-{part}.vtu" for part in parts]
    names = [f"{command}-{part}.vtu" if part else f"{command}.vtu" for part in parts]
    return [os.path.join(path, name) for name in names]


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


@dataclass(frozen=True)
class SceneFlags:
    """The scene flags a command takes (:func:`add_scene_arguments`), kept on its parser.

    Attributes
    ----------
    flags : tuple of str
        The columns of :data:`skfsi.schema.COLUMNS` it declares, without dashes.
    defaults : tuple of (str, float or None)
        The command's own defaults where they differ from the scene's (``shell``'s
        ``theta-deg`` 60); applied unless the flag or an alternative to it
        (:func:`skfsi.schema.alternatives`: ``R-over-h`` for ``h-mm``) is given.
    refused : tuple of (str, str)
        Scene columns the command does not take, and why (said when one is given).
    """

    flags: tuple[str, ...] = ()
    defaults: tuple[tuple[str, float | None], ...] = ()
    refused: tuple[tuple[str, str], ...] = ()


def add_scene_arguments(
    p: argparse.ArgumentParser,
    flags: Sequence[str] | None = None,
    *,
    defaults: dict[str, float | str | None] | None = None,
    notes: dict[str, str] | None = None,
    ranges: dict[str, str] | None = None,
    refused: dict[str, str] | None = None,
    title: str = "scene (defaults: the paper's Fig. 1c experiment)",
) -> None:
    """The scene flags, in lab units, from :data:`skfsi.schema.COLUMNS`: the one place
    where a command declares them (``--R-mm``, ``--theta-deg``, ``--delta``, ...).

    ``flags``: the columns the command takes (default all, less ``refused``), in the
    schema's order. ``defaults``: the command's own default of a column where it differs
    from the scene's (a number, or None with a text in ``notes``: "none: the flat
    disk"); the help says both. ``notes``: what the command makes of a flag, appended to
    the schema's meaning; ``ranges``: its own allowed range where narrower than the
    scene's (checked by the command). Called more than once on a parser, the groups add
    up. The parsed value of a flag not given is None, so that a derived input
    (``--delta``) can tell whether the field it solves (``--Rc-mm``) was given too;
    :func:`scene_lab` applies the defaults.
    """
    defaults, notes, ranges, refused = defaults or {}, notes or {}, ranges or {}, refused or {}
    wanted = [c.flag for c in schema.COLUMNS] if flags is None else list(flags)
    wanted = [f for f in wanted if f not in refused]
    unknown = set(wanted) | set(defaults) | set(notes) | set(ranges) | set(refused)
    unknown -= {c.flag for c in schema.COLUMNS}
    assert not unknown, unknown  # a programming error: the schema has no such column
    g = p.add_argument_group(title)
    declared = set(wanted) | set((p.get_default("scene_") or SceneFlags()).flags)
    for c in schema.COLUMNS:
        if c.flag not in wanted:
            continue
        other = [a for a in schema.alternatives(c.flag)[1:] if a not in declared]
        kw = dict(note=notes.get(c.flag, ""), rng=ranges.get(c.flag), alone=next(iter(other), None))
        if c.flag in defaults:
            text = schema.help_text(c, defaults[c.flag], **kw)
        else:
            text = schema.help_text(c, **kw)
        g.add_argument(f"--{c.flag}", type=float, default=None, metavar=c.symbol, help=text)
    old = p.get_default("scene_") or SceneFlags()
    own = tuple((k, v) for k, v in defaults.items() if not isinstance(v, str))
    p.set_defaults(
        scene_=SceneFlags(
            old.flags + tuple(c.flag for c in schema.COLUMNS if c.flag in wanted),
            old.defaults + own,
            old.refused + tuple(refused.items()),
        )
    )


def _dest(flag: str) -> str:
    return flag.replace("-", "_")


def scene_values(args: argparse.Namespace) -> dict[str, float | None]:
    """The command's scene columns as given, its own defaults filled in where neither the
    column nor an alternative to it is given (None: not given)."""
    spec: SceneFlags = args.scene_
    values = {f: getattr(args, _dest(f)) for f in spec.flags}
    for flag, default in spec.defaults:
        if default is not None and all(values.get(a) is None for a in schema.alternatives(flag)):
            values[flag] = default
    return values


def scene_lab(args: argparse.Namespace) -> tuple[dict[str, float | None], set[str]]:
    """``(lab, given)`` of the command's scene flags (:func:`skfsi.schema.lab_inputs`):
    every column's checked lab value, the command's defaults, then the scene's."""
    return schema.lab_inputs(scene_values(args))


def scene_inputs(
    args: argparse.Namespace, levels: Sequence[int] = (1,)
) -> tuple[dict[str, float | None], Scene]:
    """``(lab, scene)`` of the scene flags (:func:`skfsi.scene.resolve_lab`), its
    confinement checked against the range of the model ``levels`` it is for: the flow
    models' (0, 0.95] for levels 1-3, the closed form's (0, 0.99] for level 0 alone."""
    if any(lv >= 1 for lv in levels):
        check = limits.flow_delta
    else:
        from .theory import series_delta

        check = functools.partial(series_delta, lo_open=True)
    return resolve_lab(scene_values(args), check)


def scene_from_arguments(args: argparse.Namespace, levels: Sequence[int] = (1,)) -> Scene:
    """The scene of the flags of :func:`add_scene_arguments` (:func:`scene_inputs`)."""
    return scene_inputs(args, levels)[1]


#: A flag of the user's message that the solvers spell in their own variables.
_LAM = re.compile(r"\blam = ([-+]?[0-9.]+(?:e[-+]?[0-9]+)?)")
_LOAD = re.compile(r"\(load ([-+]?[0-9.]+(?:e[-+]?[0-9]+)?|nan)(\)|; )")


def in_flow_rates(message: str, scene: Scene) -> str:
    """A coupled solver's message in the user's units: its load multiplier ``lam = x``
    and ``(load x)`` as a flow rate in mL/min (``Q = 42.0 mL/min``), said once."""
    S = scene.scales

    def q(text: str) -> str:
        return f"Q = {S.Q_ml_min(S.umax_from_lam(float(text))):.4g} mL/min"

    message = _LAM.sub(lambda m: q(m.group(1)), message)

    def load(m: re.Match) -> str:
        if m.group(1) == "nan":
            return "(" if m.group(2) == "; " else ""
        said = q(m.group(1))
        if said in message[: m.start()]:  # the flow rate is said already
            return "(" if m.group(2) == "; " else ""
        return f"(at {said}{m.group(2)}"

    out = _LOAD.sub(load, message)
    return re.sub(r" +", " ", out.replace(" )", ")")).strip()


def _said_in_flow_rates(exc: ConvergenceError, scene: Scene) -> ConvergenceError:
    """``exc`` with its message in flow rates (:func:`in_flow_rates`)."""
    exc.args = (in_flow_rates(str(exc), scene),)
    return exc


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
        from .plot import theory_chart

        _write("plot", args.plot, lambda: theory_chart(scene, res, args.plot), out)
    return out


# --- shell ------------------------------------------------------------------

#: The outputs that name a file written, after a command's result.
_PLOT = Output("plot", "", "the chart written (with --plot)")


def shell_outputs() -> tuple[Output, ...]:
    """``skfsi shell``'s outputs: a :class:`~skfsi.reports.ShellReport`'s, its
    :class:`~skfsi.reports.ShellModes`' (with ``--modes``), their field metadata."""
    from .reports import ShellModes, ShellReport

    return (*schema.outputs(ShellReport), *schema.outputs(ShellModes), _PLOT)


#: ``skfsi shell``'s scene flags: the shell alone, with the defaults it always had (the
#: acceptance commands of earlier issues rely on them).
_SHELL_FLAGS = ("R-mm", "h-mm", "R-over-h", "theta-deg", "E-MPa", "nu", "sc-deg")


def _shell_arguments(p: argparse.ArgumentParser) -> None:
    add_scene_arguments(
        p,
        _SHELL_FLAGS,
        defaults={"theta-deg": 60.0, "R-over-h": 50.0},
        notes={
            "R-mm": "for the outputs in mm",
            "E-MPa": "for the outputs in Pa",
            "sc-deg": "0: point support",
        },
        title="the shell (the solve is dimensionless: R and E scale the outputs)",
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
    modes_argument(p, "the path up to the snap")
    p.add_argument(
        "--plot",
        metavar="FILE",
        type=plot_file,
        default=None,
        help="write the dp(w) curve with shapes (PNG, PDF, SVG, ...)",
    )


def _shell_run(args: argparse.Namespace) -> Result:
    lab, _ = scene_lab(args)
    si = schema.si_from_lab(lab)
    shell = Shell(**{f.name: si[f.name] for f in schema.FIELDS if f.part == "shell"})
    R_over_h = lab["R-over-h"] if lab["R-over-h"] is not None else lab["R-mm"] / lab["h-mm"]
    theta_deg = lab["theta-deg"]
    from .reports import ShellReport
    from .shell import shell_snap
    from .shell.model import MIN_ELEMENTS
    from .shell.snapping import default_elements

    if args.elements is None:
        n = default_elements(shell.theta, shell.h_over_R)
        why = f"the default mesh for theta = {theta_deg:.6g} deg, R/h = {R_over_h:.6g} is too large"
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
    h_mm = lab["h-mm"] if lab["R-over-h"] is None else lab["R-mm"] / R_over_h
    out: Result = ShellReport.of(res, lab, R_over_h, h_mm, args.rim).as_dict()
    if modes is not None:
        out.update(_shell_harmonics(snap, modes, res.dp_s).as_dict())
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


def _shell_harmonics(snap, modes: int, dp_s: float):
    """``skfsi shell --modes``: the check along the path and Koiter's b
    (a :class:`~skfsi.reports.ShellModes`)."""
    from .reports import ShellModes
    from .shell.harmonic import koiter, shell_harmonics

    check = shell_harmonics(snap, modes)
    first = check.first
    kw: Result = {}
    k = None
    if first is not None:
        k = koiter(first.crossing, first.n)
        kw = dict(koiter_b=k.b, koiter_alpha=k.alpha, imperfection_over_h=k.imperfection)
        if k.knockdown is not None:
            kw["imperfect_dp_over_dp_s"] = max(0.0, k.knockdown) * check.lam_ratio
    return ShellModes(
        axisymmetric_holds=check.axisymmetric_holds,
        asymmetric_n=check.asymmetric_n,
        asymmetric_dp_over_dp_s=check.lam_ratio,
        asymmetric_dp_Pa=None if first is None else check.lam_ratio * dp_s,
        asymmetric_w_over_R=None if first is None else first.crossing.w,
        koiter_b=kw.get("koiter_b"),
        koiter_alpha=kw.get("koiter_alpha"),
        imperfection_over_h=kw.get("imperfection_over_h"),
        imperfect_dp_over_dp_s=kw.get("imperfect_dp_over_dp_s"),
        modes_scanned=check.n_scanned,
        scan_stopped=check.scan_stopped,
        eigenvalues_at_fold=check.eigenvalues_at_fold(),
        harmonic_seconds=check.seconds + (0.0 if first is None else k.seconds),
        **_path_snap_keys(check, k, dp_s),
    )


def _path_snap_keys(check, k, dp_s: float) -> Result:
    """The ``snap_*`` keys: the snap along the path the shell takes (the ovalised branch)."""
    from .shell.ovalised import path_snap

    ps = path_snap(check, koiter_result=k)
    if ps.n is None:
        _warn(
            f"the ovalised branch (n = {check.first.n}) reached no limit point: {ps.end}; "
            "the axisymmetric snapping pressure is reported as the snap"
        )
    br = ps.branch
    return {
        "snap_n": ps.n,
        "snap_dp_over_dp_s": ps.ratio,
        "snap_dp_Pa": ps.ratio * dp_s,
        "snap_end": ps.end,
        "snap_xi": ps.xi,
        "snap_w_over_R": ps.w,
        "snap_harmonics": None if br is None else br.harmonics,
        "snap_seconds": ps.seconds,
    }


# --- drag -------------------------------------------------------------------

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


#: The cap opening of ``skfsi drag`` and ``skfsi valve``: the flow mesh needs r to grow
#: along the meridian.
_CAP_RANGE = "(0, 90]"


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
    from . import theory
    from .flow import drag, drag_parts, drag_to_tolerance
    from .mesh import write_vtu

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
        from .plot import flow_chart

        _write("plot", args.plot, lambda: flow_chart(sol, args.plot), out)
    return out


# --- valve ------------------------------------------------------------------


def valve_outputs() -> tuple[Output, ...]:
    """``skfsi valve``'s outputs: a :class:`~skfsi.reports.ValveReport`'s (its metadata)."""
    from .reports import ValveReport

    return schema.outputs(ValveReport)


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
    from . import theory
    from .flow import valve
    from .reports import ValveReport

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


# --- snap -------------------------------------------------------------------

#: The files ``skfsi snap`` writes, after its result.
_SNAP_FILES: tuple[Output, ...] = (
    Output("plot", "", "the figure written (with --plot)"),
    Output("vtu", "", "the files written (with --vtu): the flow and the shell at each threshold"),
)


def snap_outputs() -> tuple[Output, ...]:
    """``skfsi snap``'s outputs: the scene's, then per level the outputs of a
    :class:`~skfsi.coupling.Threshold` (its metadata) and ``snaps_at_Q``, then the rest."""
    from .coupling.levels import THRESHOLD_OUTPUTS
    from .reports import LevelChoice, SnapScene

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
    return (
        *schema.outputs(SnapScene),
        levels,
        *per_level,
        *schema.outputs(LevelChoice),
        *_SNAP_FILES,
    )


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
        "--axisymmetric",
        action="store_true",
        help="level 1: the axisymmetric path's fold as the threshold (no harmonic check "
        "unless --modes); default: level 1 checks its path for harmonic "
        "bifurcation and, where a wave number n crosses first, follows the ovalised "
        "branch to its own snap (Q_cr_ml_min; the fold stays as axisymmetric_Q_cr_ml_min)",
    )
    p.add_argument(
        "--flow-response",
        action="store_true",
        help="with --modes, levels 2, 3: add the flow's own response to each mode's shape "
        "to the harmonic tangents (skfsi.coupling.flow_stiffness; JSON flow_response true); "
        "it moves the first crossing by <= 0.1 %% on the shells measured "
        "(validation/harmonic_flow.py) and costs ~100x the check; default: each state's "
        "traction held as a follower load",
    )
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
        metavar="PATH",
        type=vtu_file,
        default=None,
        help="write PATH/snap-level<L>.vtu per level 1-3 for a folder (PATH.vtu for one "
        "level, PATH-level<L>.vtu for more): the flow (P2 velocity, pressure; SI) around the "
        "deformed shell at the threshold and the shell's meridian with the flow's traction "
        "(meshio, ParaView; skfsi.coupling.export), and beside each the shell's mid-surface "
        "in 3-D with its displacement, <name>-shell3d.vtu (the ovalised state where level 1 "
        "follows the ovalised branch)",
    )


def _snap_run(args: argparse.Namespace) -> Result:
    from .coupling import LEVEL_NAMES, cheapest_level, predict_threshold
    from .coupling.coupled import CouplingError
    from .reports import LevelChoice, SnapScene

    levels = sorted(set(args.level or (0, 1, 2, 3)))
    lab, scene = scene_inputs(args, levels if args.within is None else (0, 1, 2, 3))
    options = coupling_options(args)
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
            try:
                results[lv] = predict_threshold(
                    scene,
                    lv,
                    options=options,
                    modes=m,
                    axisymmetric=args.axisymmetric,
                    flow_response=args.flow_response,
                )
            except CouplingError as exc:
                raise _said_in_flow_rates(exc, scene) from None
            bar.update()
    out: Result = SnapScene.of(scene, lab["theta-deg"]).as_dict()
    out["levels"] = {str(lv): r.as_dict() for lv, r in results.items()}
    if bound is not None:  # the chosen level's largest measured deviation
        out.update(LevelChoice(args.within, bound).as_dict())
    for lv, r in results.items():
        # does the scene's own flow rate exceed this level's threshold?
        out["levels"][str(lv)]["snaps_at_Q"] = bool(scene.flow.Umax >= r.Umax_cr)
    if args.vtu:
        _snap_vtu(args.vtu, scene, results, options, out)
    if args.plot:
        from .plot import snap_chart

        _write("plot", args.plot, lambda: snap_chart(scene, results, args.plot), out)
    return out


def _snap_vtu(target: str, scene: Scene, results: dict, options, out: Result) -> None:
    """``--vtu PATH``: one file per level with a shape (levels 1-3), :func:`vtu_names`."""
    from .coupling.export import threshold_flow, write_threshold_vtu

    if 0 in results:
        _warn("level 0 (the closed form) has no shape at its threshold: no VTU file for it")
    shaped = [lv for lv, r in results.items() if r.shape is not None]
    names = vtu_names(target, "snap", [f"level{lv}" for lv in shaped])
    for lv, path in zip(shaped, names, strict=True):
        r = results[lv]
        if path.startswith(os.path.join(target, "")):  # a folder: made as --out is
            os.makedirs(target, exist_ok=True)
        sol = threshold_flow(scene, r, options.mesh)
        write = functools.partial(write_threshold_vtu, path, scene, r, sol)
        _write("vtu", path, write, out, many=True)
        if r.surface is not None:  # the shell in 3-D beside it (ovalised where it is)
            shell = os.path.splitext(path)[0] + "-shell3d.vtu"
            _write("vtu", shell, functools.partial(r.surface.write_vtu, shell), out, many=True)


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
    for lv, r in levels.items():
        if r.get("snap_n"):
            print(
                f"  level {lv}: the ovalised branch (n = {r['snap_n']}) snaps at "
                f"{r['Q_cr_ml_min']:.4g} mL/min ({r['snap_end']}); the axisymmetric fold "
                f"{r['axisymmetric_Q_cr_ml_min']:.4g} mL/min"
            )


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
            f"--xi in {schema.field('xi').scene_range}"
        )
    from .coupling.coupled import CouplingError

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
    out: Result = {
        "delta": scene.delta,
        "xi": scene.xi,
        "gap_mm": scene.gap / MM,
        "L_mm": scene.inner_tube.length / MM,
        **res.as_dict(),
    }
    out.pop("notes")
    if res.reset_Q_ml_min is not None:
        out["hysteresis_ml_min"] = res.snap_Q_ml_min - res.reset_Q_ml_min
    # the comparison with eq. 4 is the caller's: the solver does not grade itself
    out["S_bar_theory"] = theory.valve_S_bar(scene.xi)
    # said once: under "notes" (the report's "note:" lines), not again as warnings
    out["notes"] = [in_flow_rates(n, scene) for n in res.notes]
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
    leak = rows["leak_ml_min"] or [math.nan] * len(rows["branch"])
    for i, br in enumerate(rows["branch"]):
        print(
            f"  {br:<7}  {rows['Q_ml_min'][i]:10.4g}  {rows['w_over_R'][i]:7.4f}  "
            f"{rows['dp_inner_Pa'][i]:13.4g}  {rows['dp_total_Pa'][i]:13.4g}  "
            f"{rows['seal_force_N'][i]:8.3g}  {leak[i]:13.4g}"
        )
    for note in notes:
        print(f"  note: {note}")


# --- design -------------------------------------------------------------------------


def design_outputs() -> tuple[Output, ...]:
    """``skfsi design``'s outputs: a :class:`~skfsi.design.Design`'s (its metadata)."""
    from .design import Design

    return schema.outputs(Design)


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
        type=float,
        default=limits.DESIGN_RTOL,
        metavar="rtol",
        help=f"relative tolerance of the confirming correction, in (0, "
        f"{limits.DESIGN_ACCEPT}] ({limits.DESIGN_RTOL})",
    )
    coupling_arguments(g)


def _design_run(args: argparse.Namespace) -> Result:
    from .design import DesignSpec, design_valve

    options = coupling_options(args)
    v = scene_values(args)
    for flag in ("Rc-mm", "E-MPa", "nu", "mu", "rho"):  # the scene's defaults
        if v[flag] is None and flag != "Rc-mm":
            v[flag] = schema.column(flag).default
    delta = v["delta"]
    if delta is not None:  # the designer's range, and the rim must cover the inner tube
        xi = schema.check("xi", v["xi"], lab=True)
        lo, hi = limits.DESIGN_DELTA_RANGE
        delta = in_range(
            "delta",
            delta,
            max(lo, xi),
            hi,
            lo_open=False,
            hi_open=False,
            lo_text=f"max({lo:g}, xi = {xi:.6g})",
            why="skfsi.limits.DESIGN_DELTA_RANGE, and the snapped cap (rim radius R sin(theta) "
            "= delta Rc) cannot close an inner tube wider than itself (--xi)",
        )
    if delta is not None and v["R-mm"] is not None and v["theta-deg"] is not None:
        # R and theta fixed: delta = R sin(theta) / Rc gives the channel (as in the scene)
        if v["Rc-mm"] is not None:
            raise ValueError(
                f"delta = {delta:.6g} and Rc = {v['Rc-mm']:.6g} mm are both given (delta, "
                "Rc-mm) with R and theta fixed: delta solves Rc; give one of them"
            )
        R = schema.check("R", v["R-mm"], lab=True)
        theta = in_range(
            "theta",
            v["theta-deg"],
            *limits.DESIGN_THETA_RANGE_DEG,
            lo_open=False,
            hi_open=False,
            unit=" deg",
            why="the opening angles the levels are validated for "
            "(skfsi.limits.DESIGN_THETA_RANGE_DEG)",
        )
        v["Rc-mm"], v["delta"] = R * math.sin(math.radians(theta)) / delta, None
    if v["Rc-mm"] is None:
        v["Rc-mm"] = schema.column("Rc-mm").default
    spec = DesignSpec.from_lab(
        v["Q-ml-min"],
        v["Rc-mm"],
        v["E-MPa"],
        R_mm=v["R-mm"],
        h_mm=v["h-mm"],
        theta_deg=v["theta-deg"],
        nu=v["nu"],
        mu=v["mu"],
        rho=v["rho"],
        xi=v["xi"],
        delta=v["delta"],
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
        valve_outputs,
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
        allow_abbrev=False,  # a prefix is not a flag: `loop --L 10` is not --L-mm
        description="Flow-induced snap-through of a pole-held spherical shell in Stokes pipe "
        "flow (Ledda et al.). SI inside; lab units (mm, MPa, mL/min, deg) in flag names.",
    )
    parser.add_argument("--version", action="version", version=f"skfsi {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for c in COMMANDS:
        p = sub.add_parser(
            c.name,
            allow_abbrev=False,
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
        name = unknown.split("=")[0]
        longer = [f for f in flags if f.startswith(name) and f != name and name.startswith("--")]
        close = difflib.get_close_matches(name, flags, n=1, cutoff=0.75)
        hint = f" (did you mean {close[0]}?)" if close else ""
        if longer:  # argparse's prefix matching is off: say so
            hint = f" (flags are not abbreviated: {', '.join(longer)}?)"
        spec = getattr(args, "scene_", None)
        why = dict(spec.refused if spec else ()).get(unknown.split("=")[0].lstrip("-"))
        if why:
            hint = f": {why}"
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


#: The report's keys that are scene inputs (a column of the schema as a key: ``R_mm``,
#: ``theta_deg``, ``delta``): printed to 7 digits, so that a design's shell fed back as
#: flags is the same scene (xi = delta within skfsi.limits.XI_DELTA_RTOL).
_INPUT_KEYS = frozenset(c.flag.replace("-", "_") for c in schema.COLUMNS)


def _format(value: Any, key: str = "") -> str:
    """``value`` as the report prints it: 4 digits, 7 for a scene input (``key``)."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.7g}" if key in _INPUT_KEYS else f"{value:.4g}"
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
    values = {k: _format(result[k], k) for k in keys}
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

"""``skfsi shell``: the snapping pressure of the cap under uniform live pressure."""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from .. import schema
from ..checks import ConvergenceError, integer
from ..result import Output, outputs, quantity
from ..result import Result as Declared
from ..scene import Shell
from ..settings import setting
from .command import Command
from .files import _write, plot_file
from .flags import (
    _modes,
    add_scene_arguments,
    modes_argument,
    scene_lab,
    setting_argument,
)
from .output import PLOT, Result, _warn


def shell_outputs() -> tuple[Output, ...]:
    """``skfsi shell``'s outputs: a :class:`~skfsi.reports.ShellReport`'s, its
    :class:`~skfsi.reports.ShellModes`' (with ``--modes``), their field metadata."""
    from ..reports import ShellModes, ShellReport

    return (*outputs(ShellReport), *outputs(ShellModes), *outputs(ImperfectSnap), PLOT)


_IMP = "with --modes --imperfection: "


@dataclass(frozen=True)
class ImperfectSnap(Declared):
    """``skfsi shell --modes N --imperfection A``: the snap of the cap with a stress-free
    imperfection of the critical mode's shape (:func:`skfsi.shell.imperfect.imperfect_snap`)."""

    imperfect_snap_n: int | None = quantity(
        "", _IMP + "the wave number of the imperfect cap's snap (0: none crosses before "
        "the fold, the imperfection is the fold's axisymmetric mode; null: its path reached "
        "no snap)", optional=True,
    )  # fmt: skip
    imperfect_snap_dp_over_dp_s: float | None = quantity(
        "", _IMP + "the imperfect cap's snap (its path's load maximum or a secondary "
        "bifurcation on it) over the axisymmetric snapping pressure", optional=True,
    )  # fmt: skip
    imperfect_snap_over_snap: float | None = quantity(
        "", _IMP + "its knock-down: the imperfect snap over the perfect cap's snap "
        "(snap_dp_over_dp_s)", optional=True,
    )  # fmt: skip
    imperfect_snap_dp_Pa: float | None = quantity(
        "Pa", _IMP + "the imperfect snap's pressure for this E", optional=True
    )
    imperfect_snap_end: str | None = quantity(
        "", _IMP + "how the imperfect cap's path ended", optional=True
    )
    imperfect_snap_xi: float | None = quantity(
        "", _IMP + "the mode's largest normal deflection at that snap (from the imperfect "
        "shape) / h", optional=True,
    )  # fmt: skip
    imperfect_snap_seconds: float | None = quantity(
        "s", _IMP + "time of following the imperfect cap's path", optional=True
    )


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
    setting_argument(p, "elements")
    p.add_argument(
        "--rim",
        choices=("free", "clamped"),
        default="free",
        help="free: the paper's pole-held cap, pressure on the concave side; "
        "clamped: the classical clamped cap, pressure on the convex side",
    )
    modes_argument(p, "the path up to the snap")
    p.add_argument(
        "--imperfection",
        metavar="A",
        type=float,
        default=None,
        help="with --modes: a stress-free imperfection of the critical mode's shape, of "
        "amplitude A h (largest normal deflection; e.g. 0.1), followed to its own snap "
        "(the imperfect_snap_* keys; Koiter's estimate uses the same A)",
    )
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
    elements = setting("elements")

    def check(n: int, why: str) -> None:
        integer(
            "elements",
            n,
            elements.lo,
            elements.hi,
            why=f"{why} (skfsi.limits.SHELL_ELEMENTS_MAX: 400 take ~4 s, 800 ~1 min)",
        )

    if args.elements is not None:  # refused before the solvers are imported (~1.5 s)
        check(args.elements, "the path's cost grows steeply with the elements")
    from ..reports import ShellReport
    from ..shell import shell_snap
    from ..shell.snapping import default_elements

    if args.elements is None:
        n = default_elements(shell.theta, shell.h_over_R)
        check(
            n,
            f"the default mesh for theta = {theta_deg:.6g} deg, R/h = {R_over_h:.6g} is too large",
        )
    else:
        n = args.elements
    modes = _modes(args)
    imperfection = args.imperfection
    if imperfection is not None:
        from ..shell.imperfect import check_imperfection

        imperfection = check_imperfection(imperfection)
        if modes is None:
            raise ValueError(
                f"imperfection = {imperfection:g}: --imperfection needs --modes N (the "
                "critical mode's shape)"
            )
    res = shell_snap(shell, elements=n, rim=args.rim)
    snap = res.snapping
    h_mm = lab["h-mm"] if lab["R-over-h"] is None else lab["R-mm"] / R_over_h
    out: Result = ShellReport.of(res, lab, R_over_h, h_mm, args.rim).as_dict()
    if modes is not None:
        out.update(_shell_harmonics(snap, modes, res.dp_s, imperfection))
    if args.plot:
        from ..plot import shell_chart
        from ..shell import full_path, inverted_state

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


def _shell_harmonics(snap, modes: int, dp_s: float, imperfection: float | None) -> Result:
    """``skfsi shell --modes``: the check along the path and Koiter's b (the keys of a
    :class:`~skfsi.reports.ShellModes`), with ``--imperfection`` an :class:`ImperfectSnap`'s."""
    from ..reports import ShellModes
    from ..shell.harmonic import koiter, shell_harmonics

    check = shell_harmonics(snap, modes)
    first = check.first
    kw: Result = {}
    k = None
    if first is not None:
        k = koiter(first.crossing, first.n, 0.1 if imperfection is None else imperfection)
        kw = dict(koiter_b=k.b, koiter_alpha=k.alpha, imperfection_over_h=k.imperfection)
        if k.knockdown is not None:
            kw["imperfect_dp_over_dp_s"] = max(0.0, k.knockdown) * check.lam_ratio
    modes_out = ShellModes(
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
    ).as_dict()
    if imperfection is not None:
        modes_out.update(_imperfect_keys(check, k, dp_s, imperfection, modes_out))
    return modes_out


def _imperfect_keys(check, k, dp_s: float, imperfection: float, modes_out: Result) -> Result:
    """The ``imperfect_snap_*`` keys (:class:`ImperfectSnap`)."""
    from ..shell.imperfect import imperfect_snap

    ps = imperfect_snap(check, imperfection, koiter_result=k)
    if ps.n is None:
        _warn(
            f"the imperfect cap's path (n = {check.first.n}) reached no snap: {ps.end}; "
            "the axisymmetric snapping pressure is reported"
        )
    snap = modes_out["snap_dp_over_dp_s"]
    return ImperfectSnap(
        imperfect_snap_n=ps.n,
        imperfect_snap_dp_over_dp_s=ps.ratio,
        imperfect_snap_over_snap=ps.ratio / snap if snap else None,
        imperfect_snap_dp_Pa=ps.ratio * dp_s,
        imperfect_snap_end=ps.end,
        imperfect_snap_xi=ps.xi,
        imperfect_snap_seconds=ps.seconds,
    ).as_dict()


def _path_snap_keys(check, k, dp_s: float) -> Result:
    """The ``snap_*`` keys: the snap along the path the shell takes (the ovalised branch)."""
    from ..shell.ovalised import path_snap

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


COMMAND = Command(
    "shell",
    "snapping pressure of the cap under uniform live pressure (milliseconds; seconds with --modes)",
    _shell_arguments,
    _shell_run,
    shell_outputs,
)

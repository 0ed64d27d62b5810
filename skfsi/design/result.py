"""The result of a design: :class:`Design`, its outputs declared on its fields."""

from __future__ import annotations

from dataclasses import dataclass, field

from .. import schema
from ..result import Result, quantity
from ..scene import Scene
from .evaluate import _scene
from .spec import DesignSpec


def _echo(name: str, note: str = ""):
    """The output echoing the scene input ``name`` in its lab unit (:mod:`skfsi.schema`)."""
    f = schema.field(name)
    return quantity(f.lab_unit, f"{f.doc}{note} (--{f.flag})")


@dataclass(frozen=True)
class Design(Result):
    """A designed valve shell and what it does (SI; ``*_ml_min``, ``*_mm``, ``*_deg`` lab).

    Its outputs are the fields declared with :func:`skfsi.result.quantity`, in the order
    of ``skfsi design --json`` (``as_dict``; ``skfsi design --help`` lists them with their
    units); ``spec`` is the inverse problem, ``threshold`` the confirming level's
    :class:`~skfsi.coupling.Threshold`. A new output is one field here and its value in
    the step of :func:`design_valve` that computes it.
    """

    spec: DesignSpec = field(repr=False)
    threshold: object = field(repr=False)  # the confirming level's Threshold
    Q_target_ml_min: float = quantity(
        "mL/min", "target: the valve's closing flow rate (--Q-ml-min)"
    )
    # the scene's inputs, as the schema declares them (unit, meaning, flag)
    Rc_mm: float = _echo("Rc")
    E_MPa: float = _echo("E")
    nu: float = _echo("nu")
    mu: float = _echo("mu")
    rho: float = _echo("rho", ", for the Reynolds number only")
    xi: float = _echo("xi")
    free: str = quantity("", "the shell parameter solved for (h unless fixed, then theta, then R)")
    R_mm: float = quantity("mm", "designed shell radius")
    h_mm: float = quantity("mm", "designed shell thickness")
    theta_deg: float = quantity("deg", "designed opening half-angle")
    R: float = quantity("m", "designed shell radius")
    h: float = quantity("m", "designed shell thickness")
    theta: float = quantity("rad", "designed opening half-angle")
    delta: float = quantity(
        "",
        "confinement R sin(theta) / Rc (default: the designer's, xi + 0.04 and wider until "
        "the valve's loop seals)",
    )
    rim_overlap: float = quantity(
        "", "delta - xi: the snapped rim's overlap with the inner tube's lip, / Rc"
    )
    R_over_h: float = quantity("", "radius over thickness")
    level: int = quantity(
        "",
        "confirming level of Q_cr: 3 (coupled, pressure and shear: the hierarchy's "
        "prediction) by default, or --level, or the cheapest of 2, 3 within --within",
    )
    within: float | None = quantity("", "the accuracy asked for, relative to level 3 (--within)")
    in_valve: bool = quantity(
        "",
        "the design's target is the valve's closing flow rate (the inner tube in the flow; "
        "the default, --in-valve); false (--no-in-valve, or level 1): the open channel's",
    )
    contact: str = quantity("", "the shell's contact with the lip in the loop (--contact)")
    lip_mm: float = quantity("mm", "the lip's wall thickness, its edge a full round (--lip-mm)")
    Q_cr_ml_min: float = quantity(
        "mL/min",
        "the valve's closing flow rate: the designed shell's threshold with the inner tube "
        "in the flow at the confirming level (at level 1, which has no tube, the open "
        "channel's), along the path the shell takes (the ovalised branch's snap where "
        "snap_n >= 1; the fold with --axisymmetric)",
    )
    axisymmetric: bool = quantity(
        "",
        "the design's threshold is the axisymmetric fold (--axisymmetric); false (the "
        "default): the snap along the path the shell takes",
    )
    axisymmetric_Q_cr_ml_min: float = quantity(
        "mL/min",
        "the designed shell's axisymmetric fold at the confirming level (in the valve, as "
        "Q_cr_ml_min): Q_cr_ml_min where the shell stays axisymmetric or with --axisymmetric",
    )
    snap_n: int | None = quantity(
        "",
        "the wave number of the designed shell's snap along the path it takes: 0 the "
        "axisymmetric fold, n >= 1 the ovalised branch's snap; null: not followed "
        "(--axisymmetric, or the branch could not be followed: see snap_end, a warning)",
    )
    snap_end: str | None = quantity(
        "", "how the ovalised branch ended, or why none was followed (null: --axisymmetric)"
    )
    Q_cr: float = quantity("m^3/s", "Q_cr_ml_min in SI")
    Q_cr_rel_error: float = quantity("", "Q_cr / target - 1")
    cauchy_cr: float = quantity("", "critical Cauchy number at the confirming level")
    w_cr_over_R: float | None = quantity("", "rim displacement at the threshold / R")
    Q_cr_level0_ml_min: float = quantity(
        "mL/min", "the design's closed-form threshold (the open channel: no tube)"
    )
    Q_cr_level1_ml_min: float = quantity(
        "mL/min", "the design's level-1 threshold (shell, disk pressure; the open channel)"
    )
    Q_cr_level3_ml_min: float | None = quantity(
        "mL/min",
        "the design's level-3 threshold in the valve (with shear: the hierarchy's "
        "prediction; null at level 1)",
    )
    Q_cr_valve_ml_min: float | None = quantity(
        "mL/min",
        "the design's threshold in the valve (the inner tube xi in the flow, L = 10 Rc; "
        "confirming level; null at level 1): Q_cr_ml_min",
    )
    open_channel_Q_cr_ml_min: float = quantity(
        "mL/min", "the design's threshold in the open channel (no inner tube), confirming level"
    )
    valve_rim_reaches_lip: bool | None = quantity(
        "",
        "in the valve the shell reaches the lip before its limit point: it closes without "
        "snapping, at Q_cr_valve_ml_min (null at level 1)",
    )
    level1_solution: dict = quantity(
        "", "the free parameter where level 1 meets the target (m or rad)"
    )
    confirm_history: list = quantity(
        "",
        "the confirming evaluations: the free parameter (m or rad) and its Q_cr_ml_min "
        "(flow_size: on the predictor's coarser flow mesh)",
    )
    bistable: bool = quantity(
        "", "whether the shell stays inverted at zero flow (stable inverted state)"
    )
    h_over_R: float = quantity("", "slenderness h/R")
    h_over_R_max: float = quantity("", "thin-shell limit of h/R (skfsi.limits.THIN_SHELL_LIMIT)")
    thin_margin: float = quantity("", "1 - (h/R) / h_over_R_max (> 0: thin)")
    Re: float = quantity("", "Reynolds number 2 rho Umax Rc / mu at Q_cr")
    Re_max: float = quantity("", "Stokes limit of Re (skfsi.limits.STOKES_RE_LIMIT)")
    Re_margin: float = quantity("", "1 - Re / Re_max (> 0: Stokes)")
    bistability: float = quantity("", "theta / sqrt(h/R)")
    bistability_min: float = quantity(
        "", "measured bistability threshold of theta / sqrt(h/R) for nu"
    )
    bistability_margin: float = quantity("", "bistability / bistability_min - 1 (> 0: bistable)")
    delta_max: float = quantity(
        "", "largest confinement of the flow models (skfsi.limits.DELTA_FE_MAX)"
    )
    delta_margin: float = quantity("", "1 - delta / delta_max (> 0: within the flow models)")
    seals: bool | None = quantity(
        "",
        "the valve's loop (skfsi loop at the confirming level) has a sealed state at the "
        "snap, pressed on the lip (null: the loop not run)",
    )
    seal_force_N: float | None = quantity(
        "N", "the lip's ring force on the sealed cap at the snap (the loop's)"
    )
    seal_mode: str | None = quantity(
        "", "where the sealed cap touches the lip: face, pin or round (skfsi loop's)"
    )
    lift_Q_ml_min: float | None = quantity(
        "mL/min", "the falling flow rate at which the seal opens (the loop's lift-off)"
    )
    seal_margin: float | None = quantity(
        "",
        "1 - lift_Q_ml_min / Q_cr_ml_min: the fraction by which the flow may fall from the "
        "snap before the seal opens (from the loop's sealed states; null: no seal)",
    )
    sensitivity: dict = quantity(
        "",
        "d ln Q_cr / d ln x for x = h, R, theta, Rc (level 1, central differences of 2 %; "
        "the others held), E (1) and mu (-1) exactly, rho (0 in Stokes flow)",
    )
    sensitivity_level: int = quantity("", "level of the sensitivities and of the 3 % h effect")
    Q_cr_h_plus_3pct_ml_min: float = quantity(
        "mL/min", "Q_cr if h is 3 % thicker (level-1 ratio x Q_cr)"
    )
    Q_cr_h_minus_3pct_ml_min: float = quantity(
        "mL/min", "Q_cr if h is 3 % thinner (level-1 ratio x Q_cr)"
    )
    S_bar: float | None = quantity(
        "",
        "the valve's pressure-drop jump per length / (mu Umax / Rc^2) at the snap, from the "
        "loop's sealed state (null: no seal)",
    )
    S_bar_theory: float = quantity("", "eq. 4 (Poiseuille in both channels) at xi")
    S_Pa_per_m: float | None = quantity(
        "Pa/m",
        "the valve's pressure-drop jump per inner-tube length at the snap, from the loop's "
        "sealed state (null: no seal)",
    )
    stays_inverted: bool | None = quantity(
        "",
        "the snapped cap stays inverted at zero flow: the valve's inverted branch reaches "
        "zero flow before its reset (the loop's; null: the loop found no reset; the "
        "shell's own check without the loop)",
    )
    reset_Q_ml_min: float | None = quantity(
        "mL/min",
        "reverse flow rate (negative: flowing upstream) that snaps the inverted shell back",
    )
    reset_stability: float = quantity(
        "", "smallest eigenvalue of the shell's tangent just before the reset"
    )
    reset_level: int = quantity(
        "",
        "level of reset_Q_ml_min: the loop's (2 or 3, in the valve with its inner tube), or 1 "
        "(uniform pressure, --reset-level 1)",
    )
    reset_Q_level1_ml_min: float | None = quantity(
        "mL/min", "the reset at level 1 (shell, disk pressure)"
    )
    reset_w_over_R: float = quantity("", "rim displacement at the reset / R")
    loop_snap_Q_ml_min: float | None = quantity(
        "mL/min",
        "the loop's own snap (its axisymmetric open branch's maximum): "
        "axisymmetric_Q_cr_ml_min (Q_cr_ml_min unless the shell ovalises first)",
    )
    loop_flow_solves: int = quantity("", "Stokes solves of the valve's loop")
    loop_notes: list = quantity("", "what the loop could not follow, and why")
    reset_note: str = quantity("", "how the reset was computed")
    w_inverted_zero_over_R: float | None = quantity(
        "", "rim displacement / R where the inverted branch has zero load"
    )
    hysteresis_ml_min: float | None = quantity(
        "mL/min", "width of the valve's hysteresis loop: Q_cr_ml_min - reset_Q_ml_min"
    )
    harmonic_level: int = quantity(
        "",
        "level of the harmonic bifurcation check (3 for a level-2 or 3 design, else 1; "
        "n = 1-8 and on)",
    )
    axisymmetric_holds: bool | None = quantity(
        "", "no wave number n >= 1 becomes unstable before that level's threshold (else a warning)"
    )
    asymmetric_n: int | None = quantity(
        "", "the wave number that becomes unstable first (null: none)"
    )
    asymmetric_Q_cr_ml_min: float | None = quantity(
        "mL/min", "the flow rate where it does (null: none)"
    )
    seconds: float = quantity("s", "time of the computation")
    warnings: tuple[str, ...] = ()

    @property
    def scene(self) -> Scene:
        return _scene(self.spec, self.R, self.h, self.theta)

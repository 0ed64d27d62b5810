r"""The valve engineer's inverse problem: the shell whose valve closes at a given flow rate.

Given the channel (``Rc``), the material (``E``, ``nu``), the fluid (``mu``, ``rho``),
the valve's inner tube (``xi``) and a target flow rate ``Q``, :func:`design_valve` finds
a pole-held spherical cap that closes the valve at ``Q`` — snaps onto the inner tube's
lip, in the valve, at the level the hierarchy trusts — and seals it there, while it stays
bistable (``theta / sqrt(h/R)`` above the measured threshold of
:func:`skfsi.limits.bistability_threshold`), thin (``h/R <= THIN_SHELL_LIMIT = 0.05``)
and in the Stokes regime (``Re <= 2``); it reports its margins, its sensitivities, and
from the valve's own loop the seal, the pressure jump ``S``, the lift-off and the reset.

Unknowns and defaults
---------------------
A shell has three lengths, ``R``, ``h``, ``theta``; a flow rate fixes one combination.
Exactly one of them is solved for, the others are given or take these defaults:

* ``delta = R sin(theta) / Rc``, the rim's radius, is a design variable: a rim on the
  lip's radius (delta = xi) is held by no frictionless lip (the snapped cap slips into
  the inner tube, ``docs/guide/valve.md``), so the designer starts at
  ``xi +`` :data:`~skfsi.limits.DESIGN_OVERLAP` and widens the overlap by that step until
  the valve's loop seals (below); a given delta must be at least xi;
* ``xi`` defaults to :data:`~skfsi.limits.DESIGN_XI` = 0.76 (the paper's valve), the lip
  to the mirror image of the undeformed cap's circle of radius Ri, ``L = VALVE_L`` Rc;
* ``theta`` defaults to :data:`~skfsi.limits.DESIGN_THETA_DEG` = 35 deg;
* the free parameter is ``h`` unless ``h`` is given; then ``theta`` (at the given
  ``R``, or at the designer's delta); with ``h`` and ``theta`` given, ``R``. Fixing all
  three leaves nothing to design (``skfsi snap`` evaluates a given shell).

Search, confirm, seal
---------------------
1. Level 1 (the shell under the rigid disk's uniform FE pressure, milliseconds) on a
   grid of the free parameter across its admissible range (thin, bistable, delta in
   :data:`~skfsi.limits.DESIGN_DELTA_RANGE`, theta in
   :data:`~skfsi.limits.DESIGN_THETA_RANGE_DEG`, ``h/R >=``
   :data:`~skfsi.limits.DESIGN_H_OVER_R_MIN`) brackets the target; Illinois in
   ``(ln p, ln Q)`` (:func:`skfsi.numerics.bracketed_root`) solves it to 1e-5. No
   crossing: the target is infeasible and the error names the binding constraint.
2. The confirming level — 3 (coupled, pressure and shear: the hierarchy's prediction)
   by default, or with ``within`` the cheapest of 2, 3 within it of level 3
   (:func:`skfsi.coupling.cheapest_level`), or ``level`` — in the valve (the inner tube
   in the flow; ``in_valve=False``, and level 1, the open channel) corrects it: secant
   steps in ``(ln p, ln Q_cr)`` (:func:`skfsi.numerics.secant`) whose first slope is
   level 1's, until ``Q_cr`` is within :data:`~skfsi.limits.DESIGN_RTOL` (0.5 %) of the
   target, at most :data:`~skfsi.limits.DESIGN_EVALUATIONS_MAX` evaluations; a result
   beyond :data:`~skfsi.limits.DESIGN_ACCEPT` (5 %) is an error, never a silent answer.
3. The valve's loop on the design (:func:`skfsi.coupling.valve.predict_loop` at the
   confirming level, the seat ``contact``, ``lip``): the sealed state at the snap, its
   seal force and S, the lift-off, the reset (the minimum of the flow rate along the
   inverted branch in the valve, under reverse flow), the hysteresis. A loop without a
   sealed state at the snap is not a design: the next overlap is tried, and where none
   is left (or delta is given or decided by a fixed R and theta) the design is refused
   with the loop's reason (the friction or the overlap that would seal it).

``Q_cr_ml_min`` is the valve's closing flow rate; ``open_channel_Q_cr_ml_min`` the same
shell's threshold without the inner tube at the confirming level, and level 0's and 1's
(which have no tube) are the open channel's too. The sensitivities ``d ln Q_cr / d ln
x`` are level-1 central differences (2 %) for h, R, theta and Rc, the others held; those
to E (+1) and mu (-1) are exact (dp_b is linear in E, the Stokes traction in mu Umax);
the 3 % error in h is level 1's ratio applied to the confirmed ``Q_cr``. The shell's own
reset (:func:`shell_reset`: its inverted branch under uniform pressure, followed by
displacement control from the zero-load state; level 1's reverse flow is ``lam_r`` times
its flow per unit ``lam``) guides the loop's and is reported as
``reset_Q_level1_ml_min``; with ``reset_level = 1`` it is the reset, and the loop is not
run (the seal keys null, said in a warning).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from .checks import ConvergenceError, SkfsiWarning, in_range, magnitude
from .limits import (
    DESIGN_ACCEPT,
    DESIGN_DELTA_RANGE,
    DESIGN_EVALUATIONS_MAX,
    DESIGN_H_OVER_R_MIN,
    DESIGN_OVERLAP,
    DESIGN_RTOL,
    DESIGN_THETA_DEG,
    DESIGN_THETA_RANGE_DEG,
    DESIGN_XI,
    HARMONIC_MODES,
    STOKES_RE_LIMIT,
    THIN_SHELL_LIMIT,
    VALVE_L,
    VALVE_XI,
    bistability_threshold,
)
from .numerics import Sample, Tolerance, bracketed_root, secant
from .progress import Progress
from .result import Result, quantity
from .scales import ML_PER_MIN, MM, MPA, poiseuille_Q, reynolds
from .scene import Channel, Flow, Fluid, Scene, Shell
from .shell.reset import ShellReset, shell_reset

__all__ = [
    "DesignSpec",
    "Design",
    "ShellReset",
    "design_valve",
    "shell_reset",
    "stokes_flow_limit",
]

#: Grid points of the level-1 bracketing search over the free parameter.
GRID_POINTS = 17
#: Relative step of the level-1 central differences of the sensitivities.
SENSITIVITY_STEP = 0.02
#: The error in h whose effect on Q_cr is reported (the issue asks for 3 %).
H_ERROR = 0.03
#: The smallest bistability margin that survives the reported error in h (theta /
#: sqrt(h/R) moves by half of it): below it, a warning.
BISTABILITY_MARGIN_MIN = 0.5 * H_ERROR


@dataclass(frozen=True)
class DesignSpec:
    """The inputs of the inverse problem (SI).

    Attributes
    ----------
    Q : float
        Target critical flow rate, m^3/s.
    Rc : float
        Channel radius, m.
    E, nu : float
        Young's modulus (Pa) and Poisson ratio of the shell.
    mu, rho : float
        Viscosity (Pa s) and density (kg/m^3) of the fluid; rho only enters the
        Reynolds-number check.
    xi : float
        Inner-tube ratio Ri / Rc of the valve, in [XI_VALVE_MIN, XI_VALVE_MAX].
    R, h, theta : float or None
        Fix the shell's radius (m), thickness (m) or opening angle (rad); None: free or
        defaulted (module docstring).
    delta : float or None
        Confinement R sin(theta) / Rc used where R or theta is not fixed; None: the
        designer's, ``xi + DESIGN_OVERLAP`` and wider until the valve's loop seals. At
        least ``xi`` (the rim must cover the inner tube).
    level : int or None
        Confirming level, 1, 2 or 3; None (default): 3, the hierarchy's prediction, or
        with ``within`` the cheapest of 2 and 3 within it of level 3
        (:func:`skfsi.coupling.cheapest_level`).
    within : float or None
        Instead of ``level``: the accuracy asked for, relative to level 3.
    reset_level : int
        2 (default): the valve's loop at the confirming level gives the seal, the lift-off
        and the reset (:func:`skfsi.coupling.valve.predict_loop`); 1: the shell's own
        reset only, no loop (the seal keys null).
    rtol : float
        Relative tolerance of the confirming correction.
    in_valve : bool or None
        Design on the threshold in the valve (the inner tube in the flow at the
        confirming level, 2 or 3; None: the default at those levels) or, False, on the
        open channel's (the default at level 1, which does not model the tube).
    contact : str
        The shell's contact with the lip in the loop: ``"face"`` (default) or
        ``"mid-surface"`` (:data:`skfsi.coupling.valve.CONTACTS`).
    lip : float
        The lip's wall thickness, m (0: sharp; :func:`~skfsi.coupling.valve.predict_loop`).
    """

    Q: float
    Rc: float
    E: float
    nu: float = 0.5
    mu: float = 1.0
    rho: float = 970.0
    xi: float = DESIGN_XI
    R: float | None = None
    h: float | None = None
    theta: float | None = None
    delta: float | None = None
    level: int | None = None
    reset_level: int = 2
    rtol: float = DESIGN_RTOL
    in_valve: bool | None = None
    within: float | None = None
    contact: str = "face"
    lip: float = 0.0

    def __post_init__(self) -> None:
        # the scene's own checks (magnitudes, ranges) run on each candidate; the
        # designer's own inputs are checked here, by name
        magnitude("Q", self.Q, " m^3/s")
        Channel(self.Rc)
        Fluid(self.mu, self.rho)
        magnitude("E", self.E, " Pa")
        in_range("nu", self.nu, -1.0, 0.5, hi_open=False)
        VALVE_XI.check(self.xi)
        if self.R is not None:
            magnitude("R", self.R, " m")
        if self.h is not None:
            magnitude("h", self.h, " m")
        if self.theta is not None:
            lo, hi = (math.radians(a) for a in DESIGN_THETA_RANGE_DEG)
            in_range(
                "theta",
                self.theta,
                lo,
                hi,
                lo_open=False,
                hi_open=False,
                unit=" rad",
                why="the opening angles the levels are validated for "
                "(skfsi.limits.DESIGN_THETA_RANGE_DEG)",
            )
        if self.delta is not None:
            in_range(
                "delta",
                self.delta,
                *DESIGN_DELTA_RANGE,
                lo_open=False,
                hi_open=False,
                why="skfsi.limits.DESIGN_DELTA_RANGE",
            )
        fixed = [n for n in ("R", "h", "theta") if getattr(self, n) is not None]
        if len(fixed) == 3:
            raise ValueError(
                "R, h and theta are all fixed: nothing is left to design; leave one free "
                "(skfsi snap gives the threshold of a given shell)"
            )
        if self.delta is not None and self.R is not None and self.theta is not None:
            raise ValueError(
                "delta cannot be set together with both R and theta: it is R sin(theta) / Rc"
            )
        if self.delta is not None and (
            (self.free == "theta" and self.R is not None) or self.free == "R"
        ):
            raise ValueError(
                f"delta = {self.delta:.6g} cannot be set here: with "
                f"{', '.join(n for n in ('R', 'h', 'theta') if getattr(self, n) is not None)} "
                f"fixed, the solved {self.free} decides delta = R sin(theta) / Rc"
            )
        if self.level is not None and self.within is not None:
            raise ValueError("level and within are alternatives: give one of them")
        if self.within is not None:
            in_range("within", self.within, 0.0, math.inf)
        if self.level is not None and self.level not in (1, 2, 3):
            raise ValueError(f"level = {self.level!r} is not one of (1, 2, 3)")
        if self.reset_level not in (1, 2):
            raise ValueError(f"reset_level = {self.reset_level!r} is not one of (1, 2)")
        in_range("rtol", self.rtol, 0.0, DESIGN_ACCEPT, hi_open=False)
        if self.in_valve and self.level == 1:
            raise ValueError(
                f"in_valve at level = {self.level}: levels 0 and 1 do not model the inner "
                "tube; design in the valve at level 2 or 3"
            )
        if self.delta is not None and self.delta < self.xi * (1.0 - 1e-12):
            raise ValueError(
                f"delta = {self.delta:.6g} is below xi = {self.xi:.6g}: the snapped cap's rim "
                "(R sin(theta)) would lie inside the inner tube's radius and could not seal "
                f"it; the allowed range is [xi, {DESIGN_DELTA_RANGE[1]}]"
            )
        if self.contact not in ("face", "mid-surface"):
            raise ValueError(f"contact = {self.contact!r} is not one of ('face', 'mid-surface')")
        if not (math.isfinite(self.lip) and 0.0 <= self.lip < self.xi * self.Rc):
            raise ValueError(
                f"lip = {self.lip / MM:g} mm is outside the allowed range [0, Ri = "
                f"{self.xi * self.Rc / MM:.6g}) mm"
            )

    @property
    def confirming_level(self) -> int:
        """The level given, or 3 (``within`` is resolved by the designer)."""
        return 3 if self.level is None else self.level

    @property
    def valve(self) -> bool:
        """Whether the design's target is the valve's threshold (``in_valve`` resolved)."""
        return self.confirming_level >= 2 if self.in_valve is None else bool(self.in_valve)

    @classmethod
    def from_lab(
        cls,
        Q_ml_min: float,
        Rc_mm: float,
        E_MPa: float,
        *,
        R_mm: float | None = None,
        h_mm: float | None = None,
        theta_deg: float | None = None,
        **kw,
    ) -> DesignSpec:
        """From lab units: mL/min, mm, MPa, deg (other keywords as the class)."""
        return cls(
            Q=magnitude("Q", Q_ml_min, " mL/min") * ML_PER_MIN,
            Rc=magnitude("Rc", Rc_mm, " mm") * MM,
            E=magnitude("E", E_MPa, " MPa") * MPA,
            R=None if R_mm is None else magnitude("R", R_mm, " mm") * MM,
            h=None if h_mm is None else magnitude("h", h_mm, " mm") * MM,
            theta=None
            if theta_deg is None
            else math.radians(
                in_range(
                    "theta",
                    theta_deg,
                    *DESIGN_THETA_RANGE_DEG,
                    lo_open=False,
                    hi_open=False,
                    unit=" deg",
                    why="the opening angles the levels are validated for "
                    "(skfsi.limits.DESIGN_THETA_RANGE_DEG)",
                )
            ),
            **kw,
        )

    @property
    def Q_ml_min(self) -> float:
        return self.Q / ML_PER_MIN

    @property
    def free(self) -> str:
        """The parameter solved for: ``h`` unless fixed, then ``theta``, then ``R``."""
        if self.h is None:
            return "h"
        return "theta" if self.theta is None else "R"


def stokes_flow_limit(Rc: float, mu: float, rho: float) -> float:
    """Largest flow rate (m^3/s) with ``Re = 2 rho Umax Rc / mu <= STOKES_RE_LIMIT``."""
    umax = STOKES_RE_LIMIT * mu / (2.0 * rho * Rc)
    return poiseuille_Q(umax, Rc)


# --- geometry of the free parameter -------------------------------------------------------


@dataclass(frozen=True)
class _Free:
    """The free parameter: its name, ``shape(p) -> (R, h, theta)`` and range ``(lo, hi)``."""

    name: str
    shape: object
    lo: float
    hi: float


def _geometry(spec: DesignSpec) -> _Free:
    """The free parameter ``p``: its name, ``shape(p) -> (R, h, theta)`` and range."""
    Rc = spec.Rc
    delta = spec.xi if spec.delta is None else spec.delta
    th_lo, th_hi = (math.radians(a) for a in DESIGN_THETA_RANGE_DEG)
    d_lo, d_hi = DESIGN_DELTA_RANGE
    if spec.free == "h":
        if spec.R is not None and spec.theta is not None:
            R, theta = spec.R, spec.theta
        elif spec.R is not None:
            s = delta * Rc / spec.R
            if not s < 1.0:
                raise ValueError(
                    f"R = {spec.R / MM:.6g} mm is below the rim radius delta Rc = "
                    f"{delta * Rc / MM:.6g} mm: no cap of that radius reaches delta = "
                    f"{delta:.4g}; fix theta or a smaller delta"
                )
            R, theta = spec.R, math.asin(s)
            lo_deg, hi_deg = DESIGN_THETA_RANGE_DEG
            if not lo_deg <= math.degrees(theta) <= hi_deg:
                raise ValueError(
                    f"R = {spec.R / MM:.6g} mm gives theta = asin(delta Rc / R) = "
                    f"{math.degrees(theta):.4g} deg at delta = {delta:.4g}, outside the "
                    f"designer's range [{lo_deg:g}, {hi_deg:g}] deg: choose R in "
                    f"[{delta * Rc / math.sin(math.radians(hi_deg)) / MM:.4g}, "
                    f"{delta * Rc / math.sin(math.radians(lo_deg)) / MM:.4g}] mm or fix theta"
                )
        else:
            theta = math.radians(DESIGN_THETA_DEG) if spec.theta is None else spec.theta
            R = delta * Rc / math.sin(theta)
        h_hi = R * min(THIN_SHELL_LIMIT, (theta / bistability_threshold(spec.nu)) ** 2)
        return _Free("h", lambda p: (R, p, theta), DESIGN_H_OVER_R_MIN * R, h_hi)
    h = spec.h
    # the rim must cover the inner tube (delta >= xi, the seal) where R or theta decides it
    d_lo = max(d_lo, spec.xi)
    if spec.free == "theta":
        if spec.R is not None:
            R = spec.R
            hi = th_hi if R * math.sin(th_hi) <= d_hi * Rc else math.asin(min(1.0, d_hi * Rc / R))
            lo = th_lo if R * math.sin(th_lo) >= d_lo * Rc else math.asin(min(1.0, d_lo * Rc / R))
            return _Free("theta", lambda p: (R, h, p), lo, hi)
        return _Free("theta", lambda p: (delta * Rc / math.sin(p), h, p), th_lo, th_hi)
    theta = spec.theta
    return _Free(
        "R", lambda p: (p, h, theta), d_lo * Rc / math.sin(theta), d_hi * Rc / math.sin(theta)
    )


def _violations(spec: DesignSpec, R: float, h: float, theta: float) -> list[str]:
    """The constraints a candidate shell breaks, as phrases (empty: admissible)."""
    out = []
    hr = h / R
    delta = R * math.sin(theta) / spec.Rc
    thr = bistability_threshold(spec.nu)
    if hr > THIN_SHELL_LIMIT:
        out.append(f"thin: h/R = {hr:.4g} > {THIN_SHELL_LIMIT}")
    if not theta / math.sqrt(hr) > thr:
        out.append(f"bistable: theta/sqrt(h/R) = {theta / math.sqrt(hr):.4g} <= {thr:.3g}")
    if hr < DESIGN_H_OVER_R_MIN * (1.0 - 1e-9):
        out.append(f"h/R = {hr:.3g} < {DESIGN_H_OVER_R_MIN} (skfsi.limits.DESIGN_H_OVER_R_MIN)")
    lo, hi = DESIGN_DELTA_RANGE
    if not lo * (1.0 - 1e-9) <= delta <= hi * (1.0 + 1e-9):
        out.append(f"confinement: delta = {delta:.4g} outside [{lo}, {hi}]")
    if delta < spec.xi * (1.0 - 1e-9):
        out.append(f"the seal: delta = {delta:.4g} < xi = {spec.xi:.4g} (the rim inside the tube)")
    return out


def _scene(spec: DesignSpec, R: float, h: float, theta: float) -> Scene:
    channel = Channel(spec.Rc)
    return Scene(
        shell=Shell(R=R, h=h, theta=theta, E=spec.E, nu=spec.nu),
        channel=channel,
        fluid=Fluid(spec.mu, spec.rho),
        flow=Flow.from_Q(spec.Q, channel),
    )


def _valve_scene(spec: DesignSpec, R: float, h: float, theta: float) -> Scene | None:
    """The design's scene with the valve's inner tube (xi, the lip's default, VALVE_L),
    or None where the rim does not cover the tube (delta < xi)."""
    from dataclasses import replace

    from .scene import InnerTube

    scene = _scene(spec, R, h, theta)
    if scene.delta < spec.xi * (1.0 - 1e-9):
        return None
    xi = min(spec.xi, scene.delta)  # delta = xi given, to round-off
    return replace(scene, inner_tube=InnerTube.from_xi(xi, scene.channel, VALVE_L * spec.Rc))


def _quiet(fn, *a, **kw):
    """``fn(*a, **kw)`` with skfsi's warnings recorded, not shown: ``(value, messages)``."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SkfsiWarning)
        value = fn(*a, **kw)
    return value, [str(w.message) for w in caught if issubclass(w.category, SkfsiWarning)]


def _q_level(
    spec: DesignSpec,
    R: float,
    h: float,
    theta: float,
    level: int,
    options=None,
    modes=None,
    valve: bool = False,
):
    """The threshold of the shell ``(R, h, theta)`` at ``level``, in the open channel or
    (``valve``) with the valve's inner tube."""
    from .coupling import predict_threshold

    def run():
        scene = _valve_scene(spec, R, h, theta) if valve else _scene(spec, R, h, theta)
        if scene is None:
            raise ValueError(
                f"in_valve: the shell's rim ({_describe(spec, 'R', R)}, theta = "
                f"{math.degrees(theta):.4g} deg: delta = {R * math.sin(theta) / spec.Rc:.4g}) "
                f"does not cover the inner tube (xi = {spec.xi:.4g})"
            )
        # the traction held in the harmonic check (flow_response=False): the flow's response
        # costs minutes per shell (validation/harmonic_flow.py), the design's probes many
        return predict_threshold(scene, level, options=options, modes=modes, flow_response=False)

    # the scene inside _quiet: the probes of the sensitivities warn about themselves
    # (a perturbed shell below the bistability threshold), not about the design
    return _quiet(run)[0]


def _describe(spec: DesignSpec, name: str, p: float) -> str:
    if name in ("h", "R"):
        return f"{name} = {p / MM:.4g} mm"
    return f"theta = {math.degrees(p):.4g} deg"


def _fixed(spec: DesignSpec) -> str:
    """The given shell parameters (or the target), for the start of an error message."""
    given = [n for n in ("R", "h", "theta") if getattr(spec, n) is not None]
    parts = [_describe(spec, n, getattr(spec, n)) for n in given]
    return ", ".join(parts) or f"Q = {spec.Q_ml_min:.6g} mL/min"


def _level1_solve(spec: DesignSpec) -> tuple[_Free, float, float]:
    """Level-1 search: ``(free, p, dlnQ/dlnp at p)``, the free parameter and where level 1
    meets the target; ``ValueError`` if infeasible. A grid brackets the target
    (:func:`_bracket`), a bracketed secant solves it (:func:`_illinois`)."""
    free = _geometry(spec)
    name, shape, lo, hi = free.name, free.shape, free.lo, free.hi
    if not lo < hi:
        R, h, theta = shape(lo)
        why = "; ".join(_violations(spec, R, h, theta)) or "empty range"
        raise ValueError(f"{_fixed(spec)}: no admissible {name} for this geometry ({why})")
    target = math.log(spec.Q)

    def logq(p: float) -> float | None:
        R, h, theta = shape(p)
        if _violations(spec, R, h, theta):
            return None
        try:
            return math.log(_q_level(spec, R, h, theta, 1).Q_cr)
        except (ConvergenceError, ValueError):
            return None

    (pa, fa), (pb, fb) = _bracket(spec, free, logq)
    p = _illinois(logq, target, (math.log(pa), fa - target), (math.log(pb), fb - target))
    slope = (fb - fa) / (math.log(pb) - math.log(pa))  # the grid's, refined below
    fp, fm = logq(p * (1 + SENSITIVITY_STEP)), logq(p / (1 + SENSITIVITY_STEP))
    if fp is not None and fm is not None:
        slope = (fp - fm) / (2.0 * math.log1p(SENSITIVITY_STEP))
    return free, p, slope


def _bracket(spec: DesignSpec, free: _Free, logq):
    """Two neighbouring points ``(p, ln Q1)`` of a grid over the free parameter's range
    whose level-1 Q_cr straddle the target; ``ValueError`` naming the binding constraint
    where no admissible shell reaches it."""
    name, shape, lo, hi = free.name, free.shape, free.lo, free.hi
    target = math.log(spec.Q)
    grid = np.exp(np.linspace(math.log(lo), math.log(hi), GRID_POINTS))
    grid[0], grid[-1] = lo * (1 + 1e-9), hi * (1 - 1e-9)
    pts = [(p, logq(p)) for p in grid]
    ok = [(p, f) for p, f in pts if f is not None]
    if not ok:
        raise ValueError(
            f"Q = {spec.Q_ml_min:.6g} mL/min: no shell of this geometry snaps at level 1 "
            f"({name} in [{_describe(spec, name, lo)}, {_describe(spec, name, hi)}])"
        )
    cross = [k for k in range(len(ok) - 1) if (ok[k][1] - target) * (ok[k + 1][1] - target) <= 0]
    if cross:
        return ok[cross[0]], ok[cross[0] + 1]
    fmax = max(ok, key=lambda t: t[1])
    fmin = min(ok, key=lambda t: t[1])
    if target > fmax[1]:
        R, h, theta = shape(fmax[0])
        binding = _binding(spec, shape, fmax[0], lo, hi)
        raise ValueError(
            f"Q = {spec.Q_ml_min:.6g} mL/min is infeasible: the stiffest admissible shell "
            f"(R = {R / MM:.4g} mm, h = {h / MM:.4g} mm, theta = {math.degrees(theta):.4g} "
            f"deg, limited by {binding}) snaps at {math.exp(fmax[1]) / ML_PER_MIN:.4g} "
            f"mL/min (level 1, above levels 2/3){_stiffer(spec)}"
        )
    R, h, theta = shape(fmin[0])
    raise ValueError(
        f"Q = {spec.Q_ml_min:.6g} mL/min is infeasible: the most compliant admissible "
        f"shell (R = {R / MM:.4g} mm, h = {h / MM:.4g} mm, theta = "
        f"{math.degrees(theta):.4g} deg, limited by "
        f"{_binding(spec, shape, fmin[0], lo, hi)}) snaps at "
        f"{math.exp(fmin[1]) / ML_PER_MIN:.4g} mL/min (level 1)"
    )


def _illinois(logq, target: float, a: tuple[float, float], b: tuple[float, float]) -> float:
    """The root ``p`` of ``ln Q1(p) = target`` in the bracket ``a = (ln pa, ga)``, ``b``
    (``g = ln Q1 - target``): Illinois in ``ln p`` (:func:`skfsi.numerics.bracketed_root`)
    to ``|g| <= 1e-5``; a step whose shell is inadmissible is replaced by a bisection."""

    def evaluate(x: float, near: Sample):
        g = logq(math.exp(x))
        return None if g is None else g - target

    root = bracketed_root(
        evaluate, Sample(*a), Sample(*b), Tolerance(ftol=1e-5), where="the level-1 search"
    )
    return math.exp(root.x)


def _stiffer(spec: DesignSpec) -> str:
    """What to change for a stiffer admissible shell, by the parameter being solved."""
    if spec.free == "h":  # thicker is capped by bistability, h/R < (theta / threshold)^2
        return "; fix a larger theta (or a smaller delta and xi)"
    if spec.free == "theta":  # a deeper cap is softer: the shallow end is already there
        return "; fix a thicker h or a smaller R"
    return "; fix a thicker h or a larger theta"


def _binding(spec: DesignSpec, shape, p: float, lo: float, hi: float) -> str:
    """Which bound of the free parameter's range ``p`` sits at, as a phrase."""
    end = hi if abs(math.log(p / hi)) < abs(math.log(p / lo)) else lo
    R, h, theta = shape(end)
    thr = bistability_threshold(spec.nu)
    hr = h / R
    delta = R * math.sin(theta) / spec.Rc
    near = []
    if abs(hr / THIN_SHELL_LIMIT - 1) < 0.02:
        near.append(f"thinness h/R <= {THIN_SHELL_LIMIT}")
    if abs(theta / math.sqrt(hr) / thr - 1) < 0.02:
        near.append(f"bistability theta/sqrt(h/R) > {thr:.3g}")
    if abs(hr / DESIGN_H_OVER_R_MIN - 1) < 0.02:
        near.append(f"h/R >= {DESIGN_H_OVER_R_MIN}")
    if abs(delta / spec.xi - 1) < 0.02:
        near.append(f"the seal delta >= xi = {spec.xi:.4g} (the rim over the inner tube)")
    for d in DESIGN_DELTA_RANGE:
        if abs(delta / d - 1) < 0.02:
            near.append(f"the confinement range delta in {list(DESIGN_DELTA_RANGE)}")
    for a in DESIGN_THETA_RANGE_DEG if spec.theta is None else ():  # a given theta binds nothing
        if abs(math.degrees(theta) / a - 1) < 0.02:
            near.append(f"the angle range theta in {list(DESIGN_THETA_RANGE_DEG)} deg")
    return " and ".join(dict.fromkeys(near)) or "the grid's admissible range"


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
    Rc_mm: float = quantity("mm", "channel radius (--Rc-mm)")
    E_MPa: float = quantity("MPa", "Young's modulus (--E-MPa)")
    nu: float = quantity("", "Poisson ratio (--nu)")
    mu: float = quantity("Pa s", "viscosity (--mu)")
    rho: float = quantity("kg/m^3", "density (--rho), for the Reynolds number only")
    xi: float = quantity("", "inner-tube ratio Ri / Rc of the valve (--xi)")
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
        "channel's)",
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
        "", "the confirming evaluations: the free parameter (m or rad) and its Q_cr_ml_min"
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
        "mL/min", "the loop's own snap (its open branch's maximum): Q_cr_ml_min again"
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



def design_valve(spec: DesignSpec, options=None, progress: bool | None = None) -> Design:
    """Solve the inverse problem of ``spec`` (module docstring); a :class:`Design`.

    ``options`` (:class:`~skfsi.coupling.CouplingOptions`) are the numerical settings
    of the confirming levels 2/3. Raises ``ValueError`` for an infeasible target (the
    message names the failed constraint) and :class:`ConvergenceError` if the
    confirming correction does not reach :data:`~skfsi.limits.DESIGN_ACCEPT`.
    ``progress`` forces the progress line (:class:`skfsi.progress.Progress`: the step
    being done) on or off; by default it is on where stderr and stdout are terminals.

    The steps, each a function of its own: the Stokes limit of the channel
    (:func:`stokes_flow_limit`), the level-1 search (:func:`_level1_solve`), the
    confirming correction (:func:`_confirm`), the design at the other levels
    (:func:`_other_levels`), the sensitivities (:func:`_sensitivities`), the reset
    (:func:`_reset`), the margins (:func:`_margins`) and the warnings
    (:func:`_design_warnings`).
    """
    from .coupling import CouplingOptions

    if not isinstance(spec, DesignSpec):
        raise ValueError(f"spec must be a DesignSpec, got {type(spec).__name__}")
    t0 = time.perf_counter()
    q_re = stokes_flow_limit(spec.Rc, spec.mu, spec.rho)
    if spec.Q > q_re:
        raise ValueError(
            f"Q = {spec.Q_ml_min:.6g} mL/min is infeasible: above {q_re / ML_PER_MIN:.4g} "
            f"mL/min the channel's Reynolds number 2 rho Umax Rc / mu exceeds the Stokes "
            f"limit {STOKES_RE_LIMIT:g} (skfsi.limits.STOKES_RE_LIMIT) whatever the shell"
        )
    options = options or CouplingOptions()
    with Progress(None, "design", enabled=progress, keep=False) as bar:
        return _design(spec, options, bar, t0)


def _uses_delta(spec: DesignSpec) -> bool:
    """Whether the free geometry takes ``delta`` (else the fixed R, theta decide it)."""
    return not (
        (spec.R is not None and spec.theta is not None)
        or spec.free == "R"
        or (spec.free == "theta" and spec.R is not None)
    )


def _delta_candidates(spec: DesignSpec) -> list[float | None]:
    """The confinements the designer tries in turn: the given delta (or None where the
    fixed R, theta decide it), else ``xi + k DESIGN_OVERLAP``, k = 1, 2, ... within
    :data:`~skfsi.limits.DESIGN_DELTA_RANGE`."""
    if spec.delta is not None or not _uses_delta(spec):
        return [spec.delta]
    hi = DESIGN_DELTA_RANGE[1]
    out = [spec.xi + k * DESIGN_OVERLAP for k in range(1, 100)]
    return [d for d in out if d <= hi] or [hi]


def _design(spec: DesignSpec, options, bar: Progress, t0: float) -> Design:
    """:func:`design_valve`'s steps, saying each on the progress line ``bar``: the design
    at each candidate delta (:func:`_design_at`) until its valve seals in the loop."""
    from dataclasses import replace

    tried = []
    for delta in _delta_candidates(spec):
        sp = spec if delta is None or delta == spec.delta else replace(spec, delta=delta)
        values, th = _design_at(sp, options, bar)
        if values["seals"] is not False:  # sealed, or not checked (no loop): a design
            return _finish(sp, values, th, t0, tried)
        tried.append((values["delta"], values["loop_notes"]))
    deltas = ", ".join(f"{d:.4g}" for d, _ in tried)
    why = " ".join(" ".join(n for n in tried[-1][1] if "sealed" in n).split()) or "no seal"
    if spec.delta is not None or not _uses_delta(spec):
        what = (
            "choose a delta that overlaps the lip more (--delta), or leave it to the designer"
            if _uses_delta(spec)
            else "free R or theta so that the designer can widen the rim's overlap with the lip"
        )
    else:
        what = "a seat with friction or a thicker lip wall (--lip-mm), or a smaller xi"
    raise ValueError(
        f"Q = {spec.Q_ml_min:.6g} mL/min: the designed valve does not seal in its loop at "
        f"delta = {deltas} (xi = {spec.xi:.4g}): {why}; {what}"
    )


def _resolved(spec: DesignSpec, free: _Free, p1: float) -> DesignSpec:
    """``spec`` with its level (3, or ``within``'s: the cheapest of 2, 3 for the valve)
    and ``in_valve`` decided (``within`` then spent: None)."""
    from dataclasses import replace

    level = spec.level
    if level is None and spec.within is not None:
        from .coupling import cheapest_level

        level, _ = cheapest_level(_scene(spec, *free.shape(p1)), spec.within)
        # level 0 confirms nothing; levels 0 and 1 have no inner tube
        level = max(1 if spec.in_valve is False else 2, level)
    level = 3 if level is None else level
    in_valve = level >= 2 if spec.in_valve is None else spec.in_valve
    return replace(spec, level=level, in_valve=in_valve, within=None)


def _design_at(spec: DesignSpec, options, bar: Progress) -> tuple[dict, object]:
    """One design at ``spec``'s delta: the level-1 search, the confirming correction, the
    other levels, the sensitivities, the valve's loop, the margins. ``(values, th)``."""
    from . import theory

    bar.note(f"level-1 search ({GRID_POINTS} shells)")
    free, p1, slope = _level1_solve(spec)
    name = free.name
    if not (math.isfinite(slope) and abs(slope) > 1e-3):
        raise ConvergenceError(
            "design", f"Q_cr hardly depends on {name} at {_describe(spec, name, p1)}", slope
        )
    within = spec.within
    spec = _resolved(spec, free, p1)
    where = " in the valve" if spec.in_valve else ""
    bar.note(f"confirming at level {spec.level}{where}")
    p, th, history = _confirm(spec, free, p1, slope, options, bar)
    R, h, theta = free.shape(p)
    shell = (R, h, theta)
    scene = _scene(spec, *shell)
    bar.note("the design at the other levels, in the open channel and the valve")
    q0, th1, th_open, th_valve, q3, th_h = _other_levels(spec, shell, th, options)
    bar.note("sensitivities (level 1)")
    sens, h_plus, h_minus = _sensitivities(spec, shell, th, th1)
    head = th if th_valve is None else th_valve
    bar.note(f"the valve's loop (level {spec.level})")
    loop = _loop(spec, shell, options)
    values = {
        "Q_target_ml_min": spec.Q_ml_min,
        "Rc_mm": spec.Rc / MM,
        "E_MPa": spec.E / MPA,
        "nu": spec.nu,
        "mu": spec.mu,
        "rho": spec.rho,
        "xi": spec.xi,
        "free": name,
        "R_mm": R / MM,
        "h_mm": h / MM,
        "theta_deg": math.degrees(theta),
        "R": R,
        "h": h,
        "theta": theta,
        "delta": scene.delta,
        "rim_overlap": scene.delta - spec.xi,
        "R_over_h": R / h,
        "level": spec.level,
        "within": within,
        "in_valve": spec.in_valve,
        "contact": spec.contact,
        "lip_mm": spec.lip / MM,
        "Q_cr_ml_min": head.Q_cr_ml_min,
        "Q_cr": head.Q_cr,
        "Q_cr_rel_error": head.Q_cr / spec.Q - 1.0,
        "cauchy_cr": head.cauchy_cr,
        "w_cr_over_R": head.w_cr_over_R,
        "Q_cr_level0_ml_min": q0,
        "Q_cr_level1_ml_min": th1.Q_cr_ml_min,
        "Q_cr_level3_ml_min": q3,
        "Q_cr_valve_ml_min": None if th_valve is None else th_valve.Q_cr_ml_min,
        "open_channel_Q_cr_ml_min": th_open.Q_cr_ml_min,
        "valve_rim_reaches_lip": None if th_valve is None else th_valve.rim_reaches_lip,
        "level1_solution": {name: p1},
        "confirm_history": history,
        **_margins(spec, scene, head),
        "sensitivity": sens,
        "sensitivity_level": 1,
        "Q_cr_h_plus_3pct_ml_min": h_plus * head.Q_cr / th.Q_cr,
        "Q_cr_h_minus_3pct_ml_min": h_minus * head.Q_cr / th.Q_cr,
        "S_bar_theory": theory.valve_S_bar(spec.xi),
        **_reset(spec, scene, head, loop),
        "harmonic_level": th_h.level,
        "axisymmetric_holds": th_h.axisymmetric_holds,
        "asymmetric_n": th_h.asymmetric_n,
        "asymmetric_Q_cr_ml_min": th_h.asymmetric_Q_cr_ml_min,
    }
    values["_spec"] = spec
    values["_said"] = [*th.warnings] + (
        [f"in the valve: {m}" for m in th_valve.warnings]
        if th_valve is not None and th_valve is not th
        else []
    )
    return values, th


def _finish(spec: DesignSpec, values: dict, th, t0: float, tried: list) -> Design:
    """The :class:`Design` of ``values``, its warnings said (``tried``: the candidate
    deltas whose valve did not seal, said too)."""
    spec = values.pop("_spec")
    said = values.pop("_said")
    values["seconds"] = time.perf_counter() - t0
    values["bistable"] = values.pop("_bistable")
    for d, notes in tried:
        said.append(
            f"at delta = {d:.4g} the designed valve did not seal in its loop ("
            + " ".join(" ".join(notes).split())
            + f"); the rim's overlap widened to delta = {values['delta']:.4g}"
        )
    said += _design_warnings(spec, values)
    for m in said:
        warnings.warn(m, SkfsiWarning, stacklevel=5)  # design_valve's caller
    return Design(spec=spec, threshold=th, warnings=tuple(dict.fromkeys(said)), **values)


def _confirm(spec: DesignSpec, free: _Free, p1: float, slope: float, options, bar=None):
    """The confirming level's correction of level 1's ``p1``: secant steps in ``(ln p,
    ln Q_cr)`` (:func:`skfsi.numerics.secant`) whose first slope is level 1's, until
    ``Q_cr`` is within ``spec.rtol`` of the target (at most ``DESIGN_EVALUATIONS_MAX``
    evaluations), each step clipped to the admissible range. Returns ``(p, threshold,
    history)``; ``ValueError`` if the end of the admissible range still misses the target,
    :class:`ConvergenceError` if the best evaluation misses it by more than
    ``DESIGN_ACCEPT``."""
    name, shape, lo, hi = free.name, free.shape, free.lo, free.hi
    history: list[dict] = []
    target = math.log(spec.Q)

    def run(p: float):
        R, h, theta = shape(p)
        bad = _violations(spec, R, h, theta)
        if bad:
            raise ValueError(
                f"Q = {spec.Q_ml_min:.6g} mL/min is infeasible at level {spec.level}: the "
                f"shell that would hold it ({_describe(spec, name, p)}) breaks "
                f"{'; '.join(bad)}"
            )
        if bar is not None:
            bar.note(f"confirming at level {spec.level}: evaluation {len(history) + 1}")
        modes = HARMONIC_MODES if spec.level == 3 else None
        th = _q_level(spec, R, h, theta, spec.level, options, modes, spec.in_valve)
        history.append({name: p, "Q_cr_ml_min": th.Q_cr_ml_min})
        return th

    if spec.level == 1:
        th = _q_level(spec, *shape(p1), 1, modes=HARMONIC_MODES)
        history.append({name: p1, "Q_cr_ml_min": th.Q_cr_ml_min})
        return p1, th, history
    # the admissible range, just inside its ends (an end is a strict bound)
    x_lo, x_hi = math.log(lo) + 1e-6, math.log(hi) - 1e-6
    best: dict = {}

    def evaluate(x: float, near: Sample | None):
        p = math.exp(x)
        th = run(p)
        g = math.log(th.Q_cr) - target
        if not best or abs(g) < best["g"]:
            best.update(g=abs(g), p=p, th=th)
        at_end = x <= x_lo or x >= x_hi
        if near is not None and at_end and abs(g) > spec.rtol and g * near.f > 0.0:
            # the end of the admissible range still misses the target on the same side
            side = "stiffest" if g < 0.0 else "most compliant"
            raise ValueError(
                f"Q = {spec.Q_ml_min:.6g} mL/min is infeasible at level {spec.level}: the "
                f"{side} admissible shell ({_describe(spec, name, p)}, limited by "
                f"{_binding(spec, shape, p, lo, hi)}) snaps at {th.Q_cr_ml_min:.4g} "
                f"mL/min{_stiffer(spec) if g < 0.0 else ''}"
            )
        return g, th

    x1 = math.log(p1)
    g1, _ = evaluate(x1, None)
    if abs(g1) > spec.rtol:
        x2 = min(max(x1 - g1 / slope, x_lo), x_hi)  # level 1's slope: the first step
        a = Sample(x1, g1)
        b = Sample(x2, *evaluate(x2, a))
        if abs(b.f) > spec.rtol and x2 != x1:
            try:
                secant(
                    evaluate,
                    a,
                    b,
                    Tolerance(ftol=spec.rtol, max_iter=DESIGN_EVALUATIONS_MAX - 2),
                    lo=x_lo,
                    hi=x_hi,
                    where=f"the level-{spec.level} correction",
                )
            except ConvergenceError:
                pass  # the best evaluation is judged below
    p, th = best["p"], best["th"]
    if abs(th.Q_cr / spec.Q - 1.0) > DESIGN_ACCEPT:
        raise ConvergenceError(
            "design",
            f"the level-{spec.level} correction reached Q_cr = {th.Q_cr_ml_min:.4g} "
            f"mL/min at best ({_describe(spec, name, p)}), more than "
            f"{DESIGN_ACCEPT:.0%} from the target {spec.Q_ml_min:.4g} mL/min",
            th.Q_cr_ml_min,
        )
    return p, th, history


def _other_levels(spec: DesignSpec, shell: tuple[float, float, float], th, options):
    """The design at the other levels: its level-0 Q_cr (mL/min) and level-1 threshold
    (the open channel: they have no tube), its threshold at the confirming level in the
    open channel and in the valve (None at level 1), its level-3 Q_cr in the valve
    (mL/min; None for a level-1 design) and the threshold whose path the harmonic check
    followed (level 3 in the valve, or the level-1 design's own)."""
    q0 = _q_level(spec, *shell, 0).Q_cr_ml_min
    th1 = _q_level(spec, *shell, 1)
    if spec.level == 1:
        return q0, th1, th, None, None, th
    if spec.in_valve:
        th_valve = th
        th_open = _q_level(spec, *shell, spec.level, options)
    else:
        th_open = th
        th_valve = _q_level(spec, *shell, spec.level, options, valve=True)
    if spec.level == 3:
        th_h = th_valve if th_valve.modes_scanned else th
        if not th_valve.modes_scanned:
            th_h = _q_level(spec, *shell, 3, options, HARMONIC_MODES, True)
    else:
        th_h = _q_level(spec, *shell, 3, options, HARMONIC_MODES, True)
    return q0, th1, th_open, th_valve, th_h.Q_cr_ml_min, th_h


def _sensitivities(spec: DesignSpec, shell: tuple[float, float, float], th, th1):
    """``d ln Q_cr / d ln x`` (level-1 central differences for h, R, theta, Rc; exact for
    E, mu, rho) and the confirmed Q_cr (mL/min) with h 3 % thicker and thinner."""
    R, h, theta = shell

    def lnq1(**change) -> float:
        sp = spec
        args = {"R": R, "h": h, "theta": theta}
        if "Rc" in change:
            from dataclasses import replace

            sp = replace(spec, Rc=change.pop("Rc"))
        args.update(change)
        return math.log(_q_level(sp, args["R"], args["h"], args["theta"], 1).Q_cr)

    eps = math.log1p(SENSITIVITY_STEP)
    sens = {}
    for key, value in (("h", h), ("R", R), ("theta", theta), ("Rc", spec.Rc)):
        up = lnq1(**{key: value * (1 + SENSITIVITY_STEP)})
        down = lnq1(**{key: value / (1 + SENSITIVITY_STEP)})
        sens[key] = (up - down) / (2.0 * eps)
    # exact: dp_b and hence the threshold's flow speed are linear in E; Stokes' traction
    # is linear in mu Umax, so Umax_cr ~ 1/mu; rho does not enter at Re = 0
    sens.update(E=1.0, mu=-1.0, rho=0.0)
    ln1 = math.log(th1.Q_cr)
    h_plus = th.Q_cr_ml_min * math.exp(lnq1(h=h * (1 + H_ERROR)) - ln1)
    h_minus = th.Q_cr_ml_min * math.exp(lnq1(h=h * (1 - H_ERROR)) - ln1)
    return sens, h_plus, h_minus


def _loop(spec: DesignSpec, shell: tuple[float, float, float], options):
    """The valve's loop of the design (:func:`~skfsi.coupling.valve.predict_loop` on its
    valve scene at the confirming level, the seat ``spec.contact``, ``spec.lip``), or
    None (level 1, or ``reset_level`` 1)."""
    if spec.level < 2 or spec.reset_level == 1:
        return None
    from .coupling.valve import predict_loop

    valve = _valve_scene(spec, *shell)
    return _quiet(predict_loop, valve, spec.level, options, contact=spec.contact, lip=spec.lip)[0]


def _reset(spec: DesignSpec, scene: Scene, head, loop) -> dict:
    """The seal, the lift-off, S and the reset of the designed valve: from its loop
    (``loop``: a :class:`~skfsi.coupling.valve.LoopResult`), or without it the shell's
    own reset (level 1, :func:`shell_reset`) and no seal keys."""
    from . import theory
    from .shell import CapModel

    model = CapModel.from_shell(scene.shell)
    rs = shell_reset(model)
    reset_q1 = (
        -abs(scene.scales.Q_ml_min(rs.lam_min * theory.level1_umax_per_lam(scene)))
        if rs.stays_inverted
        else None
    )
    out = {
        "_bistable": rs.stays_inverted,
        "reset_stability": rs.stable_before,
        "reset_Q_level1_ml_min": reset_q1,
        "w_inverted_zero_over_R": rs.w_inverted_zero,
    }
    if loop is None:
        why = "level 1: no valve" if spec.level == 1 else "reset_level = 1 asked for"
        return {
            **out,
            "seals": None,
            "seal_force_N": None,
            "seal_mode": None,
            "lift_Q_ml_min": None,
            "seal_margin": None,
            "S_bar": None,
            "S_Pa_per_m": None,
            "stays_inverted": rs.stays_inverted,
            "reset_Q_ml_min": reset_q1,
            "reset_level": 1,
            "reset_w_over_R": rs.w_min,
            "loop_snap_Q_ml_min": None,
            "loop_flow_solves": 0,
            "loop_notes": [],
            "reset_note": f"the shell's own reset under uniform pressure ({why}; the loop not run)",
            "hysteresis_ml_min": head.Q_cr_ml_min - reset_q1 if reset_q1 is not None else None,
        }
    seals = bool(loop.seal_force_snap_N is not None and loop.seal_force_snap_N > 0.0)
    lift = loop.lift_Q_ml_min if seals else None
    reset = loop.reset_Q_ml_min
    # unknown where the loop did not find the reset (its note says why)
    inverted = None if reset is None else bool(reset < 0.0)
    return {
        **out,
        "seals": seals,
        "seal_force_N": loop.seal_force_snap_N if seals else None,
        "seal_mode": loop.seal_mode if seals else None,
        "lift_Q_ml_min": lift,
        "seal_margin": None if lift is None else 1.0 - lift / head.Q_cr_ml_min,
        "S_bar": loop.S_bar if seals else None,
        "S_Pa_per_m": loop.S_Pa_per_m if seals else None,
        "stays_inverted": inverted,
        "reset_Q_ml_min": reset,
        "reset_level": loop.level,
        "reset_w_over_R": loop.w_reset_over_R,
        "loop_snap_Q_ml_min": loop.snap_Q_ml_min,
        "loop_flow_solves": loop.flow_solves,
        "loop_notes": list(loop.notes),
        "reset_note": f"the valve's loop at level {loop.level} (skfsi loop, contact "
        f"{loop.contact}, lip wall {loop.lip_mm:g} mm): the minimum of the flow rate along "
        "the inverted branch in the valve",
        "hysteresis_ml_min": None if reset is None else head.Q_cr_ml_min - reset,
    }


def _margins(spec: DesignSpec, scene: Scene, th) -> dict:
    """The design's distances from its constraints: thin, Stokes at Q_cr, bistable, within
    the flow models' confinement (each ``> 0``: met)."""
    sh = scene.shell
    hr = sh.h_over_R
    thr = bistability_threshold(spec.nu)
    Re = reynolds(spec.rho, th.Umax_cr, spec.Rc, spec.mu)
    delta = scene.delta
    return {
        "h_over_R": hr,
        "h_over_R_max": THIN_SHELL_LIMIT,
        "thin_margin": 1.0 - hr / THIN_SHELL_LIMIT,
        "Re": Re,
        "Re_max": STOKES_RE_LIMIT,
        "Re_margin": 1.0 - Re / STOKES_RE_LIMIT,
        "bistability": sh.bistability,
        "bistability_min": thr,
        "bistability_margin": sh.bistability / thr - 1.0,
        "delta_max": DESIGN_DELTA_RANGE[1],
        "delta_margin": 1.0 - delta / DESIGN_DELTA_RANGE[1],
    }


def _design_warnings(spec: DesignSpec, values: dict) -> list[str]:
    """What the design's numbers warn about: not bistable in the shell model's check,
    level 3 or the valve's threshold off the target, a non-axisymmetric mode first, a
    bistability margin an error in h may take, a loop not run."""
    said = []
    q3 = values["Q_cr_level3_ml_min"]
    if not values["bistable"]:
        said.append("the designed shell is not bistable in the shell model's own check")
    if q3 is not None and spec.level < 3 and abs(q3 / spec.Q_ml_min - 1.0) > DESIGN_ACCEPT:
        said.append(
            f"level 3 (the viscous shear included: the hierarchy's prediction) closes this "
            f"valve at {q3:.4g} mL/min, {100.0 * (q3 / spec.Q_ml_min - 1.0):+.0f} % off the "
            "target; --level 3 (the default) designs on it"
        )
    q_valve = values["Q_cr_valve_ml_min"]
    if (
        not spec.in_valve
        and q_valve is not None
        and abs(q_valve / spec.Q_ml_min - 1.0) > DESIGN_ACCEPT
    ):
        said.append(
            f"in the valve (the inner tube xi = {spec.xi:.4g}, its lip at the mirror image of "
            f"the undeformed cap's circle of radius Ri, L = {VALVE_L:g} Rc) this shell closes "
            f"at {q_valve:.4g} mL/min (level {spec.level}), "
            f"{100.0 * (q_valve / spec.Q_ml_min - 1.0):+.0f} % off the open channel's target: "
            "the flow into the inner tube through the window between rim and lip loads the "
            "cap (validation/valve_threshold.py); --in-valve (the default) designs on it"
        )
    if values["axisymmetric_holds"] is False:
        q_b = values["asymmetric_Q_cr_ml_min"]
        q_l = q3 if values["harmonic_level"] == 3 else values["Q_cr_level1_ml_min"]
        said.append(
            f"a non-axisymmetric mode comes first: at level {values['harmonic_level']} the wave "
            f"number n = {values['asymmetric_n']} becomes unstable at {q_b:.4g} mL/min, "
            f"{q_b / q_l:.0%} of that level's threshold {q_l:.4g} mL/min (the traction held, "
            "the flow's response to the mode not modelled): the shell may tilt or wrinkle "
            "before it snaps, and the axisymmetric threshold is no longer a prediction past "
            "that flow rate (skfsi shell --modes gives the mode's post-buckling coefficient "
            "under uniform pressure)"
        )
    elif values["axisymmetric_holds"] is None:
        said.append(
            f"the harmonic check along the level-{values['harmonic_level']} path did not run"
        )
    if values["bistable"] and values["bistability_margin"] < BISTABILITY_MARGIN_MIN:
        said.append(
            f"bistability margin {values['bistability_margin']:.2%}: a {H_ERROR:.0%} error in "
            f"h (theta/sqrt(h/R) moves by {BISTABILITY_MARGIN_MIN:.1%}) may leave the shell "
            "unable to stay snapped"
        )
    if values["seals"] is None:
        said.append(
            "the valve's loop was not run ("
            + ("level 1 has no valve" if spec.level == 1 else "reset_level = 1")
            + "): whether the snapped cap seals is not known (skfsi loop on the design checks it)"
        )
    elif values["stays_inverted"] is False:
        said.append(
            "in the valve's loop the inverted cap does not stay inverted at zero flow: the "
            "valve reopens by itself"
        )
    elif values["stays_inverted"] is None:
        said.append(
            "the valve's loop did not find the reset, so whether the snapped cap stays "
            "inverted at zero flow is not known: "
            + " ".join(n for n in values["loop_notes"] if "reset" in n)
        )
    return said

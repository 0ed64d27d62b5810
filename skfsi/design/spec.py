"""The inputs of the inverse problem: :class:`DesignSpec`, on the scene's schema.

The scene inputs of a design (the target flow rate, the channel, the material, the
fluid, the valve's inner tube, the shell's lengths and confinement) are fields of the
scene's schema (:mod:`skfsi.schema`): their symbols, units, lab units and allowed ranges
are declared there once, and :func:`check_input` checks them by it, in SI or in the
user's lab units. The designer narrows two of them (:data:`NARROWER`: the opening
angles and confinements its levels are validated for); the rest of the spec is the
designer's own settings (the confirming level, the seat, the tolerance).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from .. import schema
from ..checks import in_range
from ..limits import (
    DESIGN_ACCEPT,
    DESIGN_DELTA_RANGE,
    DESIGN_RTOL,
    DESIGN_THETA_RANGE_DEG,
    DESIGN_XI,
    STOKES_RE_LIMIT,
)
from ..scales import ML_PER_MIN, MM, poiseuille_Q

__all__ = [
    "DesignSpec",
    "SCENE_INPUTS",
    "NARROWER",
    "check_input",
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

#: The scene inputs of a design, by their schema names (:func:`skfsi.schema.field`):
#: the target ``Q``, the channel ``Rc``, the material ``E``, ``nu``, the fluid ``mu``,
#: ``rho``, the valve's ``xi``, and the shell's ``R``, ``h``, ``theta`` and confinement
#: ``delta`` (None: free or the designer's).
SCENE_INPUTS = ("Q", "Rc", "E", "nu", "mu", "rho", "xi", "R", "h", "theta", "delta")
#: The shell inputs a design may leave free.
SHELL_INPUTS = ("R", "h", "theta", "delta")

_THETA_WHY = "the opening angles the levels are validated for (skfsi.limits.DESIGN_THETA_RANGE_DEG)"
#: The designer's ranges (SI, closed) where they are narrower than the scene's:
#: ``name: (lo, hi, why)``.
NARROWER: dict[str, tuple[float, float, str]] = {
    "theta": (*(a * schema.DEG for a in DESIGN_THETA_RANGE_DEG), _THETA_WHY),
    "delta": (*DESIGN_DELTA_RANGE, "skfsi.limits.DESIGN_DELTA_RANGE"),
}


def _default(name: str) -> float:
    """The schema's default of ``name`` in SI (the paper's Fig. 1c experiment)."""
    f = schema.field(name)
    return f.to_si(f.default)


def check_input(name: str, value: object, *, lab: bool = False) -> float:
    """``value`` of the scene input ``name`` checked by the schema, then by the designer's
    narrower range (:data:`NARROWER`); in lab units (and so the message) with ``lab``."""
    f = schema.field(name)
    x = schema.check(f, value, lab=lab)
    if name in NARROWER:
        lo, hi, why = NARROWER[name]
        scale = f.factor if lab else 1.0
        unit = schema.lab_unit(f) if lab else (f" {f.unit}" if f.unit else "")
        x = in_range(
            f.symbol, x, lo / scale, hi / scale, lo_open=False, hi_open=False, unit=unit, why=why
        )
    return x


@dataclass(frozen=True)
class DesignSpec:
    """The inputs of the inverse problem (SI).

    Attributes
    ----------
    Q, Rc, E, nu, mu, rho, xi : float
        The scene inputs :data:`SCENE_INPUTS` (:mod:`skfsi.schema`: the target flow rate
        m^3/s, the channel radius m, Young's modulus Pa, the Poisson ratio, the viscosity
        Pa s, the density kg/m^3, for the Reynolds number only, and the valve's inner-tube
        ratio ``Ri / Rc``), checked by the schema.
    R, h, theta : float or None
        Fix the shell's radius (m), thickness (m) or opening angle (rad, in the
        designer's :data:`NARROWER` range); None: free or defaulted
        (:mod:`skfsi.design`).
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
        Relative tolerance of the confirming correction (and of the real path's).
    in_valve : bool or None
        Design on the threshold in the valve (the inner tube in the flow at the
        confirming level, 2 or 3; None: the default at those levels) or, False, on the
        open channel's (the default at level 1, which does not model the tube).
    contact : str
        The shell's contact with the lip in the loop: ``"face"`` (default) or
        ``"mid-surface"`` (:data:`skfsi.coupling.valve.CONTACTS`).
    lip : float
        The lip's wall thickness, m (0: sharp; :func:`~skfsi.coupling.valve.predict_loop`).
    axisymmetric : bool
        False (default): the design's threshold is the snap along the path the shell
        takes (:func:`skfsi.coupling.predict_threshold` with ``axisymmetric=False``: the
        ovalised branch's snap where the cap ovalises first); True: the axisymmetric fold.
    """

    Q: float
    Rc: float
    E: float
    nu: float = _default("nu")
    mu: float = _default("mu")
    rho: float = _default("rho")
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
    axisymmetric: bool = False

    def __post_init__(self) -> None:
        # the scene's own checks run again on each candidate; here each input by its name
        for name in SCENE_INPUTS:
            if getattr(self, name) is not None or name not in SHELL_INPUTS:
                check_input(name, getattr(self, name))
        self._check_shell()
        self._check_settings()
        if self.delta is not None and self.delta < self.xi * (1.0 - 1e-12):
            raise ValueError(
                f"delta = {self.delta:.6g} is below xi = {self.xi:.6g}: the snapped cap's rim "
                "(R sin(theta)) would lie inside the inner tube's radius and could not seal "
                f"it; the allowed range is [xi, {DESIGN_DELTA_RANGE[1]}]"
            )
        if not (math.isfinite(self.lip) and 0.0 <= self.lip < self.xi * self.Rc):
            raise ValueError(
                f"lip = {self.lip / MM:g} mm is outside the allowed range [0, Ri = "
                f"{self.xi * self.Rc / MM:.6g}) mm"
            )

    def _check_shell(self) -> None:
        """At least one of R, h, theta free; delta only where it is not decided."""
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
                f"delta = {self.delta:.6g} cannot be set here: with {', '.join(fixed)} "
                f"fixed, the solved {self.free} decides delta = R sin(theta) / Rc"
            )

    def _check_settings(self) -> None:
        """The designer's own settings: level or within, the reset, rtol, the seat."""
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
        if self.contact not in ("face", "mid-surface"):
            raise ValueError(f"contact = {self.contact!r} is not one of ('face', 'mid-surface')")
        if not isinstance(self.axisymmetric, bool):
            raise ValueError(f"axisymmetric = {self.axisymmetric!r} is not True or False")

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
        lab = {"Q": Q_ml_min, "Rc": Rc_mm, "E": E_MPa, "R": R_mm, "h": h_mm, "theta": theta_deg}
        si = {
            k: None if v is None else schema.field(k).to_si(check_input(k, v, lab=True))
            for k, v in lab.items()
        }
        return cls(**si, **kw)

    @classmethod
    def from_columns(cls, values: Mapping[str, float | None], **kw) -> DesignSpec:
        """From the scene columns in lab units (``{"Q-ml-min": 50, "delta": 0.8, ...}``,
        the flags of ``skfsi design``; None or missing: the schema's default, or free for
        the shell's); other keywords as the class. With R and theta fixed, ``delta``
        solves ``Rc`` (as in a scene: both given is an error)."""
        lab = {schema.column(c).name: v for c, v in values.items() if v is not None}
        if "delta" in lab:  # the designer's range, and the rim must cover the inner tube
            xi = check_input("xi", lab.get("xi", DESIGN_XI), lab=True)
            lo, hi = DESIGN_DELTA_RANGE
            lab["delta"] = in_range(
                "delta", lab["delta"], max(lo, xi), hi, lo_open=False, hi_open=False,
                lo_text=f"max({lo:g}, xi = {xi:.6g})",
                why="skfsi.limits.DESIGN_DELTA_RANGE, and the snapped cap (rim radius R "
                "sin(theta) = delta Rc) cannot close an inner tube wider than itself (--xi)",
            )  # fmt: skip
        if "delta" in lab and "R" in lab and "theta" in lab:
            # R and theta fixed: delta = R sin(theta) / Rc gives the channel
            if "Rc" in lab:
                raise ValueError(
                    f"delta = {lab['delta']:.6g} and Rc = {lab['Rc']:.6g} mm are both given "
                    "(delta, Rc-mm) with R and theta fixed: delta solves Rc; give one of them"
                )
            R = check_input("R", lab["R"], lab=True)
            theta = check_input("theta", lab["theta"], lab=True) * schema.DEG
            lab["Rc"] = R * math.sin(theta) / lab.pop("delta")
        for name in ("Q", "Rc", "E", "nu", "mu", "rho"):
            lab.setdefault(name, schema.field(name).default)
        si = {k: schema.field(k).to_si(check_input(k, v, lab=True)) for k, v in lab.items()}
        return cls(**si, **kw)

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

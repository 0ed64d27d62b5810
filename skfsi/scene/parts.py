"""The parts of a scene (SI): the shell, the channel, the fluid, the flow and the valve's
inner tube, each a frozen dataclass checked by the schema's fields
(:mod:`skfsi.schema`) when it is made. Re-exported by :mod:`skfsi.scene`, which
assembles them into a :class:`~skfsi.scene.Scene`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

from .. import schema
from ..checks import SkfsiWarning, in_range
from ..limits import (
    GAP_MIN,
    H_OVER_R_MAX,
    H_OVER_R_MIN,
    L_VALVE_MAX,
    L_VALVE_MIN,
    THIN_SHELL_LIMIT,
    VALVE_GAP_MAX,
    bistability_threshold,
)

__all__ = ["Shell", "Channel", "Fluid", "Flow", "InnerTube"]


def _warn(message: str) -> None:
    warnings.warn(message, SkfsiWarning, stacklevel=3)


def _check(obj, part: str) -> None:
    """The schema's checks of the fields of ``part`` held by the dataclass ``obj`` (SI)."""
    for f in schema.FIELDS:
        if f.part != part:
            continue
        value = getattr(obj, f.name)
        if value is None and f.optional:
            continue
        bound = next((b for b in (f.lo, f.hi) if isinstance(b, str)), None)
        schema.check(f, value, others=None if bound is None else {bound: getattr(obj, bound)})


def _from_lab(lab: dict[str, float]) -> dict[str, float]:
    """SI values of the fields ``{name: lab value}``, each checked in its lab unit."""
    out = {}
    for name, value in lab.items():
        f = schema.field(name)
        bound = next((b for b in (f.lo, f.hi) if isinstance(b, str)), None)
        x = schema.check(f, value, lab=True, others=None if bound is None else {bound: lab[bound]})
        out[name] = f.to_si(x)
    return out


_GAP_WHY = (
    "the lip must lie downstream of the cap's face at r = Ri (by at least "
    f"GAP_MIN = {GAP_MIN} Rc: the flow mesher's narrowest gap), and at most "
    f"VALVE_GAP_MAX = {VALVE_GAP_MAX:g} Rc from the rim"
)
_L_WHY = (
    f"L_VALVE_MIN = {L_VALVE_MIN:g} Rc is the shortest inner tube validated, "
    f"L_VALVE_MAX = {L_VALVE_MAX:g} Rc the longest that changes S_bar (skfsi.limits)"
)


@dataclass(frozen=True)
class Shell:
    """A spherical cap held at its pole, concave side facing the flow.

    Parameters
    ----------
    R : float
        Radius of curvature of the mid-surface, m.
    h : float
        Thickness, m (0 < h < R).
    theta : float
        Opening half-angle (colatitude of the free rim), rad, in (0, pi).
    E : float
        Young's modulus, Pa.
    nu : float
        Poisson ratio, in (-1, 0.5]. The paper's elastomers have nu ~ 0.5.
    s_c : float
        Colatitude of the region clamped by the holding rod, rad, in [0, theta).
    """

    R: float
    h: float
    theta: float
    E: float
    nu: float = 0.5
    s_c: float = 0.0

    def __post_init__(self) -> None:
        _check(self, "shell")
        R, h = self.R, self.h
        in_range(
            "h/R",
            h / R,
            H_OVER_R_MIN,
            H_OVER_R_MAX,
            lo_open=False,
            hi_open=False,
            why="thinner is a membrane, thicker is not a thin shell",
        )
        bbar = self.bending_stiffness
        if not (math.isfinite(bbar) and bbar > 0.0):
            raise ValueError(
                f"E = {self.E:.6g} Pa with h = {h:.6g} m gives a bending stiffness "
                f"2 E h^3 / sqrt(3 (1 - nu^2)) = {bbar:.6g} N m outside double "
                "precision"
            )
        if h / R > THIN_SHELL_LIMIT:
            _warn(f"h/R = {h / R:.4g} > {THIN_SHELL_LIMIT}: thin-shell theory is strained")
        threshold = bistability_threshold(self.nu)
        if self.bistability < threshold:
            _warn(
                f"theta/sqrt(h/R) = {self.bistability:.4g} < {threshold:.3g}: "
                "the shell is not bistable and will not stay snapped"
            )

    @classmethod
    def from_lab(
        cls,
        R_mm: float,
        h_mm: float,
        theta_deg: float,
        E_MPa: float,
        nu: float = 0.5,
        sc_deg: float = 0.0,
    ) -> Shell:
        """Build a shell from lab units: mm, deg, MPa."""
        lab = dict(R=R_mm, h=h_mm, theta=theta_deg, E=E_MPa, nu=nu, s_c=sc_deg)
        return cls(**_from_lab(lab))

    @property
    def h_over_R(self) -> float:
        """Slenderness h/R."""
        return self.h / self.R

    @property
    def bending_stiffness(self) -> float:
        """Rescaled bending stiffness Bbar = 2 E h^3 / sqrt(3 (1 - nu^2)), N m."""
        return 2.0 * self.E * self.h**3 / math.sqrt(3.0 * (1.0 - self.nu**2))

    @property
    def dp_b(self) -> float:
        """Zoelly's buckling pressure ``2 E (h/R)^2 / sqrt(3 (1 - nu^2)) = Bbar / (h R^2)``, Pa."""
        return self.bending_stiffness / (self.h * self.R**2)

    @property
    def R_p(self) -> float:
        """Axially projected (rim) radius R sin(theta), m."""
        return self.R * math.sin(self.theta)

    @property
    def bistability(self) -> float:
        """Bistability measure theta / sqrt(h/R)."""
        return self.theta / math.sqrt(self.h_over_R)


@dataclass(frozen=True)
class Channel:
    """A circular tube of radius ``Rc`` (m)."""

    Rc: float

    def __post_init__(self) -> None:
        _check(self, "channel")

    @classmethod
    def from_lab(cls, Rc_mm: float) -> Channel:
        return cls(**_from_lab({"Rc": Rc_mm}))

    @property
    def area(self) -> float:
        """Cross-section pi Rc^2, m^2."""
        return math.pi * self.Rc**2


@dataclass(frozen=True)
class Fluid:
    """A Newtonian fluid. Defaults: the paper's silicone oil (1000 cSt)."""

    mu: float = 1.0
    rho: float = 970.0

    def __post_init__(self) -> None:
        _check(self, "fluid")


@dataclass(frozen=True)
class Flow:
    """Hagen-Poiseuille inflow of centreline speed ``Umax`` (m/s).

    The mean speed is Umax/2, so the flow rate in a tube of radius Rc is
    Q = pi Rc^2 Umax / 2.
    """

    Umax: float

    def __post_init__(self) -> None:
        _check(self, "flow")

    @classmethod
    def from_Q(cls, Q: float, channel: Channel) -> Flow:
        """From the flow rate ``Q`` in m^3/s: Umax = 2 Q / (pi Rc^2)."""
        q = schema.field("Q")
        return cls(Umax=q.solve(schema.check(q, Q), {"Rc": channel.Rc}))

    @classmethod
    def from_lab(cls, Q_ml_min: float, channel: Channel) -> Flow:
        """From the flow rate in mL/min."""
        q = schema.field("Q")
        return cls.from_Q(q.to_si(schema.check(q, Q_ml_min, lab=True)), channel)

    def Q(self, channel: Channel) -> float:
        """Flow rate in m^3/s through ``channel``."""
        return 0.5 * self.Umax * channel.area


@dataclass(frozen=True)
class InnerTube:
    """A coaxial, zero-thickness inner tube: the seat of the paper's snapping valve (Fig. 5).

    The shell sits upstream of the tube's lip; when it snaps, the inverted cap closes the
    tube and the flow has to pass through the annulus. The tube runs from its lip to the
    outlet, where inner tube and annulus discharge at the same pressure.

    Parameters
    ----------
    Ri : float
        Radius, m (``xi = Ri / Rc`` in (0, 1), and ``Ri <= R sin(theta)``: the cap must
        cover the tube's mouth).
    length : float
        ``L``, from the lip to the outlet, m.
    gap : float or None
        Axial distance from the undeformed shell's rim to the lip, m. None (the default):
        the lip lies where the mirror image of the undeformed cap through the pole's plane
        has the radius ``Ri`` (for ``Ri = R sin(theta)`` the mirror image of the rim, the
        paper's SI), so that the inverted cap just closes the tube.
    """

    Ri: float
    length: float
    gap: float | None = None

    def __post_init__(self) -> None:
        _check(self, "inner_tube")

    @classmethod
    def from_xi(
        cls, xi: float, channel: Channel, length: float, gap: float | None = None
    ) -> InnerTube:
        """From the radius ratio ``xi = Ri / Rc`` in (0, 1)."""
        d = schema.field("xi")
        return cls(Ri=d.solve(schema.check(d, xi), {"Rc": channel.Rc}), length=length, gap=gap)

    def seat_colatitude(self, shell: Shell) -> float:
        """Colatitude (rad) of the cap's circle of radius ``Ri``: where the lip seats it.

        The rim (``theta``) when ``Ri`` is the rim's radius, else ``asin(Ri / R)``.
        """
        if self.Ri >= shell.R_p * (1.0 - 1e-12):
            return shell.theta
        return math.asin(self.Ri / shell.R)

    def default_gap(self, shell: Shell) -> float:
        """The gap, m, at which the mirrored undeformed cap just closes the tube."""
        s_i = self.seat_colatitude(shell)
        return shell.R * (1.0 - math.cos(shell.theta)) + shell.R * (1.0 - math.cos(s_i))

    def gap_range(self, shell: Shell, Rc: float) -> tuple[float, float]:
        """Allowed gap ``(lo, hi]``, m: the lip downstream of the cap's face at ``r = Ri``
        by at least ``GAP_MIN Rc``, and at most ``VALVE_GAP_MAX Rc`` from the rim."""
        s_i = self.seat_colatitude(shell)
        face = shell.R * (math.cos(s_i) - math.cos(shell.theta))
        return face + GAP_MIN * Rc, VALVE_GAP_MAX * Rc

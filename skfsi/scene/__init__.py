"""Physical inputs of a scene: shell, channel, fluid, flow and optional inner tube.

All quantities are SI (m, Pa, Pa s, kg/m^3, m/s, rad). Lab-unit constructors
(mm, MPa, mL/min, deg) are provided because that is how experiments are reported.
Every dataclass validates itself on construction: bad input raises ``ValueError``
naming the parameter, its value and the allowed range. Inputs that are legal but
outside the range where the models are trustworthy raise an ``SkfsiWarning``.

The fields, their units, lab units and ranges are one table, :mod:`skfsi.schema`: the
checks here, the command line's scene flags, a sweep's grid columns and the JSON keys of
:meth:`Scene.to_si` all come from it. :meth:`Scene.from_lab` builds a scene from lab
inputs (``Scene.from_lab(theta_deg=45, delta=0.6)``, the same as ``skfsi snap
--theta-deg 45 --delta 0.6``), :meth:`Scene.from_si` / :meth:`Scene.to_si` from and to
its SI fields. The parts (:class:`Shell`, :class:`Channel`, :class:`Fluid`, :class:`Flow`,
:class:`InnerTube`) are :mod:`skfsi.scene.parts`'s, re-exported here.

Symbols follow Ledda et al., "Fluid-induced snap-through instability of spherical
shells" (the paper): ``R``, ``h``, ``theta``, ``E``, ``nu``, ``Rc``, ``mu``,
``Umax``, ``delta = R sin(theta) / Rc``, ``xi = Ri / Rc``, Cauchy number
``cauchy = mu Umax R^2 / Bbar`` with ``Bbar = 2 E h^3 / sqrt(3 (1 - nu^2))``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from .. import schema
from ..checks import CLOSED_RTOL, _fmt_apart, in_range
from ..limits import (
    BISTABILITY_THRESHOLD,
    H_OVER_R_MIN,
    L_VALVE_MAX,
    L_VALVE_MIN,
    STOKES_RE_LIMIT,
    THIN_SHELL_LIMIT,
    VALVE_L,
    VALVE_XI,
    XI_DELTA_RTOL,
    XI_VALVE_MAX,
    XI_VALVE_MIN,
    bistability_threshold,
)
from ..scales import MM, Scales
from ..scales import reynolds as _reynolds
from .parts import (
    _GAP_WHY,
    _L_WHY,
    Channel,
    Flow,
    Fluid,
    InnerTube,
    Shell,
    _warn,
)

__all__ = [
    "Shell",
    "Channel",
    "Fluid",
    "Flow",
    "InnerTube",
    "Scene",
    "fig1c_scene",
    "resolve_lab",
    "THIN_SHELL_LIMIT",
    "H_OVER_R_MIN",
    "STOKES_RE_LIMIT",
    "BISTABILITY_THRESHOLD",
    "bistability_threshold",
]


@dataclass(frozen=True)
class Scene:
    """A shell in a channel, in a fluid, under a flow; optionally a coaxial valve."""

    shell: Shell
    channel: Channel
    fluid: Fluid
    flow: Flow
    inner_tube: InnerTube | None = None

    def __post_init__(self) -> None:
        for name, cls in (("shell", Shell), ("channel", Channel), ("fluid", Fluid), ("flow", Flow)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(
                    f"{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}"
                )
        in_range(
            "delta",
            self.delta,
            0.0,
            1.0,
            why="the shell's rim radius R sin(theta) must be smaller than Rc",
        )
        if self.inner_tube is not None:
            if not isinstance(self.inner_tube, InnerTube):
                raise ValueError("inner_tube must be an InnerTube or None")
            in_range(
                "xi",
                self.xi,
                XI_VALVE_MIN,
                min(XI_VALVE_MAX, self.delta),
                lo_open=False,
                hi_open=False,
                hi_text=f"min({XI_VALVE_MAX:g}, delta = {_fmt_apart(self.delta, self.xi)})",
                why="the valve models' range (skfsi.limits.XI_VALVE_MIN/MAX), and the snapped "
                "cap (rim radius R sin(theta)) cannot close an inner tube wider than itself",
            )
            Rc = self.channel.Rc
            in_range(
                "length",
                self.inner_tube.length,
                L_VALVE_MIN * Rc,
                L_VALVE_MAX * Rc,
                lo_open=False,
                hi_open=False,
                unit=" m",
                why=_L_WHY,
            )
            lo, hi = self.inner_tube.gap_range(self.shell, Rc)
            in_range("gap", self.gap, lo, hi, hi_open=False, unit=" m", why=_GAP_WHY)
        try:
            groups = (("cauchy", self.cauchy), ("Re", self.reynolds))
        except (ZeroDivisionError, OverflowError):
            groups = (("cauchy", math.nan),)
        for name, value in groups:
            # Extreme but individually legal inputs can overflow or underflow a group.
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(
                    f"{name} = {value:.6g} is outside the allowed range (0, inf): "
                    "the inputs overflow double precision"
                )
        if self.reynolds > STOKES_RE_LIMIT:
            _warn(
                f"Re = {self.reynolds:.4g} > {STOKES_RE_LIMIT}: inertia is not "
                "negligible and the Stokes models lose accuracy"
            )

    # --- the schema's SI fields and lab inputs -------------------------------------

    def to_si(self) -> dict[str, float | None]:
        """The SI fields :data:`skfsi.schema.SI_NAMES` as plain floats (None: no inner tube).

        The inner tube's ``gap`` is the scene's (:attr:`gap`: its default computed), so
        that :meth:`from_si` rebuilds the same scene. These are the ``scene`` of a sweep
        record and what its key hashes.
        """
        parts = {name: getattr(self, name) for name in schema.PARTS}
        out: dict[str, float | None] = {}
        for f in schema.FIELDS:
            part = parts[f.part]
            value = None if part is None else getattr(part, f.name)
            if f.name == "gap" and part is not None:
                value = self.gap
            out[f.name] = None if value is None else float(value)
        return out

    @classmethod
    def from_si(cls, si: Mapping[str, float | None]) -> Scene:
        """The scene of SI fields (:meth:`to_si`; a missing inner-tube field is None)."""
        unknown = set(si) - set(schema.SI_NAMES)
        if unknown:
            raise ValueError(
                f"{sorted(unknown)[0]}: not a scene field; the fields are "
                f"{', '.join(schema.SI_NAMES)}"
            )
        kw: dict[str, dict] = {p: {} for p in schema.PARTS}
        for f in schema.FIELDS:
            if f.name in si:
                kw[f.part][f.name] = si[f.name]
            elif f.part != "inner_tube":
                raise ValueError(f"{f.name}: missing from the scene's SI fields")
        tube = kw.pop("inner_tube")
        inner = None if tube.get("Ri") is None else InnerTube(**tube)
        return cls(**{p: _PARTS[p](**v) for p, v in kw.items()}, inner_tube=inner)

    @classmethod
    def from_lab(cls, values: Mapping[str, float | None] | None = None, **kw) -> Scene:
        """The scene of lab inputs, as the scene flags of ``skfsi snap`` give it.

        ``values`` (and keywords) are keyed by column (``"theta-deg"``) or its alias
        (``theta_deg``); a missing one takes its default, the paper's Fig. 1c
        experiment. ``delta`` (solves ``Rc``), ``R_over_h`` (``h``), ``Q_ml_min``
        (``Umax``) and ``xi`` (``Ri``) are :data:`skfsi.schema.DERIVED`. Errors name the
        input in its lab unit.
        """
        return resolve_lab({**(values or {}), **kw})[1]

    @property
    def delta(self) -> float:
        """Confinement ratio R sin(theta) / Rc."""
        return self.shell.R_p / self.channel.Rc

    @property
    def xi(self) -> float | None:
        """Coaxial valve ratio Ri / Rc, or None without an inner tube."""
        if self.inner_tube is None:
            return None
        return self.inner_tube.Ri / self.channel.Rc

    @property
    def gap(self) -> float | None:
        """Axial distance from the undeformed rim to the inner tube's lip, m (None without
        an inner tube): the tube's ``gap``, or its default (:meth:`InnerTube.default_gap`)."""
        tube = self.inner_tube
        if tube is None:
            return None
        return tube.default_gap(self.shell) if tube.gap is None else tube.gap

    @property
    def lip_x(self) -> float | None:
        """Axial position of the lip, m, from the pole (flow towards +x; the undeformed rim
        lies at ``-R (1 - cos theta)``); None without an inner tube."""
        if self.inner_tube is None:
            return None
        return self.gap - self.shell.R * (1.0 - math.cos(self.shell.theta))

    @property
    def h_over_R(self) -> float:
        return self.shell.h_over_R

    @property
    def cauchy(self) -> float:
        """Cauchy number C_Y = mu Umax R^2 / Bbar."""
        return self.fluid.mu * self.flow.Umax * self.shell.R**2 / self.shell.bending_stiffness

    @property
    def reynolds(self) -> float:
        """Reynolds number on the tube diameter, 2 rho Umax Rc / mu."""
        return _reynolds(self.fluid.rho, self.flow.Umax, self.channel.Rc, self.fluid.mu)

    @property
    def Q(self) -> float:
        """Flow rate, m^3/s."""
        return self.flow.Q(self.channel)

    @property
    def bistability(self) -> float:
        return self.shell.bistability

    @property
    def scales(self) -> Scales:
        """The unit factors between SI and the solvers' variables (:mod:`skfsi.scales`)."""
        sh = self.shell
        return Scales(R=sh.R, h=sh.h, Rc=self.channel.Rc, mu=self.fluid.mu, dp_b=sh.dp_b)


#: What the inputs that need another one are, for the message when it is missing.
_ROLE = {"length": "the inner tube's length", "gap": "the distance to the inner tube's lip"}

_PARTS = {"shell": Shell, "channel": Channel, "fluid": Fluid, "flow": Flow, "inner_tube": InnerTube}


def resolve_lab(
    values: Mapping[str, float | None], delta_range: Callable[[float], float] | None = None
) -> tuple[dict[str, float | None], Scene]:
    """``(lab, scene)`` of lab inputs (:meth:`Scene.from_lab`): ``lab`` holds every
    column's value, given or default, and the solved field of a derived input in lab
    units (``Rc-mm`` when ``delta`` is given), as a sweep record's ``inputs``.

    ``delta_range``: the check of the confinement by the models that will use the scene
    (:func:`skfsi.limits.flow_delta`; default the scene's own (0, 1)), run on the given
    or computed delta before the scene is built, so that an error states the range that
    binds whatever the value.
    """
    lab, given = schema.lab_inputs(values)
    for c in schema.COLUMNS:
        needed = schema.field(c.needs).flag if c.needs else None
        if c.flag in given and needed not in (None, *given):
            raise ValueError(
                f"{c.symbol} = {lab[c.flag]:.6g}{schema.lab_unit(c)} is {_ROLE[c.name]}: "
                f"--{c.flag} needs --{needed}"
            )
    if delta_range is None:
        delta_range = functools.partial(schema.check, "delta", lab=True)
    if "delta" in given:  # before it solves Rc
        lab["delta"] = delta_range(lab["delta"])
    si = schema.si_from_lab(lab)
    if "delta" not in given:
        delta_range(si["R"] * math.sin(si["theta"]) / si["Rc"])  # as Scene.delta
    if si["Ri"] is not None:
        si["Ri"] = _lab_xi(lab["xi"], si)
        if si["length"] is None:
            si["length"] = VALVE_L * si["Rc"]
        else:  # its range is in Rc: checked in mm here
            in_range(
                "L",
                lab["L-mm"],
                L_VALVE_MIN * si["Rc"] / MM,
                L_VALVE_MAX * si["Rc"] / MM,
                lo_open=False,
                hi_open=False,
                unit=" mm",
                why=_L_WHY,
            )
        if si["gap"] is not None:  # its range depends on the shell: checked in mm here
            shell = Shell(**{f.name: si[f.name] for f in schema.FIELDS if f.part == "shell"})
            lo, hi = InnerTube(si["Ri"], si["length"]).gap_range(shell, si["Rc"])
            in_range(
                "gap",
                lab["gap-mm"],
                lo / MM,
                hi / MM,
                hi_open=False,
                unit=" mm",
                why=_GAP_WHY,
            )
    for d in schema.DERIVED:  # the solved field, in lab units, where a derived one was given
        fs = schema.field(d.solves)
        if d.flag in given and fs.flag is not None:
            lab[fs.flag] = fs.to_lab(si[fs.name])
    return lab, Scene.from_si(si)


def _lab_xi(xi: float, si: Mapping[str, float | None]) -> float:
    """``Ri`` of the lab input ``xi``, checked against its one range [XI_VALVE_MIN,
    min(XI_VALVE_MAX, delta)]; within :data:`~skfsi.limits.XI_DELTA_RTOL` above delta
    (round-off of printed inputs) it is the rim's radius: xi = delta."""
    R_p = si["R"] * math.sin(si["theta"])
    delta = R_p / si["Rc"]
    if delta * (1.0 + CLOSED_RTOL) < xi <= delta * (1.0 + XI_DELTA_RTOL) and xi <= XI_VALVE_MAX:
        # the rim on the lip (within CLOSED_RTOL xi Rc is kept, as the scene's check
        # always took it: a sweep's records keep their keys)
        return R_p
    over = XI_VALVE_MIN <= xi <= XI_VALVE_MAX and xi > delta
    why = (
        f"the snapped cap (rim radius R sin(theta) = {R_p / MM:.6g} mm) cannot close an inner "
        f"tube of radius xi Rc = {xi * si['Rc'] / MM:.6g} mm; --delta {xi:g} instead of "
        "--Rc-mm puts the rim on the lip"
        if over
        else None
    )
    shown = _fmt_apart(delta, xi)
    VALVE_XI.check(
        xi, hi=min(XI_VALVE_MAX, delta), hi_text=f"min({XI_VALVE_MAX:g}, delta = {shown})", why=why
    )
    return si["Ri"]  # xi Rc, as the schema solved it


def fig1c_scene() -> Scene:
    """The paper's Fig. 1c experiment (it snapped at Q = 100 mL/min).

    R = 15 mm, h = 0.23 mm, theta = 30 deg, Rc = 12.5 mm, E = 1.1 MPa, nu = 0.5,
    silicone oil mu = 1 Pa s, rho = 970 kg/m^3.
    """
    channel = Channel.from_lab(12.5)
    return Scene(
        shell=Shell.from_lab(R_mm=15.0, h_mm=0.23, theta_deg=30.0, E_MPa=1.1, nu=0.5),
        channel=channel,
        fluid=Fluid(mu=1.0, rho=970.0),
        flow=Flow.from_lab(100.0, channel),
    )

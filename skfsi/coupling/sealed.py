"""The valve sealed on its lip: the seat, the sealed state and its coupled solve.

The seat (:data:`CONTACTS`, :func:`lip_of`, :func:`contact_offset`), a converged sealed
equilibrium (:class:`SealedState`), the coupled valve with the cap resting on the lip
(:class:`SealedCap`) and the lift-off's secant on the seal force (:func:`_zero_force`).
Part of the valve's loop (:mod:`skfsi.coupling.valve`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..checks import ConvergenceError
from ..flow import FlowDomain
from ..mesh import InnerWall
from ..numerics import Sample, Tolerance, secant
from ..numerics.continuation import newton, newton_to_load
from ..shell.contact import (
    ContactCap,
    ContactPoint,
    Lip,
    RimPinCap,
    RimReached,
    RimRoundCap,
    closest_point,
    rim_corner,
)
from ..shell.loads import Traction
from ..shell.model import CapModel
from .coupled import (
    CoupledCap,
    CouplingOptions,
)

#: The contact models of the shell with the lip: its face (the mid-surface offset by h/2
#: towards the lip; the default) or its mid-surface (the limit h -> 0).
CONTACTS = ("face", "mid-surface")


def lip_of(inner: InnerWall, R_over_Rc: float, radius: float = 0.0) -> Lip:
    """The inner tube's lip in the shell's units (lengths in R, the pole at x = 0).

    ``radius``: the round edge's, rho = half the wall's thickness (Rc); the edge's centre
    lies rho downstream of the flow's lip (its upstream-most point) on ``r = Ri``.
    """
    return Lip((inner.x_start + radius) / R_over_Rc, inner.Ri / R_over_Rc, radius / R_over_Rc)


def contact_offset(model: CapModel, contact: str) -> float:
    """The face's offset from the mid-surface (R) for the contact model ``contact``."""
    if contact not in CONTACTS:
        raise ValueError(f"contact = {contact!r} is not one of {CONTACTS}")
    return 0.5 * model.h_over_R if contact == "face" else 0.0


@dataclass
class SealedState:
    """A converged coupled equilibrium of the valve sealed on its lip (dimensionless).

    ``lam`` the load multiplier (the flow speed), ``q`` the shell's dofs, ``force`` the
    lip's ring force on the shell per radian in ``dp_b R^2`` (>= 0 in contact; the
    bilateral solve lets it go negative, below the lift-off), ``point`` the contact point
    (its colatitude ``point.s``), ``traction`` the converged traction per unit ``lam``,
    ``solution`` the flow at unit speed, ``w`` the rim displacement / R, ``mode`` where
    the shell touches: ``"face"`` (:class:`~skfsi.shell.contact.ContactCap`), ``"pin"``
    (the rim's corner on a sharp lip, :class:`~skfsi.shell.contact.RimPinCap`) or
    ``"round"`` (the corner on the round edge, :class:`~skfsi.shell.contact.RimRoundCap`).
    """

    lam: float
    q: np.ndarray
    force: float
    point: ContactPoint
    traction: Traction
    iterations: int
    residuals: list[float]
    solution: object = field(repr=False)
    w: float = math.nan
    #: the rim's corner held on a sharp lip: the lip's force on it ``(f_x, f_r)``;
    #: ``force`` is then its component along ``n``
    rim_force: np.ndarray | None = None
    mode: str = "face"

    @property
    def x(self) -> np.ndarray:
        """The contact problem's unknowns: ``(q, f)``, or ``(q, f_x, f_r)`` on a sharp lip's pin."""
        if self.mode == "pin":
            return np.concatenate([self.q, self.rim_force])
        return np.append(self.q, self.force)

    @property
    def on_rim(self) -> bool:
        return self.mode != "face"


class SealedCap:
    """The coupled valve with the cap resting on the inner tube's lip.

    Each pass of the partitioned fixed point (:meth:`CoupledCap.fixed_point`) solves
    the shell against the lip under the flow's traction at the prescribed flow speed
    ``lam`` (:class:`~skfsi.shell.contact.ContactCap`, bilateral: the contact's sign is
    checked by the caller), then the flow on the sealed domain whose obstacle has a
    vertex at the contact point, on the lip (:func:`~skfsi.coupling.meridian`'s
    ``seal``). The flow sees the shell's mid-surface and the tube's zero-thickness
    wall (the mid-plane of a lip wall): with the face contact or a lip wall, the seal's
    vertex is the mid-surface's contact point moved onto the flow's lip (by
    ``offset + rho`` at most, the thickness of the parts).

    Parameters
    ----------
    model : CapModel
    R_over_Rc : float
    options : CouplingOptions
    domain : FlowDomain
        The valve's (with an inner tube).
    contact : str
        ``"face"`` (default: the face touches the lip) or ``"mid-surface"``.
    lip_radius : float
        The lip's round edge, half its wall's thickness (Rc; 0: sharp).
    """

    def __init__(
        self,
        model: CapModel,
        R_over_Rc: float,
        options: CouplingOptions,
        domain: FlowDomain,
        contact: str = "face",
        lip_radius: float = 0.0,
    ) -> None:
        if domain.inner is None:
            raise ValueError("the sealed valve needs a domain with an inner tube")
        self.coupled = CoupledCap(model, R_over_Rc, options, domain)
        self.model = model
        self.domain = domain
        self.offset = contact_offset(model, contact)
        self.lip = lip_of(domain.inner, R_over_Rc, lip_radius)

    @property
    def flow_solves(self) -> int:
        return self.coupled.flow_solves

    def _contact(self, T: Traction, s: float | None) -> ContactCap:
        return ContactCap(self.model.loaded(T), self.lip, True, s, self.offset)

    def pressed(
        self, q0: np.ndarray, s0: float | None = None
    ) -> tuple[np.ndarray, ContactPoint, str]:
        """The bare shell pulled (or pushed) onto the lip at zero load, from ``q0``.

        Returns ``(x, point, mode)``, ``x = (q, f)`` with ``f`` the ring force that holds
        it there (negative where it pulls; ``(q, f_x, f_r)`` for a sharp lip's pin): the
        start of the sealed branch. Where the face's contact slides to the rim, the rim's
        corner is held on the lip (``mode`` as :class:`SealedState`'s).
        """
        zero = Traction(np.zeros(self.model.gauss_s.shape), np.zeros(self.model.gauss_s.shape))
        cap = self._contact(zero, s0)
        n = self.model.ndof
        where = "the cap held on the lip"
        try:
            x = newton(cap, np.append(q0, 0.0), 0.0, where=where)
            return x, cap.point(x[:n]), "face"
        except RimReached:
            pass
        loaded = self.model.loaded(zero)
        if self.lip.radius > 0.0:
            rim, x0, mode = RimRoundCap(loaded, self.lip, self.offset), np.append(q0, 0.0), "round"
        else:
            rim, x0, mode = (
                RimPinCap(loaded, self.lip, self.offset),
                np.append(q0, [0.0, 0.0]),
                "pin",
            )
        x = newton(rim, x0, 0.0, where=where + " by its rim")
        return x, rim.point(x[:n]), mode

    def unit_traction(self, q: np.ndarray, point: ContactPoint, same: bool = False) -> Traction:
        """The sealed flow's traction at unit speed on the shell ``q`` sealed at ``point``."""
        return self.coupled.unit_traction(q, math.nan, same, seal=(point.s, self.domain.inner.lip))

    def _slips(self, lam: float, why: str) -> ConvergenceError:
        return ConvergenceError(
            "lip contact", f"the snapped cap slips off the lip into the inner tube: {why}", lam
        )

    def solve_at_load(
        self,
        lam: float,
        x0: np.ndarray,
        T0: Traction,
        s0: float | None,
        lam0: float | None = None,
        where: str = "",
        mode: str = "face",
    ) -> SealedState:
        """Converge the sealed valve at the flow speed ``lam`` from ``x0`` (``mode``'s unknowns).

        ``x0`` is an equilibrium at ``lam0`` (default ``lam``) under ``T0``: the first
        pass carries it to ``lam`` by load steps (:func:`~skfsi.shell.newton_to_load`).
        Raises :class:`CouplingError` where the contact solve, the flow mesh or the fixed
        point fails, :class:`ConvergenceError` where the cap slips off the lip.
        """
        n = self.model.ndof
        passes = _SealedPasses(self, lam, lam0, np.asarray(x0, dtype=float), s0, mode)

        def flow_pass(q: np.ndarray, lam_k: float, same: bool, cp: ContactPoint) -> Traction:
            # the branch's later states move its mesh as one fixed point's passes do
            return self.unit_traction(q, cp, same or self.flow_solves > 1)

        label = f"sealed valve at lam = {lam:.6g}{where}"
        xw, q, _, cp, k, residuals = self.coupled.fixed_point(
            label, T0, lam, passes.shell_pass, flow_pass
        )
        x, kind = passes.x, passes.mode
        if kind == "pin":
            _, _, _, nn, _, _ = rim_corner(self.model, x[:n], self.offset)
            force = float(x[n : n + 2] @ nn)
        else:
            force = float(x[n])
        return SealedState(
            lam,
            q,
            force,
            cp,
            self.coupled.traction_of(xw),
            k,
            residuals,
            self.coupled.kept_solution(),
            self.model.w(q),
            x[n : n + 2].copy() if kind == "pin" else None,
            kind,
        )


class _SealedPasses:
    """The shell passes of one sealed fixed point (:meth:`SealedCap.solve_at_load`): the
    last converged unknowns ``x``, contact point ``s`` and ``mode`` carried between them.

    Each pass solves on the face unless its contact point slides off it to the rim; the
    rim's corner is then held on the lip (a pin on a sharp lip, the round edge's
    constraint on a round one), and a corner that a frictionless lip cannot hold slips.
    """

    def __init__(self, cap: SealedCap, lam: float, lam0, x: np.ndarray, s, mode: str) -> None:
        self.cap, self.lam, self.lam0 = cap, lam, lam0
        self.x, self.s, self.mode = x, s, mode
        self.n = cap.model.ndof

    def _face(self, T: Traction, x: np.ndarray, start: float, at: str):
        contact = self.cap._contact(T, self.s)
        x = newton_to_load(contact, x, start, self.lam, where=at)
        return x, contact.point(x[: self.n])

    def _rim(self, T: Traction, x: np.ndarray, start: float, at: str, kind: str):
        cap = self.cap
        loaded = cap.model.loaded(T)
        kind_cap = RimPinCap if kind == "pin" else RimRoundCap
        rim = kind_cap(loaded, cap.lip, cap.offset)
        x = newton_to_load(rim, x, start, self.lam, where=at)
        return x, rim.point(x[: self.n]), rim

    def _to_rim(self, x0: np.ndarray):
        # the rim's corner on the lip: the face's force, normal at the rim, continues as
        # the corner's (on a sharp lip its direction then free)
        cap, n = self.cap, self.n
        if cap.lip.radius > 0.0:
            return x0[: n + 1].copy(), "round"
        cp0 = closest_point(cap.model, x0[:n], cap.lip, cap.model.theta)
        return np.concatenate([x0[:n], x0[n] * cp0.n]), "pin"

    def shell_pass(self, T: Traction, k: int, at: str):
        lam, n = self.lam, self.n
        start = self.lam0 if (k == 1 and self.lam0 is not None) else lam
        x0, kind = self.x, self.mode
        if kind == "face":  # on the face, unless its contact point slides off it
            try:
                x, cp = self._face(T, x0, start, at)
                self.x, self.s, self.mode = x, cp.s, "face"
                return x[:n], lam, cp
            except RimReached:
                x0, kind = self._to_rim(x0)
        x, cp, rim = self._rim(T, x0, start, at + " (the rim on the lip)", kind)
        self._check_held(rim, x, kind)
        self.x, self.s, self.mode = x, cp.s, kind
        return x[:n], lam, cp

    def _check_held(self, rim, x: np.ndarray, kind: str) -> None:
        """Raise the slip where the lip cannot hold the rim's corner."""
        f_n, f_t = rim.frame_force(x)
        # (a corner the lip pulls, f . n < 0, rests off it: the caller's bilateral sign;
        # only one pressed on the lip can slip)
        if f_n > 0.0 and f_t > 1e-9 * math.hypot(f_n, f_t):
            # the corner held on the lip needs a force along +t, which a frictionless lip
            # gives only through the face (it lies under the face then), whose contact in
            # turn slides off to the rim: no equilibrium on the lip
            raise self.cap._slips(
                self.lam,
                "its face's contact slides to the rim, and the rim held on the lip would "
                f"need a force along its tangent (f.t / f.n = {f_t / f_n:.3g} > 0) that "
                "a frictionless lip cannot give; it would seal on a lip with Coulomb "
                f"friction mu >= {f_t / f_n:.3g} at the rim, or with a rim that overlaps "
                "the lip (delta > xi)",
            )
        if kind == "round":
            e = rim.direction(x[: self.n])
            if e[0] > 0.0:  # past the round edge's side, onto the straight wall
                raise self.cap._slips(
                    self.lam,
                    "the rim's corner slides round the lip's edge onto its "
                    + ("inner" if e[1] < 0.0 else "outer")
                    + " wall",
                )


def _next(sealed: SealedCap, prev: SealedState, lam: float, where: str = "") -> SealedState:
    """The sealed state at ``lam`` carried from ``prev`` (its shape, force and traction)."""
    return sealed.solve_at_load(
        lam, prev.x, prev.traction, prev.point.s, prev.lam, where, prev.mode
    )


class _Below(Exception):
    """A secant step on the seal force below the lowest flow speed sought."""


def _zero_force(
    sealed: SealedCap,
    a: SealedState,
    b: SealedState,
    tol: float,
    states: list | None = None,
    lo: float = -math.inf,
    steps: int = 8,
) -> SealedState:
    """The sealed state whose seal force is zero: secant steps in ``lam`` from ``a`` and
    ``b`` (:func:`skfsi.numerics.secant`, each solve started from the nearest state)
    until ``|force| <= tol``, at most ``steps``. Each state is appended to ``states``;
    a step to ``lam <= lo`` raises :class:`_Below`, no convergence
    :class:`~skfsi.checks.ConvergenceError`, a failed solve its error."""

    def evaluate(lam: float, near: Sample):
        if not lam > lo:
            raise _Below(lam)
        st = _next(sealed, near.data, lam)
        if states is not None:
            states.append(st)
        return st.force, st

    root = secant(
        evaluate,
        Sample(a.lam, a.force, a),
        Sample(b.lam, b.force, b),
        Tolerance(ftol=tol, max_iter=steps),
        where="the seal force's zero",
    )
    return root.data


def seal_force_newtons(force: float, dp_b: float, R: float) -> float:
    """The lip's total ring force (N) from the force per radian in ``dp_b R^2``."""
    return 2.0 * math.pi * force * dp_b * R**2


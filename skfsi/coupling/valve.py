r"""The valve as one coupled system: open, snapped onto the lip, lifted off, reset.

A pole-held cap sits upstream of the lip of a coaxial inner tube
(:class:`~skfsi.flow.FlowDomain` of a scene with an :class:`~skfsi.InnerTube`). Its
quasi-static states under a flow rate ``Q`` (all Stokes: the traction of a shape is
``Q`` times that of the unit flow, and reversing the flow reverses it):

* **open** — the cap on its original branch, the flow through the annulus and, past
  the rim and through the window between rim and lip, the inner tube
  (:class:`~skfsi.coupling.CoupledCap` on the valve's domain). Its threshold
  (:func:`~skfsi.coupling.coupled_threshold`) is the snap, or the rim reaches the lip
  first (``rim_reaches_lip``);
* **sealed** — the snapped cap rests on the lip: a unilateral frictionless contact of
  the shell with the rigid lip ring (:mod:`skfsi.shell.contact`: the closest point
  slides along the face, a Lagrange multiplier, the ring force ``f >= 0``), coupled
  with the flow in the annulus only; the closed tube's fluid is at rest at the outlet's
  pressure and is not meshed (the mesher's T-junction: the cap up to the lip and the
  tube one wall, the cap beyond the lip a flap in the annulus). :class:`SealedCap`;
* **lifted** — the inverted cap off the lip: the open domain again, on the inverted
  branch. As ``Q`` falls, the seal force of the sealed branch reaches zero at the
  *lift-off*, found by a secant in ``Q`` on the (bilateral) contact force. Below it the
  window between the cap's face and the lip opens (:class:`LiftedCap`: the flow sees
  the face there, meshed down to a gap of ``WINDOW_GAP_MIN``) and the valve leaks: the
  branch is followed from the lift-off's window, closed to a leak of
  :data:`LEAK_RTOL` of the flow, down to the reset;
* **reset** — under a reversed flow the inverted cap moves back until the load passes
  a minimum along that branch (:func:`~skfsi.coupling.coupled_minimum` on the valve's
  domain, the inner tube included), where it snaps back onto its original branch.

:func:`valve_loop` follows the whole loop (:mod:`skfsi.design`'s reset is
:func:`~skfsi.coupling.coupled_minimum` on the valve's domain). Pressures: ``dp_total``
from the inlet to the outlet (across the whole valve), ``dp_inner`` the pressure drop
along the coaxial section, measured as the mean pressure over the annulus at
:data:`SENSOR_OFFSET` downstream of the lip less the outlet's, both relative to the
outlet. After the snap that is the annulus's drop (the paper's ``dp_a``); before it the
annulus's pressure there is above the inner tube's by the window's drop (rigid Fig. 1c
cap, 0.3 Rc past the lip: 222.1 against 181.9 mu Umax / Rc, ``valve_rigid.csv``), so
it is not the paper's ``dp_b``, which its sensor read in the inner tube.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.integrate import trapezoid  # numpy < 2 has no np.trapezoid

from ..checks import ConvergenceError
from ..flow import FlowDomain
from ..flow.taylor_hood import element_class
from ..mesh import InnerWall
from ..numerics import Sample, Tolerance, secant
from ..numerics.continuation import newton, newton_to_load
from ..result import Result, quantity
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
from ..shell.reset import shell_reset
from .coupled import (
    CoupledCap,
    CouplingError,
    CouplingOptions,
    LipContact,
    coupled_minimum,
    coupled_threshold,
)

__all__ = [
    "SENSOR_OFFSET",
    "SealedState",
    "tube_share",
    "SealedCap",
    "valve_pressures",
    "lip_of",
    "seal_force_newtons",
    "LoopPoint",
    "ValveLoop",
    "valve_loop",
    "LoopResult",
    "predict_loop",
]

#: The sensor plane: this far downstream of the lip (Rc), in the annulus, clear of the
#: flap of a sealed cap (at most half the tube's length).
SENSOR_OFFSET = 0.25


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


def _boundary_mean(sol, name: str) -> float:
    from skfem import FacetBasis

    mesh = sol.tube.mesh
    fb = FacetBasis(mesh, element_class(sol.degree - 1)(), facets=mesh.boundaries[name])
    ph = fb.interpolate(sol.p)
    r = np.asarray(fb.global_coordinates())[1]
    return float(np.sum(ph * r * fb.dx) / np.sum(r * fb.dx))


def valve_pressures(sol, inner: InnerWall) -> tuple[float, float]:
    """``(dp_total, dp_inner)`` of a flow solution of the valve, / (mu Umax / Rc).

    ``dp_total``: the mean inlet pressure less the mean outlet pressure (area-weighted);
    ``dp_inner``: the mean pressure over the annulus ``Ri < r < 1`` at
    ``x = x_lip + SENSOR_OFFSET`` (at most half the tube's length) less the outlet's.
    """
    from skfem import CellBasis

    outlet = _boundary_mean(sol, "outlet")
    x_s = inner.x_start + min(SENSOR_OFFSET, 0.5 * (inner.x_end - inner.x_start))
    r = inner.Ri + (1.0 - inner.Ri) * (0.5 + 0.5 * np.cos(np.linspace(math.pi, 0.0, 41)))
    r = np.clip(r, inner.Ri + 1e-9, 1.0 - 1e-9)
    # the pressure's own basis for the probes (a kept solution's velocity basis, with its
    # hoop quadrature, would be rebuilt first: ~40 ms a state)
    basis = CellBasis(sol.tube.mesh, element_class(sol.degree - 1)(), intorder=1)
    p = basis.probes(np.vstack([np.full_like(r, x_s), r])) @ sol.p
    sensor = float(trapezoid(p * r, r) / trapezoid(r, r))
    return _boundary_mean(sol, "inlet") - outlet, sensor - outlet


def tube_share(sol, inner: InnerWall) -> float:
    """The share of the flow through the inner tube: its outlet's flux (``r < Ri``) over
    the whole outlet's, of a flow solution of the valve (0 sealed: the tube not meshed).
    Mass is conserved to the solver's round-off (``tests/test_valve.py``), so it is the
    flow through the window between the cap and the lip: the leak of a lifted cap."""
    from skfem import ElementVector, FacetBasis

    mesh = sol.tube.mesh
    element = ElementVector(element_class(sol.degree)())
    fb = FacetBasis(mesh, element, facets=mesh.boundaries["outlet"])
    ux = np.asarray(fb.interpolate(sol.u))[0]
    r = np.asarray(fb.global_coordinates())[1]
    flux = ux * r * fb.dx
    total = float(np.sum(flux))
    return float(np.sum(flux[r < inner.Ri])) / total if total else 0.0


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
        last = {"x": np.asarray(x0, dtype=float), "s": s0, "mode": mode}
        off = self.offset

        def face(T, x, start, at):
            cap = self._contact(T, last["s"])
            x = newton_to_load(cap, x, start, lam, where=at)
            return x, cap.point(x[:n])

        def rim(T, x, start, at, kind):
            loaded = self.model.loaded(T)
            cap = (
                RimPinCap(loaded, self.lip, off)
                if kind == "pin"
                else RimRoundCap(loaded, self.lip, off)
            )
            x = newton_to_load(cap, x, start, lam, where=at)
            return x, cap.point(x[:n]), cap

        def to_rim(x0):
            # the rim's corner on the lip: the face's force, normal at the rim, continues
            # as the corner's (on a sharp lip its direction then free)
            if self.lip.radius > 0.0:
                return x0[: n + 1].copy(), "round"
            cp0 = closest_point(self.model, x0[:n], self.lip, self.model.theta)
            return np.concatenate([x0[:n], x0[n] * cp0.n]), "pin"

        def shell_pass(T: Traction, k: int, at: str):
            start = lam0 if (k == 1 and lam0 is not None) else lam
            x0, kind = last["x"], last["mode"]
            if kind == "face":  # on the face, unless its contact point slides off it
                try:
                    x, cp = face(T, x0, start, at)
                    last.update(x=x, s=cp.s, mode="face")
                    return x[:n], lam, cp
                except RimReached:
                    x0, kind = to_rim(x0)
            x, cp, cap = rim(T, x0, start, at + " (the rim on the lip)", kind)
            f_n, f_t = cap.frame_force(x)
            # (a corner the lip pulls, f . n < 0, rests off it: the caller's bilateral
            # sign; only one pressed on the lip can slip)
            if f_n > 0.0 and f_t > 1e-9 * math.hypot(f_n, f_t):
                # the corner held on the lip needs a force along +t, which a frictionless
                # lip gives only through the face (it lies under the face then), whose
                # contact in turn slides off to the rim: no equilibrium on the lip
                raise self._slips(
                    lam,
                    "its face's contact slides to the rim, and the rim held on the lip would "
                    f"need a force along its tangent (f.t / f.n = {f_t / f_n:.3g} > 0) that "
                    "a frictionless lip cannot give; it would seal on a lip with Coulomb "
                    f"friction mu >= {f_t / f_n:.3g} at the rim, or with a rim that overlaps "
                    "the lip (delta > xi)",
                )
            if kind == "round":
                e = cap.direction(x[:n])
                if e[0] > 0.0:  # past the round edge's side, onto the straight wall
                    raise self._slips(
                        lam,
                        "the rim's corner slides round the lip's edge onto its "
                        + ("inner" if e[1] < 0.0 else "outer")
                        + " wall",
                    )
            last.update(x=x, s=cp.s, mode=kind)
            return x[:n], lam, cp

        def flow_pass(q: np.ndarray, lam_k: float, same: bool, cp: ContactPoint) -> Traction:
            return self.unit_traction(q, cp, same)

        label = f"sealed valve at lam = {lam:.6g}{where}"
        xw, q, _, cp, k, residuals = self.coupled.fixed_point(label, T0, lam, shell_pass, flow_pass)
        x, kind = last["x"], last["mode"]
        if kind == "pin":
            _, _, _, nn, _, _ = rim_corner(self.model, x[:n], off)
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


class LiftedCap(CoupledCap):
    """The open valve near its lip: the flow sees the shell's face in the window.

    The window between the cap and the lip is as narrow as the seat's parts leave it:
    the face (the mid-surface offset by ``offset`` towards the lip) to the lip's edge
    (radius ``lip.radius``). The flow's obstacle is the mid-surface with its point
    nearest to the lip (:func:`~skfsi.shell.contact.closest_point`) moved towards the
    flow's (zero-thickness) lip until their distance is that window, the shift fading
    towards the pole as the sealed cap's (:func:`~skfsi.coupling.meridian`'s ``seal``):
    as the window closes the flow's obstacle tends to the sealed one, vertex on the lip.
    The domain meshes windows down to :data:`~skfsi.mesh.delaunay.WINDOW_GAP_MIN`
    (:meth:`~skfsi.flow.FlowDomain.with_window`). With ``offset = 0`` on a sharp lip it
    is :class:`CoupledCap` on that domain.
    """

    def __init__(
        self,
        model: CapModel,
        R_over_Rc: float,
        options: CouplingOptions,
        domain: FlowDomain,
        offset: float,
        lip: Lip,
    ) -> None:
        super().__init__(model, R_over_Rc, options, domain.with_window())
        self.offset = float(offset)
        self.lip = lip
        self._s: float | None = None

    def window(self, q: np.ndarray) -> tuple[float, np.ndarray, float]:
        """``(s, vertex, gap)``: the material point of ``q`` nearest to the lip, where the
        flow's obstacle puts it (Rc), and the window's width (Rc) between face and lip."""
        cp = closest_point(self.model, q, self.lip, self._s)
        self._s = cp.s
        X = self.model.position(q, np.array([cp.s]))[:, 0]
        d = X - self.lip.point
        dist = float(np.hypot(*d))
        gap = dist - self.offset - self.lip.radius
        # the flow's lip is the edge's upstream-most point: the vertex that far from it
        vertex = self.lip.front + gap * d / dist
        return cp.s, vertex * self.length_scale, gap * self.length_scale

    def unit_traction(
        self,
        q: np.ndarray,
        lam: float = math.nan,
        same: bool = False,
        seal: tuple[float, np.ndarray] | None = None,
    ) -> Traction:
        if seal is None and (self.offset > 0.0 or self.lip.radius > 0.0):
            s, vertex, _ = self.window(q)
            seal = (s, vertex)
        return super().unit_traction(q, lam, same, seal)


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


# --- the loop ---------------------------------------------------------------------------

#: The sealed branch is followed up to this many times the snapping flow rate.
OVERSHOOT = 1.25
#: The sealed branch's second state on the way down, times the snap's flow rate; the
#: lift-off is then extrapolated and refined by secant steps.
SEALED_DOWN = 0.5
#: The lift-off's secant stops when the seal force is below this fraction of the
#: largest one on the branch; it is not sought below LIFT_MIN times the snap's flow rate
#: (a reverse flow: the sealed flow reverses with it).
LIFT_TOL = 1e-3
LIFT_MIN = -3.0
#: The lifted branch approaches the lift-off until the window's leak (the share of the
#: flow into the inner tube, :func:`tube_share`) is below this: the window's flow is
#: then below the coupled flow's discretisation error (~1e-4 of the threshold), and the
#: states between it and the lift-off are the sealed branch's to that accuracy.
LEAK_RTOL = 1e-4
#: At most this many states in the closing window (steps of a quarter of the way left to
#: the lift-off: the leak falls ~16-fold a step).
WINDOW_STEPS = 6


@dataclass
class LoopPoint:
    """One quasi-static state of the valve (dimensionless, per unit speed where noted).

    ``branch``: ``"open"`` (original shape), ``"sealed"`` (on the lip), ``"lifted"``
    (inverted, off the lip), ``"reset"`` (original shape again, after the snap back).
    ``lam`` the flow speed, ``w`` the rim displacement / R, ``force`` the seal force per
    radian (dp_b R^2), ``dp_total``/``dp_inner`` the pressures at unit speed
    (:func:`valve_pressures`; zero at rest).
    """

    branch: str
    lam: float
    w: float
    force: float = 0.0
    dp_total: float = 0.0
    dp_inner: float = 0.0
    #: the share of the flow that passes the window between cap and lip into the inner
    #: tube (:func:`tube_share`; 0 sealed, and at rest where no flow is solved)
    tube_share: float = 0.0


@dataclass
class ValveLoop:
    """The valve's quasi-static loop (:func:`valve_loop`), dimensionless.

    ``points`` in the loop's order: open up to the snap, sealed up to ``OVERSHOOT`` times
    it and down to the lift-off, lifted down to the reset, reset back to rest. ``snap``,
    ``lift``, ``reset`` the flow speeds of the three events (``lift`` None if the cap
    never seals, ``reset`` None if it is not found); ``rim_reaches_lip`` whether the
    valve closed without snapping; ``S_bar`` the jump of the whole valve's pressure drop
    per tube length at the snap, / (mu Umax / Rc^2); ``flow_solves``, ``seconds``.
    """

    points: list[LoopPoint]
    snap: float
    lift: float | None
    reset: float | None
    rim_reaches_lip: bool
    S_bar: float
    w_snap: float
    w_reset: float | None
    notes: list[str]
    flow_solves: int
    seconds: float
    #: the seal force per radian (dp_b R^2) at the snap (None: no sealed state there)
    seal_snap: float | None = None
    #: where the sealed cap touches at the snap (SealedState.mode), None if unsealed
    seal_mode: str | None = None


def _point(branch: str, st, inner: InnerWall, force: float = 0.0) -> LoopPoint:
    dp_total, dp_inner = valve_pressures(st.solution, inner)
    share = tube_share(st.solution, inner)
    return LoopPoint(branch, float(st.lam), float(st.w), float(force), dp_total, dp_inner, share)


def _guessed(path, w: float):
    """``(q, lam, T)`` at ``w`` from the nearest converged state of ``path`` (its tangent)."""
    st = min(path, key=lambda p: abs(p.w - w))
    if st.dq_dw is None or not math.isfinite(st.slope):
        return st.q, st.lam, st.traction
    return st.q + st.dq_dw * (w - st.w), st.lam + st.slope * (w - st.w), st.traction


def valve_loop(
    model: CapModel,
    R_over_Rc: float,
    options: CouplingOptions,
    domain: FlowDomain,
    L: float,
    progress=None,
    contact: str = "face",
    lip_radius: float = 0.0,
) -> ValveLoop:
    """Follow the valve quasi-statically: open, snap, sealed, lift-off, lifted, reset.

    1. The open branch: the coupled threshold on the valve's domain
       (:func:`~skfsi.coupling.coupled_threshold`), its path up to the maximum (and a
       state halfway if the march started near it); the snap at its maximum, or the rim
       reaches the lip first (then the sealed branch starts from the cap's own shape, and
       the valve reopens on the branch it closed on: no reset).
    2. The sealed branch: the cap held on the lip at rest (:meth:`SealedCap.pressed`)
       carried to the snap's flow speed under the sealed flow; then up to
       :data:`OVERSHOOT` times it and down (:data:`SEALED_DOWN`) until the seal force
       changes sign; a secant on the seal force refines the lift-off.
    3. The lifted branch and the reset: the minimum of lam along the inverted branch on
       the valve's (open) domain (:func:`~skfsi.coupling.coupled_minimum`, guided by
       the shell's own reset), and states between it and the lip.
    4. The reset: the original branch at the reset's (reverse) flow speed, then rest.

    ``L`` the inner tube's length (Rc) for ``S_bar``; ``progress(str)`` is told each
    stage; ``contact`` and ``lip_radius`` (Rc) the seat (:class:`SealedCap`). Raises
    :class:`CouplingError` where a stage fails (the message says which).
    """

    t0 = time.perf_counter()
    say = progress or (lambda _: None)
    inner = domain.inner
    notes: list[str] = []
    points: list[LoopPoint] = [LoopPoint("open", 0.0, 0.0)]
    solves = 0

    # 1. open branch and the snap
    say("open branch: the threshold")
    open_cap = CoupledCap(model, R_over_Rc, options, domain)
    th = coupled_threshold(model, R_over_Rc, problem=open_cap)
    stable = [st for st in th.path if st.w <= th.w * (1 + 1e-12)]
    if min(st.w for st in stable) > 0.6 * th.w:
        # the march starts near the threshold: one state halfway for the loop's curve
        stable.append(open_cap.solve_at(0.5 * th.w, *_guessed(stable, 0.5 * th.w)))
    stable.sort(key=lambda st: st.w)
    points += [_point("open", st, inner) for st in stable]
    snap = th.state
    lam_snap = snap.lam
    if th.rim_reaches_lip:
        notes.append(
            f"the rim reaches the lip at w/R = {th.w:.4g} before any maximum of the flow "
            "rate: the valve closes without snapping"
        )

    # 2. the sealed branch
    say("sealed branch")
    sealed = SealedCap(model, R_over_Rc, options, domain, contact, lip_radius)
    rs = shell_reset(model)
    if rs.w_inverted_zero is None:
        raise CouplingError(
            "valve loop", "the shell has no inverted state: it is not bistable", 0.0
        )
    # the snapped cap is the inverted one; a valve closed without snapping keeps its shape
    start = snap.q if th.rim_reaches_lip else rs.path.states[0].q
    lift = None
    S_bar = math.nan
    try:
        x0, cp0, mode0 = sealed.pressed(start)
        T0 = sealed.unit_traction(x0[: model.ndof], cp0)
        up = [
            sealed.solve_at_load(lam_snap, x0, T0, cp0.s, lam0=0.0, where=" (the snap)", mode=mode0)
        ]
        up.append(_next(sealed, up[0], OVERSHOOT * lam_snap))
    except (CouplingError, ConvergenceError) as exc:
        up = []
        notes.append("no sealed state at the snap: " + " ".join(str(exc).split()))
    seal_snap = None
    if up and up[0].force >= 0.0:  # a state that exists: the cap pressed on the lip
        S_bar = (valve_pressures(up[0].solution, inner)[0] - points[-1].dp_total) / L
        seal_snap = up[0].force
    elif up:
        notes.append(
            "no pressure jump S at the snap: at the snap's flow rate the cap rests off the "
            "lip (held on it, the lip would pull)"
        )
    if up and up[0].force < 0.0:
        # held on the lip at the snap's flow the cap would be pulled: it touches the lip
        # at a higher flow, where the seal force crosses zero (secant), and lifts off
        # there again on the way down
        if up[1].force > 0.0:
            touch = _zero_force(sealed, up[0], up[1], LIFT_TOL * up[1].force)
            notes.append(
                f"the cap touches the lip only at Q = {touch.lam / lam_snap:.4g} times the "
                "snap's flow rate (below it, it rests off the lip)"
            )
            points += [_point("sealed", s, inner, max(s.force, 0.0)) for s in (touch, up[1])]
            points.append(_point("sealed", touch, inner, 0.0))
            lift = touch
        else:
            notes.append(
                f"the cap does not reach the lip up to {OVERSHOOT:g} times the snap's flow rate"
            )
    elif up:
        points += [_point("sealed", s, inner, s.force) for s in up]
        # down: the seal force is close to linear in the flow rate (the load is, the
        # shell's response to it nearly so): extrapolate it to zero from the last two
        # states, solve there, and refine by secant steps until it is LIFT_TOL small
        down = [up[0]]
        try:
            down.append(_next(sealed, up[0], SEALED_DOWN * lam_snap))
        except CouplingError as exc:
            notes.append("the sealed branch ends: " + " ".join(str(exc).split()))
        f_max = max(s.force for s in up)
        tol = LIFT_TOL * f_max
        if len(down) > 1 and abs(down[-1].force) <= tol:
            lift = down[-1]
        elif len(down) > 1:
            try:
                lift = _zero_force(
                    sealed, down[-2], down[-1], tol, down, LIFT_MIN * lam_snap, steps=7
                )
            except _Below:
                notes.append(f"the seal force stays positive down to Q = {LIFT_MIN:g} Q_snap")
            except CouplingError as exc:
                notes.append("the sealed branch ends: " + " ".join(str(exc).split()))
            except ConvergenceError as exc:
                last = min(down[1:], key=lambda st: abs(st.force))
                notes.append(
                    f"the lift-off was not found ({' '.join(str(exc).split())}): the seal "
                    f"force is still {last.force / f_max:.3g} of its largest at Q = "
                    f"{last.lam / lam_snap:.4g} Q_snap"
                )
        # the states in the loop's order (by falling flow rate), the lift-off last
        down = sorted(down, key=lambda s: -s.lam)
        if lift is not None:
            down = [s for s in down if s.lam > lift.lam] + [lift]
        points += [_point("sealed", s, inner, max(s.force, 0.0)) for s in down]
    solves += sealed.flow_solves

    # 3. the lifted branch down to the reset
    say("lifted branch and the reset")
    # one flow model along the whole inverted branch, from the lift-off to the reset:
    # the window between the shell's face and the lip (the sealed flow's limit)
    lifted_cap = LiftedCap(model, R_over_Rc, options, domain, sealed.offset, sealed.lip)
    reset = None
    w_reset = None
    cm = None
    if th.rim_reaches_lip:
        notes.append("no snap, so no reset: the valve reopens on the branch it closed on")
        opened = [p for p in points if p.branch == "open"]
        points += [replace(p) for p in reversed(opened)]
    else:
        try:
            cm = coupled_minimum(model, R_over_Rc, rs.segment, rs.state_min, problem=lifted_cap)
        except CouplingError as exc:
            notes.append("the reset was not found: " + " ".join(str(exc).split()))
    if cm is not None:
        lifted = [s for s in cm.path if s.w >= cm.w * (1 - 1e-12)]
        w_top = lift.w if lift is not None else rs.w_inverted_zero
        # from the minimum up towards the lip, the step halved where a state fails
        span = 0.4 * (w_top - cm.w)
        while span > 0.4 * (w_top - cm.w) / 8:
            w = max(s.w for s in lifted) + span
            if w >= w_top:
                span *= 0.5
                continue
            try:
                lifted.append(lifted_cap.solve_at(w, *_guessed(lifted, w)))
            except (LipContact, ConvergenceError):
                span *= 0.5
        if lift is not None:
            # the window closing: steps of a quarter of the way left to the lift-off,
            # until the leak is below LEAK_RTOL of the flow (it falls like gap^2)
            for _ in range(WINDOW_STEPS):
                top = max(lifted, key=lambda s: s.w)
                if tube_share(top.solution, inner) < LEAK_RTOL:
                    break
                w = w_top - 0.25 * (w_top - top.w)
                try:
                    lifted.append(lifted_cap.solve_at(w, *_guessed(lifted, w)))
                except (LipContact, ConvergenceError) as exc:
                    notes.append(
                        f"the window between the lifted cap and the lip at w/R = {w:.4g}: "
                        + " ".join(str(exc).split())
                    )
                    break
        lifted.sort(key=lambda s: -s.w)
        out = [_point("lifted", s, inner) for s in lifted]
        if lift is None or lift.lam > 0.0:
            # the inverted cap at rest, off the lip, lies on this branch
            out.append(LoopPoint("lifted", 0.0, float(rs.w_inverted_zero)))
            out.sort(key=lambda p: -p.w)
        points += out
        reset, w_reset = cm.lam, cm.w
        if not reset < 0.0:
            notes.append(
                f"the minimum of the inverted branch is at a forward flow (lam = {reset:.3g})"
            )
        # 4. the reset: the original branch at that flow, then rest
        rest = open_cap.unit_traction(np.zeros(model.ndof))
        try:
            back = open_cap.solve_at_load(
                reset, np.zeros(model.ndof), rest, 0.0, " (after the reset)"
            )
            points.append(_point("reset", back, inner))
        except CouplingError as exc:
            notes.append("the original branch at the reset's flow: " + " ".join(str(exc).split()))
        points.append(LoopPoint("reset", 0.0, 0.0))
    solves += lifted_cap.flow_solves + open_cap.flow_solves
    return ValveLoop(
        points,
        lam_snap,
        None if lift is None else lift.lam,
        reset,
        th.rim_reaches_lip,
        S_bar,
        th.w,
        w_reset,
        notes,
        solves,
        time.perf_counter() - t0,
        seal_snap,
        None if not up else up[0].mode,
    )


# --- the scene's loop, in SI ------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class LoopResult(Result):
    """The valve's pressure-flow loop of a scene (SI), from :func:`predict_loop`.

    Per state, in the loop's order (arrays): ``Q_ml_min`` the flow rate (negative:
    reversed), ``branch`` (``open``, ``sealed``, ``lifted``, ``reset``: see
    :mod:`skfsi.coupling.valve`), ``w_over_R`` the rim displacement / R,
    ``dp_inner_Pa`` the pressure drop along the coaxial section (the annulus at the
    sensor plane less the outlet), ``dp_total_Pa`` across the whole valve (inlet less
    outlet), ``seal_force_N`` the lip's ring force on the cap, ``leak_ml_min`` the flow
    through the window between cap and lip into the inner tube (:func:`tube_share`
    times the flow rate: the leak of the lifted cap; 0 sealed).

    Scalars: ``snap_Q_ml_min`` (the snap, or where the valve closes if
    ``rim_reaches_lip``), ``lift_Q_ml_min`` (the seal opens; None if it never seals),
    ``reset_Q_ml_min`` (the reverse flow that snaps the cap back; None if not found),
    ``S_Pa_per_m`` and ``S_bar`` (the jump of ``dp_total`` at the snap over the tube's
    length ``L``, and over ``mu Umax / Rc^2``), ``w_snap_over_R``, ``w_reset_over_R``,
    ``level``, ``flow_solves``, ``seconds``, ``notes``; the seat: ``contact`` (face or
    mid-surface), ``lip_mm`` (the lip's wall thickness, its edge a full round),
    ``seal_force_snap_N`` (the seal force at the snap; None: no sealed state there) and
    ``seal_mode`` (where the sealed cap touches at the snap: ``face``, ``pin`` the rim on
    a sharp lip, ``round`` the rim on the round edge).
    """

    Q_ml_min: np.ndarray = quantity(
        "mL/min", "per state, in the loop's order: the flow rate (array)"
    )
    branch: tuple[str, ...] = quantity(
        "", "per state: open, sealed (on the lip), lifted (inverted, off it), reset"
    )
    w_over_R: np.ndarray = quantity("", "per state: rim displacement / R")
    dp_inner_Pa: np.ndarray = quantity(
        "Pa",
        "per state: the annulus's mean pressure 0.25 Rc past the lip less the outlet's "
        "(once sealed, the pressure drop along the coaxial section)",
    )
    dp_total_Pa: np.ndarray = quantity(
        "Pa", "per state: pressure drop across the whole valve, inlet to outlet"
    )
    seal_force_N: np.ndarray = quantity("N", "per state: the lip's ring force on the cap")
    snap_Q_ml_min: float = quantity(
        "mL/min", "the open valve snaps onto the lip (or closes, see next)"
    )
    lift_Q_ml_min: float | None = quantity(
        "mL/min", "falling flow rate at which the seal force reaches zero"
    )
    reset_Q_ml_min: float | None = quantity(
        "mL/min", "reverse flow (negative) at which the cap snaps back"
    )
    rim_reaches_lip: bool = quantity(
        "", "the shell reaches the lip before snapping: closes unsnapped"
    )
    S_Pa_per_m: float | None = quantity(
        "Pa/m",
        "jump of the whole valve's pressure drop at the snap per tube length (null: no "
        "sealed state at the snap)",
    )
    S_bar: float | None = quantity(
        "", "S / (mu Umax / Rc^2), the deformable valve (two-way coupled FE; null: unsealed)"
    )
    w_snap_over_R: float = quantity("", "rim displacement / R at the snap")
    w_reset_over_R: float | None = quantity(
        "", "rim displacement / R of the inverted cap at the reset"
    )
    level: int = quantity(
        "", "2 (coupled, pressure) or 3 (coupled, pressure and shear; --level)"
    )
    flow_solves: int = quantity("", "Stokes solves of the whole loop")
    seconds: float = quantity("s", "time of the computation")
    notes: tuple[str, ...] = quantity(
        "", "what the quasi-static model could not follow, and why", default=()
    )
    leak_ml_min: np.ndarray | None = quantity(
        "mL/min",
        "per state: the flow through the window between cap and lip into the inner tube "
        "(the lifted cap's leak; 0 sealed)",
        default=None,
    )
    contact: str = quantity(
        "",
        "the shell's contact with the lip: face (default) or mid-surface (--contact)",
        default="face",
    )
    lip_mm: float = quantity(
        "mm",
        "the lip's wall thickness, centred on Ri, its edge a full round (--lip-mm)",
        default=0.0,
    )
    seal_force_snap_N: float | None = quantity(
        "N", "the lip's ring force on the sealed cap at the snap (null: no seal)", default=None
    )
    seal_mode: str | None = quantity(
        "",
        "where the sealed cap touches the lip at the snap: face, pin (its rim on a sharp "
        "lip) or round (its rim on the lip's round edge); null: no seal",
        default=None,
    )


def predict_loop(
    scene,
    level: int = 3,
    options: CouplingOptions | None = None,
    progress=None,
    contact: str = "face",
    lip: float = 0.0,
):
    """The valve's quasi-static loop of ``scene`` (it needs an inner tube) at level 2 or 3.

    See :func:`valve_loop`; the flow mesh is ``options.mesh`` (default graded);
    ``contact`` the shell's contact with the lip (:data:`CONTACTS`: its face, default, or
    its mid-surface), ``lip`` the lip's wall thickness (m; 0: sharp), centred on ``r = Ri``
    (the flow's zero-thickness tube is its mid-plane, and the flow does not see it), its
    edge a full round of radius ``lip / 2`` whose upstream-most point is the lip.
    Returns a :class:`LoopResult`.
    """
    from ..limits import flow_delta
    from ..scene import Scene

    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a skfsi.Scene, got {type(scene).__name__}")
    if scene.inner_tube is None:
        raise ValueError("the valve's loop needs an inner tube (xi; --xi on the command line)")
    if isinstance(level, bool) or level not in (2, 3):
        raise ValueError(f"level = {level!r} is not one of (2, 3)")
    if contact not in CONTACTS:
        raise ValueError(f"contact = {contact!r} is not one of {CONTACTS}")
    Ri = scene.inner_tube.Ri
    if not (math.isfinite(lip) and 0.0 <= lip < min(Ri, 2.0 * (scene.channel.Rc - Ri))):
        raise ValueError(
            f"lip = {lip / 1e-3:g} mm is outside the allowed range [0, "
            f"{min(Ri, 2.0 * (scene.channel.Rc - Ri)) / 1e-3:.6g}) mm (the wall, centred on "
            "Ri, inside the channel)"
        )
    flow_delta(scene.delta)
    opts = CouplingOptions(**{**(options or CouplingOptions()).__dict__, "shear": level == 3})
    domain = FlowDomain.from_scene(scene, opts.mesh)
    opts = CouplingOptions(**{**opts.__dict__, "mesh": None})
    sh, S = scene.shell, scene.scales
    model = CapModel.from_shell(sh)
    L = scene.inner_tube.length / scene.channel.Rc
    wall = lip
    rho = 0.5 * wall / scene.channel.Rc
    loop = valve_loop(model, S.R_over_Rc, opts, domain, L, progress, contact, rho)
    pts = loop.points
    umax = np.array([S.umax_from_lam(p.lam) for p in pts])
    stress = scene.fluid.mu * umax / scene.channel.Rc
    umax_snap = S.umax_from_lam(loop.snap)
    sealed = math.isfinite(loop.S_bar)

    def q(lam):
        return None if lam is None else S.Q_ml_min(S.umax_from_lam(lam))

    return LoopResult(
        Q_ml_min=np.array([S.Q_ml_min(u) for u in umax]),
        branch=tuple(p.branch for p in pts),
        w_over_R=np.array([p.w for p in pts]),
        dp_inner_Pa=np.array([p.dp_inner for p in pts]) * stress,
        dp_total_Pa=np.array([p.dp_total for p in pts]) * stress,
        seal_force_N=np.array([seal_force_newtons(p.force, sh.dp_b, sh.R) for p in pts]),
        leak_ml_min=np.array(
            [p.tube_share * S.Q_ml_min(u) for p, u in zip(pts, umax, strict=True)]
        ),
        snap_Q_ml_min=q(loop.snap),
        lift_Q_ml_min=q(loop.lift),
        reset_Q_ml_min=q(loop.reset),
        rim_reaches_lip=loop.rim_reaches_lip,
        # no sealed state at the snap: no jump (null, not NaN: nothing to warn about)
        S_Pa_per_m=(
            loop.S_bar * scene.fluid.mu * umax_snap / scene.channel.Rc**2 if sealed else None
        ),
        S_bar=loop.S_bar if sealed else None,
        w_snap_over_R=loop.w_snap,
        w_reset_over_R=loop.w_reset,
        level=level,
        flow_solves=loop.flow_solves,
        seconds=loop.seconds,
        notes=tuple(loop.notes),
        contact=contact,
        lip_mm=wall / 1e-3,
        seal_force_snap_N=None
        if loop.seal_snap is None
        else seal_force_newtons(loop.seal_snap, sh.dp_b, sh.R),
        seal_mode=loop.seal_mode,
    )

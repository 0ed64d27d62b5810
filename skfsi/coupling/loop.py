"""The valve's quasi-static loop, dimensionless: :func:`valve_loop` and its states.

Open up to the snap, sealed on the lip, lifted off, reset (:mod:`skfsi.coupling.valve`
describes the states and the pressures). One function per stage of the loop.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from ..checks import ConvergenceError
from ..flow import FlowDomain
from ..mesh import InnerWall
from ..numerics.march import march
from ..shell.contact import rim_corner
from ..shell.model import CapModel
from ..shell.reset import shell_reset
from .coupled import (
    CoupledCap,
    CouplingError,
    CouplingOptions,
    LipContact,
    coupled_minimum,
    coupled_threshold,
    kept_threshold,
)
from .sealed import SealedCap, SealedState, _Below, _next, _zero_force
from .valve_flow import LiftedCap, tube_share, valve_pressures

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
    per tube length at the snap, / (mu Umax / Rc^2) (None: no sealed state at the snap);
    ``flow_solves``, ``seconds``.
    """

    points: list[LoopPoint]
    snap: float
    lift: float | None
    reset: float | None
    rim_reaches_lip: bool
    S_bar: float | None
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


@dataclass
class _Stages:
    """What the loop's stages share: the problem, and the states and notes said so far."""

    model: CapModel
    R_over_Rc: float
    options: CouplingOptions
    domain: FlowDomain
    say: Callable[[str], None]
    points: list[LoopPoint] = field(default_factory=lambda: [LoopPoint("open", 0.0, 0.0)])
    notes: list[str] = field(default_factory=list)

    @property
    def inner(self) -> InnerWall:
        return self.domain.inner

    def add(self, branch: str, states, force=None) -> None:
        """The loop's points of ``states`` on ``branch`` (``force(state)``: the seal force
        said, default 0)."""
        for st in states:
            f = 0.0 if force is None else force(st)
            self.points.append(_point(branch, st, self.inner, f))

    def note(self, what: str, exc: BaseException) -> None:
        self.notes.append(what + " ".join(str(exc).split()))


@dataclass
class _Sealed:
    """The sealed branch's outcome: the problem, the shell's reset, the states at the
    snap (and OVERSHOOT times it), the lift-off (None: not found) and ``S_bar`` (None:
    no sealed state at the snap)."""

    cap: SealedCap
    reset: object
    up: list[SealedState]
    lift: SealedState | None = None
    S_bar: float | None = None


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

    1. The open branch (:func:`_open_branch`): the coupled threshold on the valve's
       domain (:func:`~skfsi.coupling.coupled_threshold`), its path up to the maximum
       (and a state halfway if the march started near it); the snap at its maximum, or
       the rim reaches the lip first (then the sealed branch starts from the cap's own
       shape, and the valve reopens on the branch it closed on: no reset).
    2. The sealed branch (:func:`_sealed_branch`): the cap held on the lip at rest
       (:meth:`SealedCap.pressed`) carried to the snap's flow speed under the sealed
       flow; then up to :data:`OVERSHOOT` times it and down (:data:`SEALED_DOWN`) until
       the seal force changes sign; a secant on the seal force refines the lift-off.
    3. The lifted branch and the reset (:func:`_lifted_branch`): the minimum of lam
       along the inverted branch on the valve's (open) domain
       (:func:`~skfsi.coupling.coupled_minimum`, guided by the shell's own reset), and
       states between it and the lip.
    4. The reset: the original branch at the reset's (reverse) flow speed, then rest.

    ``L`` the inner tube's length (Rc) for ``S_bar``; ``progress(str)`` is told each
    stage; ``contact`` and ``lip_radius`` (Rc) the seat (:class:`SealedCap`). Raises
    :class:`CouplingError` where a stage fails (the message says which).
    """
    t0 = time.perf_counter()
    loop = _Stages(model, R_over_Rc, options, domain, progress or (lambda _: None))
    open_cap, th = _open_branch(loop)
    sealed = _sealed_branch(loop, th, L, contact, lip_radius)
    lifted_cap, reset, w_reset = _lifted_branch(loop, th, sealed, open_cap)
    lift, up = sealed.lift, sealed.up
    seal_snap = up[0].force if up and up[0].force >= 0.0 else None
    return ValveLoop(
        loop.points,
        th.state.lam,
        None if lift is None else lift.lam,
        reset,
        th.rim_reaches_lip,
        sealed.S_bar,
        th.w,
        w_reset,
        loop.notes,
        sealed.cap.flow_solves + lifted_cap.flow_solves + open_cap.flow_solves,
        time.perf_counter() - t0,
        seal_snap,
        None if not up else up[0].mode,
    )


def _open_branch(loop: _Stages):
    """1. The open branch up to the snap: ``(open_cap, threshold)``, its states said."""
    loop.say("open branch: the threshold")
    # a design's threshold in its valve, on this domain, is this one: taken over with its
    # problem (keep_thresholds), the loop goes on from it as if it had found it
    kept = kept_threshold(loop.model, loop.R_over_Rc, loop.options, loop.domain)
    if kept is not None:
        th, open_cap = kept
    else:
        open_cap = CoupledCap(loop.model, loop.R_over_Rc, loop.options, loop.domain)
        th = coupled_threshold(loop.model, loop.R_over_Rc, problem=open_cap)
    stable = [st for st in th.path if st.w <= th.w * (1 + 1e-12)]
    if min(st.w for st in stable) > 0.6 * th.w:
        # the march starts near the threshold: one state halfway for the loop's curve
        stable.append(open_cap.solve_at(0.5 * th.w, *_guessed(stable, 0.5 * th.w)))
    loop.add("open", sorted(stable, key=lambda st: st.w))
    if th.rim_reaches_lip:
        loop.notes.append(
            f"the rim reaches the lip at w/R = {th.w:.4g} before any maximum of the flow "
            "rate: the valve closes without snapping"
        )
    return open_cap, th


def _sealed_branch(loop: _Stages, th, L: float, contact: str, lip_radius: float) -> _Sealed:
    """2. The sealed branch: the states at the snap and above it, down to the lift-off."""
    loop.say("sealed branch")
    model, lam_snap = loop.model, th.state.lam
    cap = SealedCap(model, loop.R_over_Rc, loop.options, loop.domain, contact, lip_radius)
    rs = shell_reset(model)
    if rs.w_inverted_zero is None:
        raise CouplingError(
            "valve loop", "the shell has no inverted state: it is not bistable", 0.0
        )
    # the snapped cap is the inverted one; a valve closed without snapping keeps its shape
    start = th.state.q if th.rim_reaches_lip else rs.path.states[0].q
    out = _Sealed(cap, rs, [])
    try:
        x0, cp0, mode0 = cap.pressed(start)
        T0 = cap.unit_traction(x0[: model.ndof], cp0)
        rest = _rest_state(cap, x0, cp0, mode0, T0)
        out.up = [
            cap.solve_at_load(lam_snap, x0, T0, cp0.s, lam0=0.0, where=" (the snap)", mode=mode0)
        ]
        out.up.append(_next(cap, out.up[0], OVERSHOOT * lam_snap))
    except (CouplingError, ConvergenceError) as exc:
        out.up = []
        loop.note("no sealed state at the snap: ", exc)
    up = out.up
    if not up:
        return out
    if up[0].force >= 0.0:  # a state that exists: the cap pressed on the lip
        dp_sealed = valve_pressures(up[0].solution, loop.inner)[0]
        out.S_bar = (dp_sealed - loop.points[-1].dp_total) / L
        loop.add("sealed", up, lambda s: s.force)
        out.lift = _lift_off(loop, cap, up, lam_snap, rest)
        return out
    loop.notes.append(
        "no pressure jump S at the snap: at the snap's flow rate the cap rests off the "
        "lip (held on it, the lip would pull)"
    )
    # held on the lip at the snap's flow the cap would be pulled: it touches the lip at a
    # higher flow, where the seal force crosses zero (secant), and lifts off there again
    # on the way down
    if up[1].force > 0.0:
        touch = _zero_force(cap, up[0], up[1], LIFT_TOL * up[1].force)
        loop.notes.append(
            f"the cap touches the lip only at Q = {touch.lam / lam_snap:.4g} times the "
            "snap's flow rate (below it, it rests off the lip)"
        )
        loop.add("sealed", (touch, up[1]), lambda s: max(s.force, 0.0))
        loop.add("sealed", (touch,))
        out.lift = touch
    else:
        loop.notes.append(
            f"the cap does not reach the lip up to {OVERSHOOT:g} times the snap's flow rate"
        )
    return out


def _rest_state(cap: SealedCap, x0: np.ndarray, point, mode: str, T0) -> SealedState:
    """The sealed branch at zero flow: the cap held on the lip at rest (``x0``, its
    contact ``point``, :meth:`SealedCap.pressed`), exact with no flow solve (its load is
    zero; ``T0`` its shape's unit traction, where the branch's next state starts)."""
    n = cap.model.ndof
    pin = mode == "pin"
    if pin:
        _, _, _, nn, _, _ = rim_corner(cap.model, x0[:n], cap.offset)
        force = float(x0[n : n + 2] @ nn)
    else:
        force = float(x0[n])
    rim_force = x0[n : n + 2].copy() if pin else None
    q = x0[:n].copy()
    return SealedState(0.0, q, force, point, T0, 0, [], None, cap.model.w(q), rim_force, mode)


def _lift_off(
    loop: _Stages, cap: SealedCap, up: list, lam_snap: float, rest: SealedState | None = None
) -> SealedState | None:
    """Down the sealed branch from the snap to the lift-off (None: not found, a note
    says why), its states said in the loop's order.

    The seal force is close to linear in the flow rate (the load is, the shell's
    response to it nearly so): the secant through the state at SEALED_DOWN times the
    snap and the branch at rest (``rest``: exact, no flow solve; its force, negative
    where the lip pulls the cap at rest, brackets the zero with the former's), solved
    there, refined by secant steps until it is LIFT_TOL small. Without ``rest`` (or with
    its force already within LIFT_TOL: it has no flow of its own to report) the first
    step extrapolates from the snap's state instead.
    """
    down = [up[0]]
    lift = None
    try:
        down.append(_next(cap, up[0], SEALED_DOWN * lam_snap))
    except CouplingError as exc:
        loop.note("the sealed branch ends: ", exc)
    f_max = max(s.force for s in up)
    tol = LIFT_TOL * f_max
    if len(down) > 1 and abs(down[-1].force) <= tol:
        lift = down[-1]
    elif len(down) > 1:
        a, b = down[-2], down[-1]
        if rest is not None and abs(rest.force) > tol:
            # the zero lies nearer zero flow than the snap (measured: 0.11 and 0.008 of the
            # snap's flow rate, Fig. 1c in the valve and the 50 mL/min design)
            a, b = b, rest
        try:
            lift = _zero_force(cap, a, b, tol, down, LIFT_MIN * lam_snap, steps=7)
        except _Below:
            loop.notes.append(f"the seal force stays positive down to Q = {LIFT_MIN:g} Q_snap")
        except CouplingError as exc:
            loop.note("the sealed branch ends: ", exc)
        except ConvergenceError as exc:
            last = min(down[1:], key=lambda st: abs(st.force))
            loop.notes.append(
                f"the lift-off was not found ({' '.join(str(exc).split())}): the seal "
                f"force is still {last.force / f_max:.3g} of its largest at Q = "
                f"{last.lam / lam_snap:.4g} Q_snap"
            )
    # the states in the loop's order (by falling flow rate), the lift-off last
    down = sorted(down, key=lambda s: -s.lam)
    if lift is not None:
        down = [s for s in down if s.lam > lift.lam] + [lift]
    loop.add("sealed", down, lambda s: max(s.force, 0.0))
    return lift


def _lifted_branch(loop: _Stages, th, sealed: _Sealed, open_cap: CoupledCap):
    """3. and 4. The lifted branch down to the reset, then the original branch there:
    ``(lifted_cap, reset, w_reset)`` (the reset None where it is not found)."""
    loop.say("lifted branch and the reset")
    model, rs = loop.model, sealed.reset
    # one flow model along the whole inverted branch, from the lift-off to the reset:
    # the window between the shell's face and the lip (the sealed flow's limit)
    lifted_cap = LiftedCap(
        model, loop.R_over_Rc, loop.options, loop.domain, sealed.cap.offset, sealed.cap.lip
    )
    if th.rim_reaches_lip:
        loop.notes.append("no snap, so no reset: the valve reopens on the branch it closed on")
        opened = [p for p in loop.points if p.branch == "open"]
        loop.points += [replace(p) for p in reversed(opened)]
        return lifted_cap, None, None
    try:
        cm = coupled_minimum(model, loop.R_over_Rc, rs.segment, rs.state_min, problem=lifted_cap)
    except CouplingError as exc:
        loop.note("the reset was not found: ", exc)
        return lifted_cap, None, None
    lift = sealed.lift
    lifted = [s for s in cm.path if s.w >= cm.w * (1 - 1e-12)]
    w_top = lift.w if lift is not None else rs.w_inverted_zero
    _towards_lip(lifted_cap, lifted, cm.w, w_top)
    if lift is not None:
        _closing_window(loop, lifted_cap, lifted, w_top)
    lifted.sort(key=lambda s: -s.w)
    out = [_point("lifted", s, loop.inner) for s in lifted]
    if lift is None or lift.lam > 0.0:
        # the inverted cap at rest, off the lip, lies on this branch
        out.append(LoopPoint("lifted", 0.0, float(rs.w_inverted_zero)))
        out.sort(key=lambda p: -p.w)
    loop.points += out
    reset = cm.lam
    if not reset < 0.0:
        loop.notes.append(
            f"the minimum of the inverted branch is at a forward flow (lam = {reset:.3g})"
        )
    # 4. the reset: the original branch at that flow, then rest
    rest = open_cap.unit_traction(np.zeros(model.ndof))
    try:
        back = open_cap.solve_at_load(reset, np.zeros(model.ndof), rest, 0.0, " (after the reset)")
        loop.add("reset", (back,))
    except CouplingError as exc:
        loop.note("the original branch at the reset's flow: ", exc)
    loop.points.append(LoopPoint("reset", 0.0, 0.0))
    return lifted_cap, reset, cm.w


def _towards_lip(lifted_cap, lifted: list, w_min: float, w_top: float) -> None:
    """States from the reset's minimum ``w_min`` up towards the lip's ``w_top``, appended
    to ``lifted``: steps of 0.4 of the way, halved where a state fails."""
    span = 0.4 * (w_top - w_min)
    while span > 0.4 * (w_top - w_min) / 8:
        w = max(s.w for s in lifted) + span
        if w >= w_top:
            span *= 0.5
            continue
        try:
            lifted.append(lifted_cap.solve_at(w, *_guessed(lifted, w)))
        except (LipContact, ConvergenceError):
            span *= 0.5


def _closing_window(loop: _Stages, lifted_cap, lifted: list, w_top: float) -> None:
    """The window closing towards the lift-off at ``w_top``: a march
    (:func:`~skfsi.numerics.march`) in steps of a quarter of the way left, until the
    leak is below LEAK_RTOL of the flow (it falls like gap^2) or a state fails (a note
    says why); the states appended to ``lifted``."""
    top = max(lifted, key=lambda s: s.w)

    def leak(st) -> float:
        return 1.0 if st is None else tube_share(st.solution, loop.inner) - LEAK_RTOL

    if leak(top) < 0.0:
        return

    def at(w: float, previous):
        if w == top.w:
            return top  # the march's start: the state nearest to the lip so far
        try:
            st = lifted_cap.solve_at(w, *_guessed(lifted, w))
        except (LipContact, ConvergenceError) as exc:
            loop.note(f"the window between the lifted cap and the lip at w/R = {w:.4g}: ", exc)
            return None
        lifted.append(st)
        return st

    def steps():
        w = top.w
        yield w
        for _ in range(WINDOW_STEPS):
            w = w_top - 0.25 * (w_top - w)
            yield w

    march(at, steps(), {"sealed": leak, "failed": lambda st: -1.0 if st is None else 1.0})

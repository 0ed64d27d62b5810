r"""The coupled ovalised branch: levels 2 and 3 along the path the shell takes (issue 21).

Where the coupled harmonic check (:func:`skfsi.shell.harmonic.coupled_harmonics`) finds a
wave number ``n`` that becomes unstable before the coupled fold, the cap leaves the
axisymmetric path there and follows the ovalised branch
(:mod:`skfsi.shell.ovalised`). Along it the flow's traction changes with the shape; at
Re = 0 it is linear in the flow speed for a fixed shape (so ``lam ~ Umax``), and of the
shape we keep its axisymmetric (``m = 0``) part:

.. math::

    T = H_n(T), \qquad H_n:\ T \xrightarrow{\text{ovalised shell at } w}\ (q, \lambda)
    \xrightarrow{\text{Stokes on } X_0(q)}\ T',

the coupled problem of :mod:`skfsi.coupling.coupled` with the shell pass replaced by the
:class:`~skfsi.shell.ovalised.FourierShell` (wave numbers ``0, n, ..., (K-1) n``) under
``T`` held as a follower load, at a prescribed rim displacement ``w`` of its axisymmetric
part, and the flow pass solved on that part's meridian (the same moved-mesh machinery,
:meth:`~skfsi.coupling.coupled.CoupledCap.unit_traction`). The threshold along the real
path is the maximum of ``lam(w)`` over these coupled ovalised states: the limit point of
the coupled branch under flow-rate control. The states are found as the axisymmetric
coupled threshold's are (the march in ``w`` and the parabolic refinement of
:func:`skfsi.coupling.coupled` and :mod:`skfsi.numerics.roots`), started at the limit
point of the branch under the crossing's traction held frozen (the predictor,
:func:`~skfsi.shell.ovalised.ovalised_branch`).

**The flow's response to the ``m = n`` part** (default ``flow_response=True``): each
coupled ovalised state's shell also carries the traction of wave number n the shape's
``m = n`` part causes, linearised about the ``m = 0`` part's flow
(:class:`~skfsi.coupling.flow_stiffness.FlowStiffness`), as a displacement-dependent
load in its residual and tangent (:class:`~skfsi.coupling.flow_response.FlowLoadedShell`),
``A_n`` taken about the crossing's coupled state and then about each converged coupled
state for the next (:class:`~skfsi.coupling.flow_response.ResponseSources`). Switched off,
the branch is the one of the traction on the ``m = 0`` part alone. Its effect on the snap
(``snap_flow_shift``, :func:`flow_response_shift`: the load it adds at the snap's ``w``)
is measured over the Fig. 4 grid in ``validation/ovalised_map_coupled.py``. Left out: its
second-order parts (the ``m = n`` part's effect on the ``m = 0`` and ``2n`` tractions).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..checks import ConvergenceError
from ..numerics.march import locate, march
from ..numerics.roots import Tolerance
from ..shell.harmonic import koiter
from ..shell.ovalised import HARMONICS, SECONDARY_RTOL, FourierShell, ovalised_branch
from .coupled import CoupledCap, CoupledState, CouplingError, _extremum
from .flow_response import SPACING, ResponseSources, crossing_sources, flow_response_shift, loaded
from .ovalised_states import CoupledOvalised, axisymmetric_part, refuse_below

__all__ = [
    "CoupledBranchSnap",
    "axisymmetric_part",
    "coupled_branch_snap",
    "flow_response_shift",
]


@dataclass(frozen=True, repr=False)
class CoupledBranchSnap:
    """The first instability along the coupled ovalised branch (dimensionless).

    Attributes
    ----------
    n : int or None
        The branch's wave number (the first crossing's); 0 where the branch returns to
        the axisymmetric path (the coupled fold is then the snap); None where it was
        followed to neither a limit point nor a secondary bifurcation.
    lam, w : float
        The snap's load multiplier (``mu Umax / (Rc dp_b)``) and the rim displacement of
        its axisymmetric part / R.
    lam_follower : float or None
        The predictor's: the branch's limit point (or secondary bifurcation) with the
        crossing's traction held frozen along the whole branch.
    end : str
        How the branch ended (:attr:`skfsi.shell.ovalised.Branch.end`), and how the snap
        was located under the coupling.
    xi : float or None
        The mode's amplitude at the snap, over h.
    q : array or None
        The snap's FourierShell state (:attr:`problem`'s unknowns).
    state : CoupledState or None
        The snap as a coupled state: its ``q`` the axisymmetric part, ``traction`` the
        converged traction per unit ``lam`` on it, ``solution`` the flow there.
    states : list of CoupledState
        The coupled ovalised states computed (sorted in ``w``), each with its passes'
        residuals.
    branch : Branch
        The predictor branch.
    problem : FourierShell
        The ovalised shell under the snap's traction (a
        :class:`~skfsi.coupling.flow_response.FlowLoadedShell` with the flow's response).
    flow_solves, seconds : int, float
    response : ResponseSources or None
        The states the flow's response to the ``m = n`` part was taken about (their
        ``ws``, ``seconds``); None: left out.
    lam_held : float or None
        With the response: the load of the coupled ovalised state at the snap's ``w``
        with it left out (:func:`~skfsi.coupling.flow_response.flow_response_shift`).
    """

    n: int | None
    lam: float
    w: float
    lam_follower: float | None
    end: str
    xi: float | None
    q: np.ndarray | None
    state: CoupledState | None
    states: list = field(default_factory=list)
    branch: object = None
    problem: FourierShell | None = None
    flow_solves: int = 0
    seconds: float = 0.0
    response: ResponseSources | None = None
    lam_held: float | None = None

    def __repr__(self) -> str:
        return f"CoupledBranchSnap(n = {self.n}, lam {self.lam:.6g}, w {self.w:.4g}: {self.end})"


def coupled_branch_snap(
    coupled: CoupledCap,
    check,
    harmonics: int = HARMONICS,
    *,
    lam_stop: float | None = None,
    branch=None,
    watch: bool = True,
    flow_response: bool = True,
    spacing: float = SPACING,
    class_response: bool = False,
) -> CoupledBranchSnap:
    """The snap along the coupled ovalised branch of ``check``'s first crossing.

    Parameters
    ----------
    coupled : CoupledCap
        The coupled problem of the path (its flow solver, mesh and options: ``tol`` is the
        fixed point's, ``lam_rtol`` the maximum's).
    check : HarmonicCheck
        The coupled path's harmonic check, with a first crossing (``check.first``).
    harmonics : int
        ``K`` (:data:`skfsi.shell.ovalised.HARMONICS`).
    lam_stop : float, optional
        The predictor branch stops above this load (default twice the coupled fold's).
    branch : Branch, optional
        The predictor, if already followed.
    watch : bool
        Watch the symmetry classes the truncation leaves out for a secondary bifurcation
        (on the predictor and on the coupled states).
    flow_response : bool
        Add the flow's response to the shape's ``m = n`` part to the coupled states'
        shells (:class:`~skfsi.coupling.flow_response.FlowLoadedShell`; one flow solve
        and one :class:`~skfsi.coupling.flow_stiffness.FlowStiffness` at the crossing,
        one more per source state). False: the traction on the ``m = 0`` part alone.
    spacing : float
        The spacing in ``w`` of the states the response is taken about
        (:class:`~skfsi.coupling.flow_response.ResponseSources`; 0: every state).
    class_response : bool
        With ``flow_response`` and ``watch``: the watched classes' tangents carry the
        flow's response of their wave numbers too (``A_m`` about the same states, ~2 s
        each on the default meshes: 8-16 wave numbers per state). Off by default: on
        coarse meshes it moved the 60 deg, R/h 50 level-3 snap by -22 % (the odd sin
        class's bifurcation earlier) and left the limit points alone, but on 3 of 4 caps
        the tilt's classes are unstable at the branch's start already (the harmonic
        check, which holds the traction, does not locate that crossing) and at 90 deg,
        R/h 33 (level 2) the coupled fixed point fails at w/R 0.895
        (``validation/ovalised_map_coupled.py --class-response``).

    Steps: 1. the predictor, :func:`~skfsi.shell.ovalised.ovalised_branch` from the
    crossing under its traction held frozen (where it falls, Koiter's ``b < 0``, the
    crossing is the snap); 2. coupled ovalised states (:class:`CoupledOvalised`) marched
    in ``w`` from its end to the first secondary bifurcation or maximum of ``lam(w)``, and
    that located (:func:`_refine`).
    """
    t0 = time.perf_counter()
    solves0 = coupled.flow_solves
    first, fold = check.first, check.fold
    point = first.crossing
    n = int(first.n)
    if lam_stop is None:
        lam_stop = 2.0 * fold.lam
    held: dict = {}  # the response's sources, once made
    br = branch
    if br is None:
        k = koiter(point, n)
        pred = None
        if flow_response and k.b >= 0.0:
            shell = FourierShell(point.model, n, harmonics, point.load)
            # the predictor carries the crossing's A_n: without it the march could start
            # past the coupled branch's end (theta 90 deg, R/h 33, delta 0.7, level 2:
            # the odd class crosses at w/R 0.566 with it, 1.181 without; from 1.041 the
            # coupled fixed point diverged)
            ms = _wave_numbers(shell) if watch and class_response else ()
            src = held["response"] = crossing_sources(coupled, point, n, spacing, ms)
            pred = loaded(shell, point.load, src.matrices[0], (), src.classes_at(point.w))
        br = ovalised_branch(point, n, harmonics, lam_stop=lam_stop, watch=watch,
                             koiter_result=k, problem=pred)  # fmt: skip
    prob = br.problem

    def done(n_, lam, w, end, xi=None, q=None, state=None, states=(), p=prob):
        return CoupledBranchSnap(
            n_, float(lam), float(w), br.lam_snap, end, xi, q, state,
            sorted(states, key=lambda s: s.w), br, p, coupled.flow_solves - solves0,
            time.perf_counter() - t0, held.get("response"), held.get("lam"),
        )  # fmt: skip

    if br.end.startswith("unstable bifurcation"):
        # the branch falls from the crossing, which is the snap: the coupled state there
        cs = coupled.solve_at(point.w, point.q, point.lam, point.load)
        return done(n, cs.lam, cs.w, br.end, 0.0, None, cs, [cs])
    if br.lam_snap is None:
        if br.end.startswith("returned"):
            return done(0, fold.lam, fold.w, br.end)
        return done(None, fold.lam, fold.w, br.end)
    b = CoupledOvalised.start(coupled, br, point, n, watch)
    if flow_response:  # A_n about the crossing's coupled state, for the first states
        if "response" not in held:  # (a predictor given without it)
            ms = _wave_numbers(prob) if watch and class_response else ()
            held["response"] = crossing_sources(coupled, point, n, spacing, ms)
        b.response = held["response"]
    where = f"coupled ovalised branch (n = {n})"
    pred_w = [s.w for s in br.states]
    dw = pred_w[-1] - pred_w[-2] if len(pred_w) > 1 else 0.1 * pred_w[-1]
    if not dw > 0.0:
        raise CouplingError(where, "w does not grow", br.lam_snap)
    found, first = _march(b, pred_w, dw)
    if found is None:  # a class changed sign at the branch's start: that is the snap
        cs = first
        st, p = b.branch_states[id(cs)]
        held["lam"] = _held(b, cs)
        end = f"secondary bifurcation ({cs.secondary}) at the coupled branch's start"
        return done(n, cs.lam, cs.w, end, b.amplitude(st.q), st.q, cs, b.path, p)
    ev = found.first()
    if ev is None:
        why = "no limit point or secondary bifurcation found"
        raise CouplingError(where, why, found.states[-1].lam)
    best, end = _refine(b, found, ev, dw, pred_w[0], where)
    st, p = b.branch_states[id(best)]
    held["lam"] = _held(b, best)
    return done(n, best.lam, best.w, end, b.amplitude(st.q), st.q, best, b.path, p)


def _wave_numbers(prob: FourierShell) -> tuple[int, ...]:
    """The wave numbers of ``prob``'s watched symmetry classes."""
    return tuple(sorted({int(m) for c in prob.watched_classes for m in c.ps}))


def _march(b: CoupledOvalised, pred_w: list[float], dw: float):
    """The march in ``w`` over coupled ovalised states, watching the left-out classes and
    the load's maximum: from the predictor's fifth last state in its steps, and on in its
    last step; where a class has changed sign there already, again from its first state.
    ``(march, None)``, or ``(None, first state)`` where a class has changed at that first
    state too (the bifurcation is the snap)."""
    for start in (max(1, len(pred_w) - 5), 0):
        xs = pred_w[start:] + [pred_w[-1] + dw * k for k in range(1, 11)]
        found = march(b.step, xs, {"secondary": b.event_secondary, "limit": lambda cs: cs.rise})
        if b.event_secondary(found.states[0]) > 0.0:
            return found, None
    return None, found.states[0]


def _refine(b: CoupledOvalised, found, ev, dw: float, w_min: float, where: str):
    """``(state, end)``: the coupled branch's snap located from the march's first event
    ``ev``: a secondary bifurcation bisected on coupled states, or the maximum of
    ``lam(w)`` refined by parabolas (:func:`skfsi.coupling.coupled._extremum`).

    Where both fall in the march's last step, the first along the branch is the snap:
    the maximum where the load falls already before the bisected bifurcation (theta 45
    deg, R/h 50, delta 0.7, level 3: the maximum at 0.948 of the fold, the bifurcation
    past it at 0.938)."""
    if ev.name == "secondary":
        best, end = _secondary(b, ev, where)
        lim = found.first("limit")
        if lim is None or lim.index != ev.index:
            return best, end
        # the coupled states up to the bifurcation (the bisection's below it included)
        w0 = found.states[ev.index].w
        pts = found.states[: ev.index + 1] + [s for s in b.path if w0 < s.w <= best.w]
        pts = sorted(pts, key=lambda s: s.w)
        i = max(range(len(pts)), key=lambda k: pts[k].lam)
        if i == len(pts) - 1:  # the load still rises at the bifurcation
            return best, end
        pts = pts[max(0, i - 1) : i + 2]
    else:
        i = ev.index  # lam rose to states[i], fell at states[i + 1]
        pts = found.states[max(0, i - 1) : i + 2]
    span = dw
    if pts[0].lam >= pts[1].lam and pts[0].w - dw <= w_min:
        # the march's first state is the best: look below it, between it and the
        # predictor's start, which a step of dw would pass (theta 45 deg, R/h 50, delta
        # 0.7, level 2: the first state 0.0077 above the start, dw 0.0126; the maximum
        # between them and the second state, at w/R 0.3185)
        span = 0.5 * (pts[0].w - w_min)
    best = _extremum(b.at, list(pts), span, 1.0, refuse_below(w_min), 0.01 * span, where,
                     b.coupled.options.lam_rtol)  # fmt: skip
    return best, "limit point"


def _held(b: CoupledOvalised, cs: CoupledState) -> float | None:
    """The load of the coupled ovalised state at ``cs.w`` with the flow's response to the
    m = n part left out, from ``cs`` (None: the response was not held, or no convergence)."""
    if b.response is None:
        return None
    st, _ = b.branch_states[id(cs)]
    try:
        return b.solve(cs.w, None, None, (st.q, st.lam, cs.traction))[0].lam
    except ConvergenceError:
        return None


def _secondary(b: CoupledOvalised, ev, where: str):
    """``(state, end)``: the secondary bifurcation of the march's event ``ev`` bisected on
    coupled states: the last state before it."""
    tol = Tolerance(
        done=lambda a, c: abs(a.data.lam - c.data.lam) <= SECONDARY_RTOL * abs(a.data.lam)
    )
    root = locate(ev, lambda w, near: b.at(w), b.event_secondary, tol, method="bisect",
                  where=where)  # fmt: skip
    ends = root.bracket or (ev.a, ev.b)
    name = getattr(ev.b.data, "secondary", "?")
    best = next(e.data for e in ends if e.f > 0.0)
    return best, f"secondary bifurcation ({name}; bisected on coupled states)"

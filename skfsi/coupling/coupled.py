r"""The coupled threshold and reset: the extremum of ``lam(w)`` along the coupled path.

The problem at one rim displacement (:class:`CoupledCap`, its fixed point on the
interface traction) is :mod:`skfsi.coupling.problem`'s; here its path is followed in
``w``: :func:`coupled_threshold` finds the maximum (the snap, under flow-rate control),
by the surrogate search (:mod:`skfsi.coupling.surrogate`) or a march and parabolas;
:func:`coupled_minimum` the minimum on the inverted sheet (the reset). The paper's
ramp-and-bisect protocol is :mod:`skfsi.coupling.ramp`'s :func:`ramp_threshold`.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from ..checks import SkfsiWarning
from ..flow import FlowDomain
from ..numerics.continuation import State
from ..numerics.roots import Sample, Vertex, parabolic_maximum
from ..shell.loads import Traction
from ..shell.model import CapModel
from ..shell.snapping import snap
from .problem import (
    CoupledCap,
    CoupledState,
    CouplingError,
    CouplingOptions,
    LipContact,
    _along_tangent,
)
from .ramp import RampResult, ramp_threshold
from .surrogate import _by_surrogate, rest_traction
from .transfer import meridian

__all__ = [
    "CouplingOptions",
    "CouplingError",
    "LipContact",
    "CoupledState",
    "CoupledCap",
    "CoupledExtremum",
    "coupled_threshold",
    "coupled_minimum",
    "keep_thresholds",
    "kept_threshold",
    "RampResult",
    "ramp_threshold",
]


#: The confinement delta = R sin(theta) / Rc from which the march is used: in the gap
#: flow of a shell nearly filling the tube the traction changes so much with the shape
#: that the coupled maximum lies far from the one-way limit point (theta 90 deg, delta
#: 0.95: 25 % below it), beyond the surrogate's interpolation; at delta = 0.95 it fell
#: back to the march on all 5 shells of ``validation/coupling_search.py``.
SURROGATE_DELTA_MAX = 0.9
#: Where a valve's surrogate search starts, relative to the one-way limit point w1 (its
#: coupled maximum lies below it: the window to the lip stiffens the load; the march's
#: start, ``validation/valve_bench.py``).
VALVE_START = 0.85
#: How far below the guide's lowest w the reset's search reaches, in tenths of the
#: guide's extent in w (:func:`coupled_minimum`).
RESET_REACH = 5.0
#: A valve's states stop on the contraction's bound too, as the open tube's (its contraction
#: 4e-3-8e-3; Fig. 1c xi 0.6: 2 solves fewer, Q_cr within 1e-6; ``valve_threshold.py``'s
#: valves within 7e-5 of the residual's).
VALVE_TRUST = True


@dataclass
class CoupledExtremum:
    """The maximum (the threshold) or minimum (the reset) of ``lam(w)`` along the coupled
    path, and the path that found it (dimensionless: ``lam`` in ``dp_b``, ``w`` in R).

    The solver's record, not a threshold type of its own: :func:`skfsi.coupling.predict_threshold`
    turns the maximum into the :class:`~skfsi.coupling.Threshold` (SI) of levels 2 and 3.
    """

    lam: float
    w: float
    state: CoupledState
    path: list[CoupledState]
    one_way_lam: float
    one_way_w: float
    flow_solves: int
    remeshes: int
    min_angle_deg: float
    seconds: float
    flow_seconds: float
    #: the valve: the march met the inner tube's lip before any maximum of lam(w) (the
    #: shell closes the valve without snapping; ``lam``, ``w`` are then the last state
    #: the open valve's mesh takes, within ``GAP_MIN`` + one step of the lip)
    rim_reaches_lip: bool = False
    #: distance (Rc) of the returned state's shell from the inner tube's lip (inf: none)
    lip_gap: float = math.inf
    #: the unloaded cap's traction per unit lam that the one-way limit point came from
    #: (:func:`~skfsi.coupling.surrogate.rest_traction`: the open tube's surrogate's on a
    #: coarser mesh), kept for the harmonic check's path below the march (None: not made)
    rest_traction: Traction | None = None


def _guess(path: list[CoupledState], w: float) -> tuple[np.ndarray, float, Traction]:
    """Predictor at ``w`` from the converged state nearest to it.

    The shape and the load move along that state's own path tangent (the shell's, under
    its converged traction held fixed); the traction, which the tangent does not know,
    is extrapolated linearly through the two nearest states.
    """
    near = sorted(path, key=lambda st: abs(st.w - w))[:2]
    a = near[0]
    q, lam = _along_tangent(a, w)
    if len(near) < 2 or near[1].w == a.w:
        return q, lam, a.traction
    ta, tb = a.traction, near[1].traction
    f = (w - a.w) / (near[1].w - a.w)
    return q, lam, Traction(ta.tn + f * (tb.tn - ta.tn), ta.tt + f * (tb.tt - ta.tt))


def _result(
    problem: CoupledCap,
    best: CoupledState,
    path: list[CoupledState],
    one_way_lam: float,
    one_way_w: float,
    t0: float,
    rim_reaches_lip: bool = False,
    rest_traction: Traction | None = None,
) -> CoupledExtremum:
    """The extremum ``best`` of the coupled ``path`` (sorted in w here) with the costs."""
    path.sort(key=lambda st: st.w)
    domain = getattr(problem, "domain", None)
    gap = math.inf
    if domain is not None and domain.inner is not None:
        gap = domain.lip_gap(meridian(problem.model, best.q, problem.length_scale)[0])
    return CoupledExtremum(
        best.lam,
        best.w,
        best,
        path,
        one_way_lam,
        one_way_w,
        problem.flow_solves,
        problem.remeshes,
        problem.min_angle_deg,
        time.perf_counter() - t0,
        problem.flow_seconds,
        rim_reaches_lip,
        gap,
        rest_traction,
    )


def _extremum(
    at: Callable[[float], CoupledState],
    points: list[CoupledState],
    span: float,
    sign: float,
    refuse: Callable[[float], str | None],
    min_span: float,
    where: str,
    lam_rtol: float,
) -> CoupledState:
    """The maximum (``sign = 1``) or minimum (``-1``) of ``lam(w)`` along the coupled path.

    March from ``points`` in steps of ``span`` (halved where ``at`` fails, down to
    ``min_span``) towards the best state until it has a worse one on each side
    (``refuse(w)``: why not to go to ``w``, or None); then refine by the vertex of the
    parabola through the bracket until the gain it predicts is below ``lam_rtol`` (lam
    is flat there, w need not be). ``at(w)`` is the coupled equilibrium at ``w``.
    """

    def y(st: CoupledState) -> float:
        return sign * st.lam

    kind = "maximum" if sign > 0 else "minimum"
    while True:
        points.sort(key=lambda st: st.w)
        i = max(range(len(points)), key=lambda k: y(points[k]))
        if 0 < i < len(points) - 1:
            break
        if len(points) > 40:
            raise CouplingError(where, f"no {kind} of lam(w) found", points[i].lam)
        w_new = points[-1].w + span if i == len(points) - 1 else points[0].w - span
        why = refuse(w_new)
        if why is not None:
            raise CouplingError(where, why, points[i].lam)
        try:
            points.append(at(w_new))
        except CouplingError:
            span *= 0.5  # past a fold in w, or too large a step for the predictor
            if span < min_span:
                raise

    def evaluate(w: float, near: Sample):
        st = at(w)
        return y(st), st

    def warn(exc: BaseException, v: Vertex, b: Sample) -> None:
        # keep the bracket's best, a converged state, and say what it may miss
        warnings.warn(
            f"{where}: the refinement of the {kind} stopped at w/R = {v.x:.4g} (the "
            f"coupled solve failed: {' '.join(str(exc).split())[:200]}); the result is "
            f"the bracket's best point, which the parabola through the bracket puts "
            f"{100.0 * (v.f - b.f) / abs(b.f):.2g} % from the {kind} (another acceleration "
            "or a looser tol may converge there)",
            SkfsiWarning,
            stacklevel=3,
        )

    bracket = (Sample(p.w, y(p), p) for p in points[i - 1 : i + 2])
    best = parabolic_maximum(
        evaluate, *bracket, rtol=lam_rtol, errors=(CouplingError,), on_error=warn
    )
    return best.data


def coupled_threshold(
    model: CapModel,
    R_over_Rc: float,
    options: CouplingOptions | None = None,
    domain: FlowDomain | None = None,
    *,
    problem: CoupledCap | None = None,
) -> CoupledExtremum:
    """Snapping threshold of the coupled problem: the maximum of ``lam`` over ``w``.

    1. One flow solve on the undeformed cap gives its traction (for the surrogate, the
       valve's too, on a graded mesh :data:`~skfsi.coupling.surrogate.REST_COARSENING`
       times coarser: it only predicts); the shell under that frozen (follower)
       traction gives the one-way limit point ``(w1, lam1)``.
    2. ``options.search = "surrogate"`` (the default; not for delta >=
       :data:`SURROGATE_DELTA_MAX`): the coupled
       equilibria at ``w1`` and ``0.98 w1`` (a valve: :data:`VALVE_START` times those,
       a state placed at the edge of the surrogate's trusted range where it still
       rises there); then, repeatedly, the maximum over ``w`` of
       the shell under the traction interpolated in ``w`` through the converged states
       (quadratic through the three nearest: how the flow follows the shape, which a
       frozen traction misses; shell solves only, within ``0.15 w1`` of the states) is
       where the next coupled equilibrium is converged, from that shell state and
       traction, until the surrogate predicts a gain below ``options.lam_rtol`` over the
       best state. The Fig. 1c shell: 1 (coarse) + 2 + 1 + 1 flow solves
       (``validation/coupling_search.py``). Where a surrogate or a fixed point fails, or
       after :data:`SURROGATE_STATES` states, the march below goes on from the states.
    3. The march (``"march"``, or the fallback): the coupled equilibrium is
       converged at ``w = 0.85 w1`` and then in steps of ``0.15 w1`` up (or down, where
       ``lam`` falls at once) until the best state has a lower one on each side, each
       warm-started along the nearest state's tangent (and the quasi-Newton columns of
       the previous ones); the bracketed maximum is refined by parabolic interpolation
       in ``w`` until the parabola predicts a gain below ``options.lam_rtol``.

    The coupled states (a valve's too, :data:`VALVE_TRUST`; the first from its second
    pass on) end where the contraction measured
    on the earlier passes bounds their traction's error below ``options.tol`` / 10
    (``trust_contraction`` of :meth:`CoupledCap.fixed_point`: a shell solve instead of
    the verifying flow solve; their ``error_bound``), or on their residual.

    In a valve (``domain`` with an inner tube) the march may meet the lip before lam(w)
    has a maximum (the flow mesher refuses a shell within ``GAP_MIN`` of the tube:
    :class:`LipContact`, the step halved down to a hundredth of ``w1``): the valve then
    closes without snapping, and the result says so (``rim_reaches_lip``), its ``lam``
    and ``w`` those of the last state before the lip.

    ``problem``: a :class:`CoupledCap` to use (its flow solver and mesh reused, e.g. by
    the valve's loop); ``model``, ``R_over_Rc``, ``options`` and ``domain`` are then its.
    """
    t0 = time.perf_counter()
    if problem is None:
        options = options or CouplingOptions()
        problem = CoupledCap(model, R_over_Rc, options, domain)
        res = _threshold(problem, model, options, t0)
        if _KEPT is not None:
            _keep((model, float(R_over_Rc), options, problem.domain), res, problem)
        return res
    model, options = problem.model, problem.options
    return _threshold(problem, model, options, t0)


#: Within :func:`keep_thresholds`: the last :data:`KEPT_THRESHOLDS` coupled thresholds
#: computed without a given problem, with their problem, by ``(model, R_over_Rc,
#: options, domain)``: a design meets its valve's threshold again in the valve's loop.
_KEPT: dict | None = None
KEPT_THRESHOLDS = 2


@contextmanager
def keep_thresholds():
    """The scope of :func:`kept_threshold` (nested scopes share the outer one)."""
    global _KEPT
    if _KEPT is not None:
        yield
        return
    _KEPT = {}
    try:
        yield
    finally:
        _KEPT = None


def _keep(key: tuple, res: CoupledExtremum, problem: CoupledCap) -> None:
    _KEPT.pop(key, None)
    _KEPT[key] = (res, problem)
    while len(_KEPT) > KEPT_THRESHOLDS:
        del _KEPT[next(iter(_KEPT))]


def kept_threshold(
    model: CapModel, R_over_Rc: float, options: CouplingOptions, domain: FlowDomain
) -> tuple[CoupledExtremum, CoupledCap] | None:
    """``(threshold, problem)`` of :func:`coupled_threshold` on these inputs within
    :func:`keep_thresholds`, taken out (the problem's solver then goes on from it), or
    None."""
    if _KEPT is None:
        return None
    return _KEPT.pop((model, float(R_over_Rc), options, domain), None)


def _threshold(problem: CoupledCap, model, options, t0: float) -> CoupledExtremum:
    """:func:`coupled_threshold` on a coupled problem (its flow solver reused)."""
    # a valve's coupled maximum lies far below the one-way limit point (0.75 w1 for Fig.
    # 1c, xi = 0.6), beyond the surrogate's reach from w1 (20 flow solves there against
    # the march's 17): its surrogate starts at VALVE_START w1 and steps at the edge of
    # its trusted range (9 solves, Q_cr within 5e-5 of the march's 14, level 3)
    valve = getattr(getattr(problem, "domain", None), "inner", None) is not None
    delta = getattr(problem, "length_scale", 0.0) * math.sin(getattr(model, "theta", 0.0))
    surrogate = options.search == "surrogate" and delta < SURROGATE_DELTA_MAX
    # the surrogate predicts from a coarser mesh's rest traction (a valve's too: its
    # coupled mesh then made at the first state's shape, no remesh to get there)
    T_rest = rest_traction(problem, model, coarse=surrogate)
    trust = VALVE_TRUST or not valve
    one_way = snap(model.loaded(T_rest))
    w1, lam1 = one_way.w_s, one_way.lam_s
    states_1 = one_way.path.states

    path: list[CoupledState] = []

    def at(w: float) -> CoupledState:
        if path:
            q, lam, T = _guess(path, w)
        else:  # the nearest state of the one-way path, moved along its tangent to w
            q, lam = _along_tangent(min(states_1, key=lambda s: abs(s.w - w)), w)
            T = T_rest
        # the states after the first may stop on the contraction's bound (VALVE_TRUST)
        st = problem.solve_at(w, q, lam, T, trust_contraction=trust)
        path.append(st)
        return st

    if surrogate:
        try:
            start = VALVE_START if valve else 1.0
            best = _by_surrogate(problem, at, path, w1, options.lam_rtol, start, valve, trust)
        except CouplingError:  # a fixed point failed, or the valve's lip: march instead
            best = None
        if best is not None:
            return _result(problem, best, path, lam1, w1, t0, rest_traction=T_rest)
        # the march as if alone (its predictors from its own states: the surrogate's,
        # near w1, extrapolate badly where the maximum lies far from it); a valve's
        # surrogate states, placed towards its maximum by the edge steps, are kept (Fig.
        # 1c, gap x0.75: 6 states near it unbracketed; 35 solves anew, 19 kept)
        if not valve:
            path.clear()
    points = list(path)
    # the first state: at 0.85 w1, or (a valve whose lip is nearer) closer to the start
    for f in (0.85, 0.5, 0.25, 0.1):
        if points:
            break
        try:
            points = [at(f * w1)]
        except LipContact:
            if f == 0.1:
                raise
    # 2. bracket: march in w (up, or down if lam falls at once) until the best state
    # has a lower one on each side; 3. refine it by parabolas
    try:
        best = _extremum(
            at,
            points,
            0.15 * w1,
            1.0,
            lambda w: "lam(w) falls from the unloaded state on" if w <= 0.0 else None,
            0.01 * w1,
            "coupled threshold",
            options.lam_rtol,
        )
    except LipContact:
        # lam(w) still rising where the shell meets the lip: the valve closes unsnapped
        best = max(path, key=lambda st: st.w)
        return _result(problem, best, path, lam1, w1, t0, True, T_rest)
    return _result(problem, best, path, lam1, w1, t0, rest_traction=T_rest)


def coupled_minimum(
    model: CapModel,
    R_over_Rc: float,
    guide: list[State],
    seed: State,
    options: CouplingOptions | None = None,
    domain: FlowDomain | None = None,
    *,
    problem: CoupledCap | None = None,
) -> CoupledExtremum:
    """The minimum of ``lam(w)`` on one sheet of the coupled path: the reset.

    The snapped cap's inverted branch starts at its zero-load equilibrium; under a
    reversed flow (Stokes is reversible: the traction of the reversed flow is minus the
    forward one, i.e. ``lam < 0``) the rim moves back and the load reaches a minimum,
    the reverse flow that snaps the cap back. Rim-displacement control cannot get there
    from the snapping maximum (the path folds in ``w`` on the way, and for the shells
    checked it does not connect to the stable inverted branch at all), so the coupled
    march starts on that sheet (no fold in ``w``):

    1. the coupled equilibrium at ``seed.w`` from ``seed`` (a state of a shell path on
       that sheet, e.g. the minimum under a uniform pressure, ``guide`` its states), its
       lam rescaled by the mean normal traction of its shape; where that solve fails,
       from the guide states a quarter, a half and three quarters of the guide away;
    2. steps in ``w`` of a tenth of the guide's ``w`` range, predicted along the
       nearest converged state's tangent, until the lowest state has a higher one on each
       side; a step that fails, or whose state belongs to another sheet (the sign of the
       w-controlled Schur complement changes at each fold), is halved;
    3. parabolic refinement of the minimum until it predicts a gain below
       ``options.lam_rtol``.

    Returns a :class:`CoupledExtremum` whose ``lam`` and ``w`` are the minimum's
    (``one_way_lam``/``one_way_w``: the seed's). Raises :class:`CouplingError` where the
    flow mesher refuses a shape or no minimum is bracketed.

    ``problem``: a :class:`CoupledCap` to use (e.g. the valve's lifted cap, whose flow
    sees the shell's face in the window); ``model``, ``R_over_Rc``, ``options`` and
    ``domain`` are then its.
    """
    t0 = time.perf_counter()
    if problem is None:
        options = options or CouplingOptions()
        problem = CoupledCap(model, R_over_Rc, options, domain)
    else:
        model, options = problem.model, problem.options
    ws = np.array([st.w for st in guide] + [seed.w])
    span = 0.1 * float(ws.max() - ws.min())
    if not span > 0.0:
        raise CouplingError("coupled reset", "the guide has no extent in w", seed.lam)
    first, scale = _reset_start(problem, guide, seed)
    path: list[CoupledState] = [first]
    sheet = first.fold_sign

    def at(w: float) -> CoupledState:
        st = problem.solve_at(w, *_guess(path, w))
        if st.fold_sign != sheet:
            raise CouplingError(
                f"coupled reset at w/R = {w:.5g}", "the state left the sheet of the seed", st.lam
            )
        path.append(st)
        return st

    # the coupled minimum lies off the uniform pressure's by a fraction of the guide:
    # 0.2 of it for the designs near the bistability limit (a short guide: the 120
    # mL/min and theta 25 deg designs of validation/design_valve.py, whose resets
    # 2 spans missed), so the search reaches RESET_REACH spans below it
    w_lo = float(ws.min()) - RESET_REACH * span
    w_hi = float(ws.max()) + 2.0 * span
    best = _extremum(
        at,
        [first],
        span,
        -1.0,
        _within(w_lo, w_hi),
        0.002 * float(ws.max() - ws.min()),
        "coupled reset",
        options.lam_rtol,
    )
    return _result(problem, best, path, seed.lam / scale, seed.w, t0)


def _within(w_lo: float, w_hi: float) -> Callable[[float], str | None]:
    """The reset's refusal of a ``w`` outside ``(w_lo, w_hi)`` (:func:`_extremum`)."""

    def refuse(w: float) -> str | None:
        if w_lo < w < w_hi:
            return None
        return f"no minimum of lam(w) within w/R in [{w_lo:.4g}, {w_hi:.4g}]"

    return refuse


def _reset_start(
    problem: CoupledCap, guide: list[State], seed: State
) -> tuple[CoupledState, float]:
    """The reset's first coupled state and the scale its lam was divided by (the mean
    normal traction of its shape): from the seed, or (where its coupled solve fails) guide
    states on the way from the seed to the guide's far end, a quarter of the guide at a
    time."""
    ordered = sorted(guide, key=lambda st: abs(st.w - seed.w))
    starts = [seed] + [ordered[int(f * (len(ordered) - 1))] for f in (0.25, 0.5, 0.75)]
    for k, start in enumerate(starts):
        T0 = problem.unit_traction(start.q, 0.0)
        scale = abs(float(np.mean(T0.tn)))
        try:
            return problem.solve_at(start.w, start.q, start.lam / scale, T0), scale
        except CouplingError:
            if k == len(starts) - 1 or not guide:
                raise
    raise AssertionError("unreachable: the last start re-raises")

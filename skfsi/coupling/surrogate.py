"""The coupled threshold's surrogate search: the shell under the traction interpolated in
``w`` through the converged coupled states (shell solves only) places the next coupled
state at its maximum (:func:`_by_surrogate`, ``CouplingOptions.search = "surrogate"``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np

from ..checks import ConvergenceError
from ..mesh import GradedSpec
from ..numerics.continuation import State, equilibrium_at_w
from ..numerics.roots import Root, Sample, parabolic_maximum
from ..shell.loads import Traction
from .problem import CoupledCap, CoupledState, CouplingError, _along_tangent

#: Coupled states the surrogate search places before the march takes over.
SURROGATE_STATES = 6
#: The second state's distance below the one-way limit point, relative (the coupled
#: maximum of the Fig. 1c shell is 1.3 % below it at level 3).
SURROGATE_OFFSET = 0.02
#: The unloaded cap's traction for the surrogate's predictor (the one-way limit point
#: and the first state's first pass) on the graded mesh this many times coarser: the
#: Fig. 1c shell's w1 moves by 2e-4 relative at 2x (its lam1 by 2e-3), and that solve
#: costs 0.012 s CPU against 0.094 s on the coupled mesh, whose first mesh and LU are
#: then made at the first coupled state's shape, which every later state moves from.
REST_COARSENING = 2.0
#: The valve's rest traction on the coarser mesh too (its inner tube and cut outlet
#: kept): the Fig. 1c valve (xi 0.6, level 3) 11 -> 10 solves and no remesh, Q_cr
#: within 1e-6 (valve thresholds of ``validation/valve_bench.py``, ``valve_threshold.py``:
#: within 7e-5, the coupling's tol, of the valve's own rest mesh's).
VALVE_COARSE_REST = True


def rest_traction(problem: CoupledCap, model, coarse: bool) -> Traction:
    """The unit traction on ``problem``'s unloaded cap ``model`` (``q = 0``): on its own
    flow mesh, or (``coarse``, a graded mesh: the open tube's, or the valve's with
    :data:`VALVE_COARSE_REST`) on one :data:`REST_COARSENING` times coarser, a problem
    of its own (its solve counted in ``problem.flow_solves`` and
    ``flow_seconds``; where it fails or warns, on ``problem``'s mesh: a predictor's mesh
    outside the validated angles, e.g. the uncut valve's at size 2, 6.3-132 deg, says
    nothing about the result)."""
    q0 = np.zeros(model.ndof)
    domain = getattr(problem, "domain", None)
    allowed = domain is not None and (domain.inner is None or VALVE_COARSE_REST)
    if coarse and allowed and isinstance(domain.spec, GradedSpec):
        spec = replace(domain.spec, size=REST_COARSENING * domain.spec.size)
        options = replace(problem.options, mesh=None)
        rest = CoupledCap(model, problem.length_scale, options, replace(domain, spec=spec))
        try:
            with warnings.catch_warnings(record=True) as said:
                warnings.simplefilter("always")
                T = rest.unit_traction(q0, 0.0)
        except CouplingError:
            said = [None]
        problem.flow_solves += rest.flow_solves
        problem.flow_seconds += rest.flow_seconds
        if not said:
            return T
    return problem.unit_traction(q0, 0.0)


def _interpolated(path: list[CoupledState], w: float, order: int = 3) -> Traction:
    """The traction at ``w`` interpolated in ``w`` (Lagrange) through the ``order``
    converged states nearest to it: how the flow's traction follows the shape along the
    coupled path, which the shell under a frozen traction does not see, to second order."""
    near: list[CoupledState] = []
    for st in sorted(path, key=lambda st: abs(st.w - w)):
        if all(abs(st.w - o.w) > 1e-12 * max(1.0, abs(w)) for o in near):
            near.append(st)
        if len(near) == order:
            break
    tn = np.zeros_like(near[0].traction.tn)
    tt = np.zeros_like(near[0].traction.tt)
    for i, st in enumerate(near):
        c = math.prod((w - o.w) / (st.w - o.w) for j, o in enumerate(near) if j != i)
        tn += c * st.traction.tn
        tt += c * st.traction.tt
    return Traction(tn, tt)


def _surrogate_at(model, path: list[CoupledState], w: float, near) -> tuple[State, Traction] | None:
    """The shell at ``w`` under :func:`_interpolated`'s traction, from the state ``near``
    moved along its tangent, and that traction; None where the shell solve fails."""
    T = _interpolated(path, w)
    q0, lam0 = _along_tangent(near, w)
    try:
        st = equilibrium_at_w(model.loaded(T), q0, lam0, w, f"surrogate at w/R = {w:.5g}")
    except ConvergenceError:
        return None
    return st, T


def _surrogate_maximum(
    model, path: list[CoupledState], h: float, rtol: float, reach: float
) -> Root | None:
    """The maximum over ``w`` of the shell's ``lam`` under :func:`_interpolated`'s traction
    (shell solves only: a surrogate of the coupled ``lam(w)`` that every converged state
    makes exact at its own ``w``), searched from the best state in steps of ``h`` and
    refined by parabolas to a gain below ``rtol``; None where a shell solve fails or no
    maximum is found within 40 steps. The root's data: the shell's state and the traction.

    The interpolation is trusted within ``reach`` of the states: where the surrogate still
    rises there, that edge is returned (a step towards the maximum, not the maximum).
    """
    start = max(path, key=lambda st: st.lam)
    lo = min(st.w for st in path) - reach
    hi = max(st.w for st in path) + reach

    def evaluate(w: float, near: Sample):
        out = _surrogate_at(model, path, w, near.data[0])
        return None if out is None else (out[0].lam, out)

    def sample(w: float, near: Sample) -> Sample | None:
        out = evaluate(w, near)
        return None if out is None else Sample(w, out[0], out[1])

    b = Sample(start.w, start.lam, (start, start.traction))
    a, c = sample(b.x - h, b), sample(b.x + h, b)
    for _ in range(40):
        if a is None or c is None:
            return None
        if b.f >= a.f and b.f >= c.f:
            return parabolic_maximum(evaluate, a, b, c, rtol=rtol)
        if c.f > b.f:
            if c.x >= hi:
                return Root(c, 0, converged=False, note="the trusted range's edge")
            a, b = b, c
            c = sample(min(b.x + h, hi), b)
        else:
            if a.x <= lo:
                return Root(a, 0, converged=False, note="the trusted range's edge")
            b, c = a, b
            a = sample(max(b.x - h, lo), b)
    return None


def _by_surrogate(
    problem: CoupledCap,
    at,
    path: list[CoupledState],
    w1: float,
    rtol: float,
    start: float = 1.0,
    edge_steps: bool = False,
    trust: bool = True,
):
    """The coupled maximum of ``lam(w)`` by surrogates (:func:`_surrogate_maximum`).

    The first two coupled states at ``start`` times the one-way limit point ``w1`` and
    :data:`SURROGATE_OFFSET` below it; each next one at the
    maximum of the surrogate through the states so far, from the surrogate's shell state
    and traction (so its fixed point starts within the interpolation's error), until the
    surrogate predicts a gain over the best state below ``rtol`` (relative) and the best
    state has a converged one on each side (lower: it is the best; where one side has
    none, a state is added there, as far from it as the nearest). Returns the best
    state, or None (the march takes over) after
    :data:`SURROGATE_STATES` states, where a surrogate fails or reaches the edge of its
    trusted range (``edge_steps``: a coupled state there instead, a step towards the
    maximum, as the valve's, whose maximum lies ~0.25 w1 below the one-way limit point),
    or where its maximum is not bracketed by converged states. ``trust``: the states
    stop on the contraction's bound (``trust_contraction`` of
    :meth:`CoupledCap.fixed_point`).
    """
    # two states to start: a surrogate through one alone is the shell under that
    # state's traction frozen, whose limit point is not the coupled one
    at(start * w1)
    at(start * (1.0 - SURROGATE_OFFSET) * w1)
    for _ in range(SURROGATE_STATES - 2):
        best = max(path, key=lambda st: st.lam)
        v = _surrogate_maximum(problem.model, path, 0.02 * w1, 0.01 * rtol, 0.15 * w1)
        if v is None:
            return None
        if v.f - best.lam <= rtol * abs(best.lam):
            # only a maximum bracketed by converged states, as the march's: the
            # surrogate's own maximum may be an artefact of its interpolation far from
            # the states (theta 90 deg, delta 0.95: 45 % below the march's)
            below = [st.w for st in path if st.w < best.w]
            above = [st.w for st in path if st.w > best.w]
            if below and above:
                return best
            # a state on the open side, as far as the nearest on the other (from the
            # surrogate there: one pass where the interpolation holds)
            d = min(abs(x - best.w) for x in below + above)
            w = best.w + (d if not above else -d)
            out = _surrogate_at(problem.model, path, w, best)
            if out is None:
                return None
            st, T = out
            path.append(problem.solve_at(w, st.q, st.lam, T, trust_contraction=trust))
            continue
        if v.note and not edge_steps:  # the trusted range's edge: the march from there
            return None
        st, T = v.data
        path.append(problem.solve_at(v.x, st.q, st.lam, T, trust_contraction=trust))
    return None

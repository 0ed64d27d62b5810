"""The load limit points of a followed path, refined to round-off: in the control
displacement (:func:`limit_point`) or in the arc length (:func:`limit_point_arc`), every
one of a path (:func:`limit_points`), each a root of ``d lam / d v`` found by
:func:`~skfsi.numerics.roots.bracketed_root`.
"""

from __future__ import annotations

import numpy as np

from ..checks import ConvergenceError
from .bordered import _arc_correct, _tangent, arc_tangent
from .equilibrium import Path, Problem, State, dlam_dw, equilibrium_at_w
from .roots import Sample, Tolerance, bracketed_root, hermite_extremum

__all__ = ["limit_point", "limit_point_arc", "limit_points"]


def limit_point_arc(model: Problem, a: State, b: State, tol: float = 1e-10) -> State:
    """Refine the load limit point between consecutive arc-length states ``a`` and ``b``.

    The tangent's load component ``dlam/ds`` changes sign from ``a`` to ``b`` (a
    maximum, or a minimum); its root in the arc length ``h`` measured from ``a`` along
    ``a``'s tangent is found by :func:`~skfsi.numerics.roots.bracketed_root` (Illinois),
    to ``tol`` in ``h``. Unlike :func:`limit_point` this needs no control coordinate
    that varies monotonically across the point.
    """
    n = model.ndof
    t = a.tangent
    x0 = np.append(a.q, a.lam)
    fa, fb = float(t[n]), float(_tangent(model, b.q, b.lam, t)[n])
    if not (fa * fb <= 0 and fa != 0.0):
        raise ValueError("limit_point_arc needs dlam/ds to change sign from a to b")

    def evaluate(h: float, near: Sample):
        x, history = _arc_correct(model, x0, t, h)
        if x is None:
            raise ConvergenceError("limit point (arc length)", "corrector failed", a.lam, history)
        tn = _tangent(model, x[:n], float(x[n]), t)
        return float(tn[n]), State(x[:n], float(x[n]), model.w(x[:n]), "limit point", tangent=tn)

    hb = float(t @ (np.append(b.q, b.lam) - x0))
    root = bracketed_root(
        evaluate,
        Sample(0.0, fa, a),
        Sample(hb, fb, b),
        Tolerance(xtol=tol, ftol=1e-12),
        where="limit point (arc length)",
    )
    return root.data


def limit_point(
    model: Problem, a: State, b: State, dof: int | None = None, tol: float = 1e-8
) -> State:
    """Refine the load maximum (or minimum) between equilibria ``a`` and ``b``.

    The path is parameterised by a control coordinate ``v``: the control displacement
    ``w`` by default, or the dof ``dof`` (any dof that varies monotonically across the
    bracket will do, since ``d lam / d v = 0`` at a load maximum whatever ``v`` is).
    ``d lam / d v`` must change sign from ``a`` to ``b``; ``tol`` is the
    tolerance on ``v`` (the load error is of order ``tol^2``). The first guess is the
    maximum of the cubic Hermite interpolant of ``lam(v)`` through ``a`` and ``b``; then
    :func:`~skfsi.numerics.roots.bracketed_root` (Illinois) on ``d lam / d v``, each
    evaluation one Newton solve at fixed ``v`` from the nearest state, converges
    superlinearly.
    """

    def coord(st: State) -> float:
        return st.w if dof is None else float(st.q[dof])

    def local(st: State) -> State:
        """``st`` with its slope and tangent w.r.t. ``v``, from the converged state."""
        slope, dq = dlam_dw(model, st.q, st.lam, dof)
        return State(st.q, st.lam, st.w, "limit point", slope, dq)

    a, b = local(a), local(b)
    fa, fb = a.slope, b.slope
    va, vb = coord(a), coord(b)
    if not (fa * fb <= 0 and fa != fb and vb != va):
        raise ValueError("limit_point needs d lam / d v to change sign from a to b")
    dv = vb - va
    t = hermite_extremum(a.lam, b.lam, fa, fb, dv)

    def evaluate(v: float, near: Sample):
        st = near.data
        step = v - coord(st)
        guess = (st.q + st.dq_dw * step, st.lam + st.slope * step)
        st = local(equilibrium_at_w(model, *guess, v, "limit point", dof))
        return st.slope, st

    root = bracketed_root(
        evaluate,
        Sample(va, fa, a),
        Sample(vb, fb, b),
        Tolerance(xtol=tol),
        first=va + (t if t is not None else fa / (fa - fb)) * dv,
        where="limit point",
    )
    return root.data


def limit_points(model: Problem, path: Path, direction: float = 1.0) -> list[tuple[int, State]]:
    """Every load limit point (maximum or minimum) between the states of ``path``, refined.

    A limit point lies between consecutive states whose ``d lam / d s`` differ in sign
    (the step controls of :func:`displacement_control` and :func:`arc_length` see to
    it that no step holds two). ``direction`` is the sign of the ``w`` increments of
    the displacement-controlled part. Between two displacement-controlled states the
    point is refined in ``w`` (:func:`limit_point`), else, or where ``w`` folds close
    by and the ``w``-controlled problem is ill-posed, in the arc length
    (:func:`limit_point_arc`). Returns ``(i, state)`` pairs, the point lying between
    ``path.states[i]`` and ``path.states[i + 1]``; each state's ``method`` is "maximum"
    or "minimum".
    """
    st = path.states
    rise = [float(arc_tangent(s, direction)[-1]) for s in st]
    found = []
    for i in range(len(st) - 1):
        if not (rise[i] * rise[i + 1] <= 0.0 and rise[i] != 0.0):
            continue
        a, b = st[i], st[i + 1]
        lim = None
        if a.tangent is None and b.tangent is None:
            try:
                lim = limit_point(model, a, b)
            except (ConvergenceError, ValueError):
                lim = None  # a fold in w next to the maximum: w-control is ill-posed
        if lim is None:
            a_arc = State(a.q, a.lam, a.w, a.method, tangent=arc_tangent(a, direction))
            lim = limit_point_arc(model, a_arc, b)
        lim.method = "maximum" if rise[i] > 0 else "minimum"
        found.append((i, lim))
    return found

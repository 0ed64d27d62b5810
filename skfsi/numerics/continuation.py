"""Equilibrium paths of a discretised :class:`Problem` such as :class:`~skfsi.shell.model.CapModel`.

Three ways to follow ``r(q, lam) = 0``:

* :func:`load_control` increments ``lam`` and solves by Newton. It cannot pass a
  limit point (the tangent is singular there and no equilibrium exists beyond it);
  it detects this and raises :class:`~skfsi.checks.ConvergenceError`.
* :func:`displacement_control` prescribes the control displacement ``w`` (the rim's
  axial displacement, the paper's method) and solves for ``q`` and ``lam``. It passes
  load maxima but fails where the path folds back in ``w``.
* :func:`arc_length` (pseudo-arclength, Riks/Keller) prescribes the distance along
  the path and passes both kinds of fold.

:func:`follow` combines them (displacement control, handing over to arc length where
it fails). Neither step control jumps a limit point unseen: a maximum or minimum of
the load inside a step shows as a sign change of ``d lam / d s`` between its ends, and
a step that might hide a pair of them (a wrinkle) is bisected. :func:`limit_points`
then refines every one (:func:`limit_point` in ``w``, :func:`limit_point_arc` in the
arc length) to round-off.

The functions use only the members of :class:`Problem`: they solve with its tangent
through ``solve`` and ask its ``algebra`` (:mod:`~skfsi.numerics.algebra`) for a pinned
copy, a row, a column, a shift or a dense view of it. The storage is the problem's: the
axisymmetric shell's tangent is banded (:data:`skfsi.shell.banded.ALGEBRA`), a
multi-harmonic shell's sparse (:data:`~skfsi.numerics.algebra.SPARSE`). The limit
points are roots of ``d lam / d v`` found by :func:`~skfsi.numerics.roots.bracketed_root`.

The pieces live in modules of their own, re-exported here: the problem's protocol, its
states and the solves at a fixed load or displacement in
:mod:`~skfsi.numerics.equilibrium`, the bordered system of the arc length (tangents,
corrector) in :mod:`~skfsi.numerics.bordered`, the limit points' refinement in
:mod:`~skfsi.numerics.limit_points`; the step controls that follow a path are here.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..checks import ConvergenceError
from .bordered import (
    MAX_TURN,
    MAX_TURN_ANGLE,
    _arc_correct,
    _tangent,
    arc_tangent,  # noqa: F401  (re-exported: callers import it from here)
)
from .equilibrium import (
    Path,
    Problem,
    State,
    _dc_step,
    dlam_dw,  # noqa: F401  (re-exported: callers import it from here)
    equilibrium_at_w,
    load_control,
    min_eigenvalue,
    minimize,
    newton,
    newton_to_load,
)
from .limit_points import limit_point, limit_point_arc, limit_points
from .roots import hermite_extremum

__all__ = [
    "Problem",
    "State",
    "Path",
    "newton",
    "newton_to_load",
    "minimize",
    "load_control",
    "displacement_control",
    "arc_length",
    "follow",
    "limit_point",
    "limit_point_arc",
    "limit_points",
    "min_eigenvalue",
]


#: A step is not shortened below this fraction of the nominal one to resolve a wrinkle
#: the Hermite test suspects: at that size the interpolant is accurate to ~1e-12 of the
#: step's load change, so an extremum it still shows is a true (degenerate) one.
WRINKLE_STEP = 1e-3


def _jumped_wrinkle(f0: float, f1: float, d0: float, d1: float, h: float) -> bool:
    """Do the end slopes agree in sign while the interpolant between them does not rise?"""
    return d0 * d1 > 0.0 and hermite_extremum(f0, f1, d0, d1, h) is not None


def _turn(a: State, b: State) -> float:
    """Cosine of the largest angle between the chord from ``a`` to ``b`` and their tangents."""
    chord = np.append(b.q - a.q, b.lam - a.lam)
    norm = np.linalg.norm(chord)
    if norm == 0.0:
        return 1.0
    chord /= norm
    cos = 1.0
    for st in (a, b):
        t = np.append(st.dq_dw, st.slope) * np.sign(b.w - a.w)
        cos = min(cos, float(chord @ t / np.linalg.norm(t)))
    return cos


def _growth(cos_turn: float) -> float:
    """Factor for the next step after one whose chord turned by ``acos(cos_turn)``.

    The turn grows about linearly with the step on a smooth path: aim at 70 % of
    ``MAX_TURN`` so that the next step is rarely refused, and grow by at most 1.5.
    """
    turn = math.acos(min(1.0, max(-1.0, cos_turn)))
    return min(1.5, 0.7 * MAX_TURN_ANGLE / max(turn, 1e-12))


def _predict(states: list[State], step: float) -> tuple[np.ndarray, float]:
    """Predictor for the next w-step: tangent plus the curvature seen from the previous point.

    With the current state's tangent and the previous state, the quadratic through both
    (matching the tangent) extrapolates with an error O(step^3) instead of O(step^2),
    which saves Newton iterations on the curved approach to the limit point.
    """
    cur = states[-1]
    q = cur.q + cur.dq_dw * step
    lam = cur.lam + cur.slope * step
    if len(states) > 1 and abs(step) <= 2.0 * abs(cur.w - states[-2].w):
        prev = states[-2]
        back = prev.w - cur.w
        a_q = (prev.q - cur.q - cur.dq_dw * back) / back**2
        a_l = (prev.lam - cur.lam - cur.slope * back) / back**2
        q = q + a_q * step**2
        lam = lam + a_l * step**2
    return q, lam


def displacement_control(
    model: Problem,
    w_end: float,
    steps: int = 24,
    start: State | None = None,
    min_step: float | None = None,
    stop_after_max: bool = False,
    stop: Callable[[list[State]], bool] | None = None,
) -> tuple[Path, bool]:
    """Follow the path by increments of ``w`` from ``start`` (default: undeformed) to ``w_end``.

    The step adapts (halves on failure, grows after easy steps). Returns the path and
    whether ``w_end`` was reached; it stops early where the path folds back in ``w``
    (Newton fails at the smallest step, or the load jumps), with ``stop_after_max`` at
    the first point past a load maximum, or where ``stop(states)`` is true.

    No step jumps a limit point unseen: a load maximum or minimum inside a step shows as
    a sign change of ``d lam / d w`` between its ends (:func:`limit_points` refines it),
    and a step whose ends agree in sign but whose cubic Hermite interpolant of
    ``lam(w)`` has an extremum (a pair of limit points, a wrinkle, may lie inside) is
    halved, down to ``WRINKLE_STEP`` of the nominal step.
    """
    if start is None or start.dq_dw is None or not np.isfinite(start.fold_sign):
        q = np.zeros(model.ndof) if start is None else start.q
        lam = 0.0 if start is None else start.lam
        _, _, dq, slope, _, den = _dc_step(model, q, lam)
        start = State(q, lam, model.w(q), "displacement", slope, dq, np.sign(den))
    path = Path([start])
    cur = start
    dw = (w_end - cur.w) / steps
    if cur.slope > 0:
        # lam is in units of dp_b, so limit loads are O(0.1-1): a first step that
        # raises lam by ~0.03 keeps a stiff start (a shallow clamped cap) from
        # jumping over its limit point; the step then grows.
        dw = np.sign(dw) * min(abs(dw), 0.03 / cur.slope)
    min_step = abs(dw) * 1e-4 if min_step is None else min_step
    wrinkle_step = WRINKLE_STEP * abs(w_end - start.w) / steps
    k = 0
    while (w_end - cur.w) * np.sign(dw) > 1e-14:
        k += 1
        step = dw if abs(dw) < abs(w_end - cur.w) else w_end - cur.w
        q_pred, lam_pred = _predict(path.states, step)
        try:
            new = equilibrium_at_w(
                model,
                q_pred,
                lam_pred,
                cur.w + step,
                f"displacement control, step {k}, w = {cur.w + step:.6g}",
            )
            # On one smooth piece of path the chord of a step is nearly parallel to the
            # tangents at both its ends; a corrector that jumped to another part of the
            # path (across folds in w) is not. Refuse such a step and retry shorter.
            cos_turn = _turn(cur, new)
            if cos_turn < MAX_TURN and abs(dw) > min_step:
                raise ConvergenceError("displacement control", "jump between branches", new.lam)
            if new.fold_sign != cur.fold_sign:
                raise ConvergenceError("displacement control", "fold in w", new.lam)
            if abs(step) > wrinkle_step and _jumped_wrinkle(
                cur.lam, new.lam, cur.slope, new.slope, step
            ):
                raise ConvergenceError("displacement control", "wrinkle inside the step", new.lam)
        except ConvergenceError:
            dw *= 0.5
            if abs(dw) < min_step:
                return path, False
            continue
        model.check_physical(new.q, f"displacement control, step {k}", new.lam)
        lam_max = max(abs(new.lam), *(abs(st.lam) for st in path.states))
        if new.slope < 0 and abs(new.slope) * abs(w_end - start.w) > 20.0 * max(lam_max, 1e-3):
            # the tangent turns vertical: a fold in w is ahead, where this method fails
            return path, False
        path.append(new)
        cur = new
        if stop_after_max and path.states[-2].slope > 0 >= new.slope:
            return path, False
        if stop is not None and stop(path.states):
            return path, False
        dw = min(abs(dw) * _growth(cos_turn), abs(w_end - start.w) / steps * 2) * np.sign(dw)
    return path, True


def arc_length(
    model: Problem,
    start: State,
    ds: float,
    steps: int,
    direction: tuple[np.ndarray, float] | None = None,
    stop=None,
    ds_max: float | None = None,
) -> Path:
    """Pseudo-arclength continuation from ``start`` with step ``ds`` (in R and lam units).

    ``direction`` is a previous tangent ``(dq, dlam)`` that fixes the orientation;
    ``stop(state)`` may end the path early. A step is halved when Newton fails, when
    the tangent turns by more than 20 degrees across it, or when the ends agree in the
    sign of ``d lam / d s`` (or of ``d w / d s``) but the cubic Hermite interpolant of
    ``lam(s)`` (or ``w(s)``) between them has an extremum (a wrinkle, or a fold and its
    return, may lie inside; down to ``WRINKLE_STEP`` of ``ds``); it grows again after
    easy steps, up to ``ds_max`` (default ``ds``). A sign change between the ends is a
    limit point (or a fold in ``w``) inside the step, which :func:`limit_points` refines.

    A problem whose ``chord`` attribute is true (its tangent costs several residuals) is
    corrected by chord iterations on the predictor's tangent
    (:func:`~skfsi.numerics.bordered._arc_correct`).
    """
    n = model.ndof
    q, lam = start.q.copy(), start.lam
    path = Path([State(q, lam, model.w(q), "arc length")])
    if direction is None:
        _, g, K = model.evaluate(q, lam)
        t = np.append(model.solve(K, g), 1.0)
    else:
        t = np.append(direction[0], direction[1])
    chord = bool(getattr(model, "chord", False))
    t = _tangent(model, q, lam, t / np.linalg.norm(t))
    path.states[0].tangent = t
    h = ds
    k = 0
    while k < steps:
        x0 = np.append(q, lam)
        x, history = _arc_correct(model, x0, t, h, chord)
        ok = x is not None
        t_new = _tangent(model, x[:n], float(x[n]), t) if ok else None
        if ok and h > WRINKLE_STEP * ds:
            w0, w1 = model.w(q), model.w(x[:n])
            # w is linear in q, so w(t) is d w / d s
            ok = not _jumped_wrinkle(lam, float(x[n]), t[n], t_new[n], h) and not (
                _jumped_wrinkle(w0, w1, model.w(t[:n]), model.w(t_new[:n]), h)
            )
        if not ok or t_new @ t < MAX_TURN:
            h *= 0.5
            if h < ds * 1e-5:
                raise ConvergenceError(
                    f"arc length, step {k + 1}", "step size underflow", lam, history
                )
            continue
        k += 1
        q, lam, t = x[:n], float(x[n]), t_new
        st = State(q, lam, model.w(q), "arc length", tangent=t)
        path.append(st)
        if stop is not None and stop(st):
            break
        h = min(h * 1.3, ds if ds_max is None else ds_max)
    return path


def follow(
    model: Problem, w_end: float, steps: int = 24, arc_steps: int = 200, ds: float | None = None
) -> Path:
    """Displacement control to ``w_end``, handing over to arc length where it fails."""
    path, done = displacement_control(model, w_end, steps)
    if done:
        return path
    last = path.states[-1]
    prev = path.states[-2] if len(path.states) > 1 else None
    direction = None
    if prev is not None:
        direction = (last.q - prev.q, last.lam - prev.lam)
    ds = ds if ds is not None else abs(w_end) / steps
    tail = arc_length(model, last, ds, arc_steps, direction, stop=lambda s: s.w >= w_end)
    path.states.extend(tail.states[1:])
    return path

r"""Scalar roots and extrema: one stopping rule, one place for the fallbacks.

Every root skfsi looks for is of a function whose evaluation is a solve: an equilibrium at
a prescribed control coordinate, a coupled threshold at a flow rate, a sealed state at a
load. So the functions here

* evaluate ``f`` through ``evaluate(x, near)``, where ``near`` is the :class:`Sample`
  nearest to ``x`` found so far: its ``data`` (the equilibrium) is the start of the next
  solve, which is what makes each evaluation cheap;
* keep what each evaluation produced (:attr:`Sample.data`), so that the caller gets the
  equilibrium at the root, not only its coordinate;
* stop by one rule (:class:`Tolerance`): the bracket or the step shorter than ``xtol``,
  or ``|f| <= ftol``, or the caller's own test ``done(a, b)`` on the bracket;
* and take their fallbacks as arguments: an evaluation that returns ``None`` (an
  inadmissible point) is replaced by a bisection step, an evaluation that raises one of
  ``errors`` is handed to ``on_error``, which may return an answer (an interpolated
  root, say) or raise.

:func:`bracketed_root` is the Illinois variant of regula falsi [Dowell & Jarratt 1971],
or bisection; :func:`secant` is the unbracketed secant for a root known to be close;
:func:`parabola_vertex` and :func:`hermite_extremum` locate an extremum from three
samples or from two samples with their slopes.

Why not :func:`scipy.optimize.brentq`: it cannot hand the nearest state to an evaluation,
return the data of the root, or step around an inadmissible point; each of skfsi's
callers needs one of these.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from ..checks import ConvergenceError

__all__ = [
    "Root",
    "Sample",
    "Tolerance",
    "Vertex",
    "bracketed_root",
    "hermite_extremum",
    "parabola_vertex",
    "parabolic_maximum",
    "secant",
]


@dataclass(frozen=True)
class Sample:
    """One evaluation: the coordinate ``x``, the value ``f`` and what came with it.

    ``data`` is whatever the evaluation produced besides ``f`` (an equilibrium, a
    coupled state); the next evaluation nearby starts from it.
    """

    x: float
    f: float
    data: Any = None


@dataclass(frozen=True)
class Root:
    """A root found: the :class:`Sample` there and how it was found.

    ``converged`` is false only where a fallback (``on_error``) answered instead of an
    evaluation; ``evaluations`` counts the calls of ``evaluate``; ``bracket`` is the last
    bracket of a bracketed search, ``(a, b)`` with ``f(a) f(b) <= 0``.
    """

    sample: Sample
    evaluations: int
    converged: bool = True
    note: str = ""
    bracket: tuple[Sample, Sample] | None = None

    @property
    def x(self) -> float:
        return self.sample.x

    @property
    def f(self) -> float:
        return self.sample.f

    @property
    def data(self) -> Any:
        return self.sample.data


@dataclass(frozen=True)
class Tolerance:
    """The stopping rule of every root search.

    Stop once the bracket (or, for :func:`secant`, the last step) is shorter than
    ``xtol``, once ``|f| <= ftol``, or once ``done(a, b)`` holds for the bracket's ends
    ``a``, ``b`` (a test on the caller's own quantity, e.g. the load across the bracket).
    ``max_iter`` evaluations at most; beyond, :class:`~skfsi.checks.ConvergenceError`.
    """

    xtol: float = 0.0
    ftol: float = 0.0
    max_iter: int = 60
    done: Callable[[Sample, Sample], bool] | None = None

    def met(self, a: Sample, b: Sample, last: Sample | None = None) -> bool:
        if abs(b.x - a.x) <= self.xtol:
            return True
        if last is not None and abs(last.f) <= self.ftol:
            return True
        return self.done is not None and self.done(a, b)


Evaluate = Callable[[float, Sample], "tuple[float, Any] | float | None"]


def _call(evaluate: Evaluate, x: float, near: Sample) -> Sample | None:
    out = evaluate(x, near)
    if out is None:
        return None
    if isinstance(out, tuple):
        f, data = out
    else:
        f, data = out, None
    return Sample(float(x), float(f), data)


def _nearest(x: float, *samples: Sample) -> Sample:
    return min(samples, key=lambda s: abs(s.x - x))


def bracketed_root(
    evaluate: Evaluate,
    a: Sample,
    b: Sample,
    tol: Tolerance,
    *,
    method: str = "illinois",
    first: float | None = None,
    errors: tuple[type[BaseException], ...] = (),
    on_error: Callable[[Sample, Sample, BaseException], Root] | None = None,
    where: str = "root",
) -> Root:
    r"""The root of ``f`` between ``a`` and ``b`` (``f(a) f(b) <= 0``).

    Parameters
    ----------
    evaluate
        ``evaluate(x, near) -> (f, data)`` (or ``f``, or ``None`` where ``x`` is
        inadmissible: a bisection step is taken instead); ``near`` is the sample nearest
        to ``x`` so far.
    a, b
        The bracket's ends, evaluated.
    tol
        The stopping rule (:class:`Tolerance`); it is tested before each evaluation and
        after it.
    method
        ``"illinois"`` (regula falsi, the retained end's value halved when the same end
        is kept twice: superlinear, order ~1.44) or ``"bisect"``.
    first
        The first point to evaluate, if the caller knows a better one than the secant
        (e.g. the extremum of a Hermite interpolant).
    errors, on_error
        An evaluation raising one of ``errors`` ends the search with
        ``on_error(a, b, exc)`` (the bracket so far); without ``on_error`` it propagates.
    where
        Named in the error raised when ``max_iter`` evaluations do not converge.

    Returns
    -------
    Root
        The last sample evaluated: the bracket's end nearest the root (the search
        stops once the bracket is small enough).

    Raises
    ------
    ValueError
        If ``f(a)`` and ``f(b)`` have the same sign.
    ConvergenceError
        If ``tol.max_iter`` evaluations do not meet ``tol``.
    """
    at_end = _checked_bracket(method, a, b, where)
    if at_end is not None:
        return at_end
    fa, fb = a.f, b.f  # the Illinois weights: the ends' values, halved when kept twice
    side = 0
    last = b
    x = first
    for k in range(tol.max_iter):
        if k > 0 and tol.met(a, b, last):
            return Root(last, k, bracket=(a, b))
        if x is None and method == "bisect":
            x = 0.5 * (a.x + b.x)
        elif x is None:
            x = (a.x * fb - b.x * fa) / (fb - fa)
            if abs(x - last.x) <= tol.xtol:  # the next step would be below the tolerance
                return Root(last, k, bracket=(a, b))
        try:
            s = _admissible(evaluate, x, a, b, last, where)
        except errors as exc:
            if on_error is None:
                raise
            return replace(on_error(a, b, exc), evaluations=k + 1, converged=False)
        last, x = s, None
        if s.f == 0.0 or abs(s.f) <= tol.ftol:
            return Root(s, k + 1, bracket=(a, b))
        a, b, fa, fb, side = _illinois(s, a, b, fa, fb, side)
    return _out_of_evaluations(tol, a, b, last, where)


def _out_of_evaluations(tol: Tolerance, a: Sample, b: Sample, last: Sample, where: str) -> Root:
    """:func:`bracketed_root` after ``tol.max_iter`` evaluations: the last sample if the
    bracket meets ``tol`` now, else a :class:`~skfsi.checks.ConvergenceError`."""
    if tol.met(a, b, last):
        return Root(last, tol.max_iter, bracket=(a, b))
    raise ConvergenceError(
        where,
        f"no convergence in {tol.max_iter} evaluations (bracket {a.x:.6g} to {b.x:.6g})",
    )


def _checked_bracket(method: str, a: Sample, b: Sample, where: str) -> Root | None:
    """:func:`bracketed_root`'s arguments checked; the root if an end is one (else None)."""
    if method not in ("illinois", "bisect"):
        raise ValueError(f"method = {method!r} is not one of 'illinois', 'bisect'")
    if a.f * b.f > 0.0:
        raise ValueError(f"{where}: f does not change sign from x = {a.x:.6g} to {b.x:.6g}")
    for end in (a, b):
        if end.f == 0.0:
            return Root(end, 0, bracket=(a, b))
    return None


def _admissible(evaluate: Evaluate, x: float, a: Sample, b: Sample, last: Sample, where: str):
    """The sample at ``x``, or at the bracket's midpoint where ``x`` is inadmissible."""
    s = _call(evaluate, x, _nearest(x, a, b, last))
    if s is None:  # inadmissible: bisect instead
        x = 0.5 * (a.x + b.x)
        s = _call(evaluate, x, _nearest(x, a, b, last))
        if s is None:
            raise ConvergenceError(where, f"no admissible point between {a.x:.6g} and {b.x:.6g}")
    return s


def _illinois(s: Sample, a: Sample, b: Sample, fa: float, fb: float, side: int):
    """The bracket ``(a, b)`` with ``s`` in place of the end of its sign, and the Illinois
    weights ``fa``, ``fb``: the kept end's halved when the same end is kept twice."""
    if (s.f > 0.0) == (a.f > 0.0):
        return s, b, s.f, fb * 0.5 if side == 1 else fb, 1
    return a, s, fa * 0.5 if side == -1 else fa, s.f, -1


def secant(
    evaluate: Evaluate,
    a: Sample,
    b: Sample,
    tol: Tolerance,
    *,
    lo: float = -math.inf,
    hi: float = math.inf,
    where: str = "root",
) -> Root:
    """The root of ``f`` near ``a`` and ``b`` by secant steps, without a bracket.

    For a root known to be close (an extrapolated lift-off, a confirmed design): each
    step is clipped to ``[lo, hi]``. Stops as :class:`Tolerance` says (``xtol`` on the
    last step); raises :class:`~skfsi.checks.ConvergenceError` where two samples have
    equal values (no secant) or ``max_iter`` steps do not converge.
    """
    for k in range(tol.max_iter):
        if b.f == a.f:
            raise ConvergenceError(where, f"equal values at x = {a.x:.6g} and {b.x:.6g}")
        x = min(hi, max(lo, b.x - b.f * (b.x - a.x) / (b.f - a.f)))
        s = _call(evaluate, x, _nearest(x, a, b))
        if s is None:
            raise ConvergenceError(where, f"inadmissible point x = {x:.6g}")
        if abs(s.f) <= tol.ftol or abs(s.x - b.x) <= tol.xtol or (tol.done and tol.done(b, s)):
            return Root(s, k + 1)
        a, b = b, s
    raise ConvergenceError(
        where, f"no convergence in {tol.max_iter} secant steps (last x = {b.x:.6g})"
    )


@dataclass(frozen=True)
class Vertex:
    """The vertex of the parabola through three samples: ``x``, its value ``f``."""

    x: float
    f: float
    curvature: float = field(default=math.nan)


def parabola_vertex(s0: Sample, s1: Sample, s2: Sample) -> Vertex | None:
    """The vertex of the parabola through three samples (distinct ``x``), or None if straight.

    ``curvature`` is the parabola's second derivative: negative at a maximum.
    """
    (x0, f0), (x1, f1), (x2, f2) = ((s.x, s.f) for s in (s0, s1, s2))
    d01 = (f1 - f0) / (x1 - x0)
    d12 = (f2 - f1) / (x2 - x1)
    c = (d12 - d01) / (x2 - x0)  # half the second derivative
    if c == 0.0:
        return None
    x = 0.5 * (x0 + x1) - d01 / (2.0 * c)
    f = f0 + d01 * (x - x0) + c * (x - x0) * (x - x1)  # Newton's form
    return Vertex(float(x), float(f), 2.0 * c)


def parabolic_maximum(
    evaluate: Evaluate,
    a: Sample,
    b: Sample,
    c: Sample,
    *,
    rtol: float,
    xrtol: float = 1e-12,
    max_iter: int = 20,
    errors: tuple[type[BaseException], ...] = (),
    on_error: Callable[[BaseException, Vertex, Sample], None] | None = None,
) -> Root:
    """Refine the maximum of ``f`` bracketed by ``a.x < b.x < c.x``, ``f(b)`` the largest.

    Successive parabolic interpolation: evaluate at the vertex of the parabola through
    the three best samples, keep the best three around the maximum, and stop where the
    parabola is not concave, where the gain it predicts over ``f(b)`` is at most ``rtol
    |f(b)|`` (``f`` is flat at a maximum; ``x`` need not be resolved as finely), where
    the vertex leaves the bracket, or where it is within ``xrtol |b.x|`` of ``b``.
    An evaluation raising one of ``errors`` ends the refinement: ``on_error(exc, v, b)``
    is told (the vertex it failed at and the best sample, e.g. to warn what the answer
    may miss) and the best sample so far returned.
    Returns the best sample of the bracket.
    """
    evaluations = 0
    for _ in range(max_iter):
        v = parabola_vertex(a, b, c)
        if v is None or not v.curvature < 0.0:
            break
        gain = v.f - b.f
        if gain <= rtol * abs(b.f) or not (a.x < v.x < c.x) or abs(v.x - b.x) <= xrtol * abs(b.x):
            break
        evaluations += 1
        try:
            s = _call(evaluate, v.x, _nearest(v.x, a, b, c))
        except errors as exc:
            if on_error is not None:
                on_error(exc, v, b)
            break
        if s is None:
            break
        if s.f > b.f:
            a, b, c = (b, s, c) if s.x > b.x else (a, s, b)
        elif s.x > b.x:
            c = s
        else:
            a = s
    return Root(max((a, b, c), key=lambda t: t.f), evaluations)


def hermite_extremum(f0: float, f1: float, d0: float, d1: float, h: float) -> float | None:
    """First interior extremum of the cubic Hermite interpolant, as a fraction of the step.

    The interpolant matches ``f0, f1`` and the derivatives ``d0, d1`` at the ends of an
    interval of length ``h``. Returns ``t`` in (0, 1) where its derivative changes sign,
    or None if it is monotone. Where ``d0`` and ``d1`` have the same sign, an extremum
    means that the chord disagrees with the tangents: the step may have jumped a pair of
    limit points (a wrinkle).
    """
    c1, c2 = d0 * h, d1 * h
    qa = 3.0 * (c1 + c2) - 6.0 * (f1 - f0)  # f' h = qa t^2 + qb t + c1
    qb = 6.0 * (f1 - f0) - 4.0 * c1 - 2.0 * c2
    if abs(qa) <= 1e-14 * (abs(qb) + abs(c1)):
        roots = [-c1 / qb] if qb != 0.0 else []
    else:
        disc = qb * qb - 4.0 * qa * c1
        if disc <= 0.0:  # a double root is a touch, not a sign change
            return None
        sq = math.sqrt(disc)
        roots = sorted(((-qb - sq) / (2.0 * qa), (-qb + sq) / (2.0 * qa)))
    inside = [t for t in roots if 0.0 < t < 1.0]
    return inside[0] if inside else None

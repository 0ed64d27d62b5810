"""Step 2 of a design: the confirming level's correction of level 1's solution, then the
check of the designed shell along the path it takes, and its correction there.

Both corrections are secant steps in ``(ln p, ln Q_cr)`` (:func:`skfsi.numerics.secant`)
from a first step along a known slope, each step clipped to the free parameter's
admissible range, until ``Q_cr`` is within ``spec.rtol`` of the target:

1. on the axisymmetric fold at the confirming level (cheap: a coupled path), from level
   1's solution and slope;
2. unless ``spec.axisymmetric``, on the snap along the path the shell takes
   (:func:`skfsi.coupling.predict_threshold` with ``axisymmetric=False``: the path's
   harmonic check and, where a wave number crosses first, the ovalised branch to its
   snap). Its first evaluation is the check of step 1's shell: where the shell stays
   axisymmetric (``snap_n`` 0) the snap is the fold and nothing more is done. Where it
   ovalises and snaps earlier, the first step assumes the ratio of the snap to the fold
   unchanged (the fold's slope, from step 1's last two evaluations), and secant steps on
   the snap itself follow.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from ..checks import ConvergenceError
from ..limits import DESIGN_ACCEPT, DESIGN_EVALUATIONS_MAX, HARMONIC_MODES
from ..numerics import Sample, Tolerance, secant
from .evaluate import _q_level
from .geometry import _binding, _describe, _Free, _stiffer, _violations
from .spec import DesignSpec


def _confirm(spec: DesignSpec, free: _Free, p1: float, slope: float, options, bar=None):
    """The confirming level's design from level 1's ``p1`` and slope ``d ln Q / d ln p``
    (module docstring). Returns ``(p, threshold, history)``: the designed free parameter,
    its threshold at the confirming level (the fold, or along the real path) and every
    evaluation (the free parameter, its ``Q_cr_ml_min``, and along the real path its
    ``snap_n`` and ``axisymmetric_Q_cr_ml_min``). ``ValueError`` if the end of the
    admissible range still misses the target, :class:`ConvergenceError` if the best
    evaluation misses it by more than ``DESIGN_ACCEPT``."""
    history: list[dict] = []
    # the fold's own harmonic check where the design reports it from the fold (level 1,
    # level 3; level 2's check is at level 3): along the real path it is part of the snap
    modes = HARMONIC_MODES if spec.axisymmetric and spec.level in (1, 3) else None
    fold = _evaluator(spec, free, options, history, bar, modes=modes)
    if spec.level == 1:  # level 1's solution is the design on the fold
        p, th = p1, fold(p1)
    else:
        p, th, slope = _correct(spec, free, fold, p1, slope, f"level {spec.level}")
    if spec.axisymmetric:
        return p, th, history
    real = _evaluator(spec, free, options, history, bar, real=True)
    where = f"level {spec.level} along the path the shell takes"
    p, th, _ = _correct(spec, free, real, p, slope, where)
    return p, th, history


def _evaluator(
    spec: DesignSpec, free: _Free, options, history: list, bar, modes=None, real: bool = False
) -> Callable[[float], object]:
    """``run(p)``: the threshold of the candidate ``p`` at the confirming level (the fold,
    or with ``real`` the snap along the path the shell takes), appended to ``history``;
    ``ValueError`` where the candidate breaks a constraint."""
    what = "the real path" if real else "the fold"

    def run(p: float):
        R, h, theta = free.shape(p)
        bad = _violations(spec, R, h, theta)
        if bad:
            raise ValueError(
                f"Q = {spec.Q_ml_min:.6g} mL/min is infeasible at level {spec.level}: the "
                f"shell that would hold it ({_describe(spec, free.name, p)}) breaks "
                f"{'; '.join(bad)}"
            )
        if bar is not None:
            bar.note(f"level {spec.level}, {what}: evaluation {len(history) + 1}")
        valve = spec.in_valve if spec.level >= 2 else False
        th = _q_level(spec, R, h, theta, spec.level, options, modes, valve, real=real)
        row = {free.name: p, "Q_cr_ml_min": th.Q_cr_ml_min}
        if real:
            fold = th.axisymmetric_Q_cr_ml_min
            row.update(
                snap_n=th.snap_n, axisymmetric_Q_cr_ml_min=None if fold is None else float(fold)
            )
        history.append(row)
        return th

    return run


def _correct(spec: DesignSpec, free: _Free, run, p1: float, slope: float, where: str):
    """Secant steps in ``(ln p, ln Q_cr)`` on ``run(p).Q_cr`` from ``p1``, the first along
    ``slope``, until within ``spec.rtol`` of the target (at most ``DESIGN_EVALUATIONS_MAX``
    evaluations). Returns ``(p, threshold, slope)``: the best evaluation and the slope of
    the last two (``slope`` if there was one)."""
    name, shape, lo, hi = free.name, free.shape, free.lo, free.hi
    target = math.log(spec.Q)
    # the admissible range, just inside its ends (an end is a strict bound)
    x_lo, x_hi = math.log(lo) + 1e-6, math.log(hi) - 1e-6
    best: dict = {}
    seen: list[Sample] = []

    def evaluate(x: float, near: Sample | None):
        p = math.exp(x)
        th = run(p)
        g = math.log(th.Q_cr) - target
        seen.append(Sample(x, g))
        if not best or abs(g) < best["g"]:
            best.update(g=abs(g), p=p, th=th)
        at_end = x <= x_lo or x >= x_hi
        if near is not None and at_end and abs(g) > spec.rtol and g * near.f > 0.0:
            # the end of the admissible range still misses the target on the same side
            side = "stiffest" if g < 0.0 else "most compliant"
            raise ValueError(
                f"Q = {spec.Q_ml_min:.6g} mL/min is infeasible at {where}: the "
                f"{side} admissible shell ({_describe(spec, name, p)}, limited by "
                f"{_binding(spec, shape, p, lo, hi)}) snaps at {th.Q_cr_ml_min:.4g} "
                f"mL/min{_stiffer(spec) if g < 0.0 else ''}"
            )
        return g, th

    x1 = math.log(p1)
    g1, _ = evaluate(x1, None)
    if abs(g1) > spec.rtol:
        x2 = min(max(x1 - g1 / slope, x_lo), x_hi)  # the known slope: the first step
        a = Sample(x1, g1)
        b = Sample(x2, *evaluate(x2, a))
        if abs(b.f) > spec.rtol and x2 != x1:
            tol = Tolerance(ftol=spec.rtol, max_iter=DESIGN_EVALUATIONS_MAX - 2)
            try:
                secant(evaluate, a, b, tol, lo=x_lo, hi=x_hi, where=f"the {where} correction")
            except ConvergenceError:
                pass  # the best evaluation is judged below
    p, th = best["p"], best["th"]
    if abs(th.Q_cr / spec.Q - 1.0) > DESIGN_ACCEPT:
        raise ConvergenceError(
            "design",
            f"the correction at {where} reached Q_cr = {th.Q_cr_ml_min:.4g} "
            f"mL/min at best ({_describe(spec, name, p)}), more than "
            f"{DESIGN_ACCEPT:.0%} from the target {spec.Q_ml_min:.4g} mL/min",
            th.Q_cr_ml_min,
        )
    if len(seen) >= 2 and seen[-1].x != seen[-2].x:
        last = (seen[-1].f - seen[-2].f) / (seen[-1].x - seen[-2].x)
        slope = last if math.isfinite(last) and abs(last) > 1e-3 else slope
    return p, th, slope

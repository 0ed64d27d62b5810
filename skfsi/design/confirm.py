"""Step 2 of a design: the confirming level's correction of level 1's solution."""

from __future__ import annotations

import math

from ..checks import ConvergenceError
from ..limits import DESIGN_ACCEPT, DESIGN_EVALUATIONS_MAX, HARMONIC_MODES
from ..numerics import Sample, Tolerance, secant
from .evaluate import _q_level
from .geometry import _binding, _describe, _Free, _stiffer, _violations
from .spec import DesignSpec


def _confirm(spec: DesignSpec, free: _Free, p1: float, slope: float, options, bar=None):
    """The confirming level's correction of level 1's ``p1``: secant steps in ``(ln p,
    ln Q_cr)`` (:func:`skfsi.numerics.secant`) whose first slope is level 1's, until
    ``Q_cr`` is within ``spec.rtol`` of the target (at most ``DESIGN_EVALUATIONS_MAX``
    evaluations), each step clipped to the admissible range. Returns ``(p, threshold,
    history)``; ``ValueError`` if the end of the admissible range still misses the target,
    :class:`ConvergenceError` if the best evaluation misses it by more than
    ``DESIGN_ACCEPT``."""
    name, shape, lo, hi = free.name, free.shape, free.lo, free.hi
    history: list[dict] = []
    target = math.log(spec.Q)

    def run(p: float):
        R, h, theta = shape(p)
        bad = _violations(spec, R, h, theta)
        if bad:
            raise ValueError(
                f"Q = {spec.Q_ml_min:.6g} mL/min is infeasible at level {spec.level}: the "
                f"shell that would hold it ({_describe(spec, name, p)}) breaks "
                f"{'; '.join(bad)}"
            )
        if bar is not None:
            bar.note(f"confirming at level {spec.level}: evaluation {len(history) + 1}")
        modes = HARMONIC_MODES if spec.level == 3 else None
        th = _q_level(spec, R, h, theta, spec.level, options, modes, spec.in_valve)
        history.append({name: p, "Q_cr_ml_min": th.Q_cr_ml_min})
        return th

    if spec.level == 1:
        th = _q_level(spec, *shape(p1), 1, modes=HARMONIC_MODES)
        history.append({name: p1, "Q_cr_ml_min": th.Q_cr_ml_min})
        return p1, th, history
    # the admissible range, just inside its ends (an end is a strict bound)
    x_lo, x_hi = math.log(lo) + 1e-6, math.log(hi) - 1e-6
    best: dict = {}

    def evaluate(x: float, near: Sample | None):
        p = math.exp(x)
        th = run(p)
        g = math.log(th.Q_cr) - target
        if not best or abs(g) < best["g"]:
            best.update(g=abs(g), p=p, th=th)
        at_end = x <= x_lo or x >= x_hi
        if near is not None and at_end and abs(g) > spec.rtol and g * near.f > 0.0:
            # the end of the admissible range still misses the target on the same side
            side = "stiffest" if g < 0.0 else "most compliant"
            raise ValueError(
                f"Q = {spec.Q_ml_min:.6g} mL/min is infeasible at level {spec.level}: the "
                f"{side} admissible shell ({_describe(spec, name, p)}, limited by "
                f"{_binding(spec, shape, p, lo, hi)}) snaps at {th.Q_cr_ml_min:.4g} "
                f"mL/min{_stiffer(spec) if g < 0.0 else ''}"
            )
        return g, th

    x1 = math.log(p1)
    g1, _ = evaluate(x1, None)
    if abs(g1) > spec.rtol:
        x2 = min(max(x1 - g1 / slope, x_lo), x_hi)  # level 1's slope: the first step
        a = Sample(x1, g1)
        b = Sample(x2, *evaluate(x2, a))
        if abs(b.f) > spec.rtol and x2 != x1:
            try:
                secant(
                    evaluate,
                    a,
                    b,
                    Tolerance(ftol=spec.rtol, max_iter=DESIGN_EVALUATIONS_MAX - 2),
                    lo=x_lo,
                    hi=x_hi,
                    where=f"the level-{spec.level} correction",
                )
            except ConvergenceError:
                pass  # the best evaluation is judged below
    p, th = best["p"], best["th"]
    if abs(th.Q_cr / spec.Q - 1.0) > DESIGN_ACCEPT:
        raise ConvergenceError(
            "design",
            f"the level-{spec.level} correction reached Q_cr = {th.Q_cr_ml_min:.4g} "
            f"mL/min at best ({_describe(spec, name, p)}), more than "
            f"{DESIGN_ACCEPT:.0%} from the target {spec.Q_ml_min:.4g} mL/min",
            th.Q_cr_ml_min,
        )
    return p, th, history

"""Step 2 of a design: the confirming level's correction of level 1's solution, then the
check of the designed shell along the path it takes, and its correction there.

Both corrections are secant steps in ``(ln p, ln Q_cr)`` (:func:`skfsi.numerics.secant`)
from a first step along a known slope, each step clipped to the free parameter's
admissible range, until ``Q_cr`` is within ``spec.rtol`` of the target:

1. on the axisymmetric fold at the confirming level (cheap: a coupled path), from level
   1's solution and slope. At levels 2, 3 on a graded flow mesh these steps are taken on
   the predictor's mesh, :data:`PREDICTOR_COARSENING` times coarser (a third of the
   cost), to :data:`PREDICTOR_FTOL` ``spec.rtol``: the fold's ratio between the two
   meshes is flat in the free parameter (1.0012-1.0016 over h = 0.15-0.37 mm at theta 25
   and 35 deg, level 3 in the valve; ``validation/bench_design.py``), so their solution
   is the fine mesh's to well within ``spec.rtol``, and the next step's first
   evaluation on the design's own mesh checks it (the rows carry ``flow_size``);
2. unless ``spec.axisymmetric``, on the snap along the path the shell takes
   (:func:`skfsi.coupling.predict_threshold` with ``axisymmetric=False``: the path's
   harmonic check and, where a wave number crosses first, the ovalised branch to its
   snap). Its first evaluation is the check of step 1's shell: where the shell stays
   axisymmetric (``snap_n`` 0) and its fold is within ``spec.rtol`` the snap is the fold
   and nothing more is done. Where it ovalises and snaps earlier, the first step assumes
   the ratio of the snap to the fold unchanged (the fold's slope, from step 1's last two
   evaluations), and secant steps on the snap itself follow.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

from ..checks import ConvergenceError
from ..flow.domain import COUPLED_SIZE
from ..limits import DESIGN_ACCEPT, DESIGN_EVALUATIONS_MAX, HARMONIC_MODES
from ..mesh import GradedSpec
from ..numerics import Sample, Tolerance, secant
from .evaluate import _q_level
from .geometry import _binding, _describe, _Free, _stiffer, _violations
from .spec import DesignSpec

#: The predictor's flow mesh: the design's graded mesh this many times coarser (its
#: ``size``): a third of the cost of a level-3 fold, its ratio to the fine mesh's flat in
#: the free parameter (module docstring); 3 and 4 are cheaper but their ratio wanders by
#: 0.3-0.5 % between shells.
PREDICTOR_COARSENING = 2.0
#: The predictor's tolerance as a fraction of ``spec.rtol``: room for the meshes' ratio
#: (0.12-0.16 % measured) within ``spec.rtol`` at the first evaluation on the fine mesh.
PREDICTOR_FTOL = 0.25


def _predictor_options(options):
    """``options`` on the predictor's mesh (:data:`PREDICTOR_COARSENING` times coarser),
    or None where the design's mesh is not a graded one (a structured mesh has no size
    to scale: the correction then runs on the design's mesh alone)."""
    mesh = GradedSpec(size=COUPLED_SIZE) if options.mesh is None else options.mesh
    if not isinstance(mesh, GradedSpec):
        return None
    return replace(options, mesh=replace(mesh, size=PREDICTOR_COARSENING * mesh.size))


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
        coarse = _predictor_options(options)
        if coarse is not None:  # step 1 on the predictor's mesh, checked on the design's
            pred = _evaluator(spec, free, coarse, history, bar, predictor=True)
            where = f"level {spec.level} (the predictor's flow mesh)"
            p1, _, slope = _correct(spec, free, pred, p1, slope, where, PREDICTOR_FTOL)
            if not spec.axisymmetric:  # the real path's first evaluation checks it
                return _real(spec, free, options, history, bar, p1, slope)
        p, th, slope = _correct(spec, free, fold, p1, slope, f"level {spec.level}")
    if spec.axisymmetric:
        return p, th, history
    return _real(spec, free, options, history, bar, p, slope)


def _real(spec: DesignSpec, free: _Free, options, history: list, bar, p: float, slope: float):
    """Step 2 (module docstring): the correction along the path the shell takes, from
    ``p`` and the fold's ``slope``; ``(p, threshold, history)``."""
    real = _evaluator(spec, free, options, history, bar, real=True)
    where = f"level {spec.level} along the path the shell takes"
    p, th, _ = _correct(spec, free, real, p, slope, where)
    return p, th, history


def _evaluator(
    spec: DesignSpec,
    free: _Free,
    options,
    history: list,
    bar,
    modes=None,
    real: bool = False,
    predictor: bool = False,
) -> Callable[[float], object]:
    """``run(p)``: the threshold of the candidate ``p`` at the confirming level (the fold,
    or with ``real`` the snap along the path the shell takes), appended to ``history``
    (with ``predictor``, on the predictor's mesh ``options.mesh``: the row says its
    ``flow_size``); ``ValueError`` where the candidate breaks a constraint."""
    what = "the real path" if real else "the fold"
    what += " (the predictor's flow mesh)" if predictor else ""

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
        if predictor:
            row["flow_size"] = options.mesh.size
        if real:
            fold = th.axisymmetric_Q_cr_ml_min
            row.update(
                snap_n=th.snap_n, axisymmetric_Q_cr_ml_min=None if fold is None else float(fold)
            )
        history.append(row)
        return th

    return run


def _correct(
    spec: DesignSpec, free: _Free, run, p1: float, slope: float, where: str, ftol: float = 1.0
):
    """Secant steps in ``(ln p, ln Q_cr)`` on ``run(p).Q_cr`` from ``p1``, the first along
    ``slope``, until within ``ftol spec.rtol`` of the target (at most
    ``DESIGN_EVALUATIONS_MAX`` evaluations). Returns ``(p, threshold, slope)``: the best
    evaluation and the slope of the last two (``slope`` if there was one)."""
    name, shape, lo, hi = free.name, free.shape, free.lo, free.hi
    target = math.log(spec.Q)
    rtol = ftol * spec.rtol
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
        if near is not None and at_end and abs(g) > rtol and g * near.f > 0.0:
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
    if abs(g1) > rtol:
        x2 = min(max(x1 - g1 / slope, x_lo), x_hi)  # the known slope: the first step
        a = Sample(x1, g1)
        b = Sample(x2, *evaluate(x2, a))
        if abs(b.f) > rtol and x2 != x1:
            tol = Tolerance(ftol=rtol, max_iter=DESIGN_EVALUATIONS_MAX - 2)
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

"""Step 1 of a design: level 1 over the free parameter's range brackets the target, and
Illinois (:func:`skfsi.numerics.bracketed_root`) solves it."""

from __future__ import annotations

import math

import numpy as np

from ..checks import ConvergenceError
from ..numerics import Sample, Tolerance, bracketed_root
from ..scales import ML_PER_MIN, MM
from .evaluate import _q_level
from .geometry import _binding, _describe, _fixed, _Free, _geometry, _stiffer, _violations
from .spec import GRID_POINTS, SENSITIVITY_STEP, DesignSpec


def _level1_solve(spec: DesignSpec) -> tuple[_Free, float, float]:
    """Level-1 search: ``(free, p, dlnQ/dlnp at p)``, the free parameter and where level 1
    meets the target; ``ValueError`` if infeasible. A grid brackets the target
    (:func:`_bracket`), a bracketed secant solves it (:func:`_illinois`)."""
    free = _geometry(spec)
    name, shape, lo, hi = free.name, free.shape, free.lo, free.hi
    if not lo < hi:
        R, h, theta = shape(lo)
        why = "; ".join(_violations(spec, R, h, theta)) or "empty range"
        raise ValueError(f"{_fixed(spec)}: no admissible {name} for this geometry ({why})")
    target = math.log(spec.Q)

    def logq(p: float) -> float | None:
        R, h, theta = shape(p)
        if _violations(spec, R, h, theta):
            return None
        try:
            return math.log(_q_level(spec, R, h, theta, 1).Q_cr)
        except (ConvergenceError, ValueError):
            return None

    (pa, fa), (pb, fb) = _bracket(spec, free, logq)
    p = _illinois(logq, target, (math.log(pa), fa - target), (math.log(pb), fb - target))
    slope = (fb - fa) / (math.log(pb) - math.log(pa))  # the grid's, refined below
    fp, fm = logq(p * (1 + SENSITIVITY_STEP)), logq(p / (1 + SENSITIVITY_STEP))
    if fp is not None and fm is not None:
        slope = (fp - fm) / (2.0 * math.log1p(SENSITIVITY_STEP))
    return free, p, slope


def _bracket(spec: DesignSpec, free: _Free, logq):
    """Two neighbouring points ``(p, ln Q1)`` of a grid over the free parameter's range
    whose level-1 Q_cr straddle the target; ``ValueError`` naming the binding constraint
    where no admissible shell reaches it.

    The grid is walked (:func:`_walk`) from the interval where the closed form (level 0,
    no solve) meets the target towards the target, a few level-1 thresholds instead of
    the grid's :data:`GRID_POINTS`; where the walk finds no bracket (an inadmissible or
    non-monotone stretch, or no shell reaches the target) the whole grid decides."""
    name, shape, lo, hi = free.name, free.shape, free.lo, free.hi
    target = math.log(spec.Q)
    grid = np.exp(np.linspace(math.log(lo), math.log(hi), GRID_POINTS))
    grid[0], grid[-1] = lo * (1 + 1e-9), hi * (1 - 1e-9)
    seen: dict[int, float | None] = {}

    def at(k: int) -> float | None:
        if k not in seen:
            seen[k] = logq(grid[k])
        return seen[k]

    found = _walk(at, _closed_form_start(spec, free, grid, target), len(grid), target)
    if found is not None:
        k = found
        return (grid[k], seen[k]), (grid[k + 1], seen[k + 1])
    pts = [(p, at(k)) for k, p in enumerate(grid)]
    ok = [(p, f) for p, f in pts if f is not None]
    if not ok:
        raise ValueError(
            f"Q = {spec.Q_ml_min:.6g} mL/min: no shell of this geometry snaps at level 1 "
            f"({name} in [{_describe(spec, name, lo)}, {_describe(spec, name, hi)}])"
        )
    cross = [k for k in range(len(ok) - 1) if (ok[k][1] - target) * (ok[k + 1][1] - target) <= 0]
    if cross:
        return ok[cross[0]], ok[cross[0] + 1]
    fmax = max(ok, key=lambda t: t[1])
    fmin = min(ok, key=lambda t: t[1])
    if target > fmax[1]:
        R, h, theta = shape(fmax[0])
        binding = _binding(spec, shape, fmax[0], lo, hi)
        raise ValueError(
            f"Q = {spec.Q_ml_min:.6g} mL/min is infeasible: the stiffest admissible shell "
            f"(R = {R / MM:.4g} mm, h = {h / MM:.4g} mm, theta = {math.degrees(theta):.4g} "
            f"deg, limited by {binding}) snaps at {math.exp(fmax[1]) / ML_PER_MIN:.4g} "
            f"mL/min (level 1, above levels 2/3){_stiffer(spec)}"
        )
    R, h, theta = shape(fmin[0])
    raise ValueError(
        f"Q = {spec.Q_ml_min:.6g} mL/min is infeasible: the most compliant admissible "
        f"shell (R = {R / MM:.4g} mm, h = {h / MM:.4g} mm, theta = "
        f"{math.degrees(theta):.4g} deg, limited by "
        f"{_binding(spec, shape, fmin[0], lo, hi)}) snaps at "
        f"{math.exp(fmin[1]) / ML_PER_MIN:.4g} mL/min (level 1)"
    )


def _closed_form_start(spec: DesignSpec, free: _Free, grid, target: float) -> int:
    """The grid interval where the closed form's ``ln Q0`` (level 0: no solve) crosses
    ``target``, or the grid's end nearest to it; 0 where it is nowhere defined."""
    f0 = []
    for p in grid:
        try:
            f0.append(math.log(_q_level(spec, *free.shape(p), 0).Q_cr))
        except (ValueError, ConvergenceError):
            f0.append(math.nan)
    g = np.asarray(f0) - target
    for k in range(len(grid) - 1):
        if g[k] * g[k + 1] <= 0.0:
            return k
    finite = np.flatnonzero(np.isfinite(g))
    if finite.size == 0:
        return 0
    return int(min(finite[np.argmin(np.abs(g[finite]))], len(grid) - 2))


def _walk(at, k: int, n: int, target: float) -> int | None:
    """The grid interval ``[k, k + 1]`` whose ends' ``at(k) - target`` straddle zero,
    walked from ``k`` towards the target (the ends' values say which way), or None where
    the walk meets an inadmissible point, turns back or leaves the grid."""
    came = 0
    while 0 <= k <= n - 2:
        fa, fb = at(k), at(k + 1)
        if fa is None or fb is None or fa == fb:
            return None
        ga, gb = fa - target, fb - target
        if ga * gb <= 0.0:
            return k
        step = 1 if (gb < 0.0) == (fb > fa) else -1  # towards the target
        if step == -came:  # turned back: not monotone here
            return None
        came, k = step, k + step
    return None


def _illinois(logq, target: float, a: tuple[float, float], b: tuple[float, float]) -> float:
    """The root ``p`` of ``ln Q1(p) = target`` in the bracket ``a = (ln pa, ga)``, ``b``
    (``g = ln Q1 - target``): Illinois in ``ln p`` (:func:`skfsi.numerics.bracketed_root`)
    to ``|g| <= 1e-5``; a step whose shell is inadmissible is replaced by a bisection."""

    def evaluate(x: float, near: Sample):
        g = logq(math.exp(x))
        return None if g is None else g - target

    root = bracketed_root(
        evaluate, Sample(*a), Sample(*b), Tolerance(ftol=1e-5), where="the level-1 search"
    )
    return math.exp(root.x)

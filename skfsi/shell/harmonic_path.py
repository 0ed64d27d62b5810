"""The harmonic check along a path: where does a wave number n >= 1 first cross zero?

:func:`along_path` takes each wave number's smallest eigenvalue (:mod:`.harmonic_modes`)
along an axisymmetric path up to its fold, brackets and refines the first crossing
(:func:`~skfsi.numerics.roots.bracketed_root`), and reports a :class:`HarmonicCheck`;
:mod:`.harmonic` runs it on the shell's path and on a coupled one.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ..checks import ConvergenceError
from ..limits import HARMONIC_MODES_MAX
from ..numerics.continuation import arc_tangent
from ..numerics.roots import Root, Sample, Tolerance, bracketed_root
from ..result import Result, output, quantity
from .harmonic_modes import (
    ModeLU,
    ModeResult,
    PathPoint,
    eigenvalue_unit,
    mode_eigenvalue,
    mode_matrices,
    mode_sign,
    smallest_eigenvalue,
)
from .harmonic_modes import _band_matvec as _band_matvec
from .harmonic_modes import _traction_arrays as _traction_arrays

__all__ = ["HarmonicCheck", "along_path"]


@dataclass(frozen=True, repr=False)
class HarmonicCheck(Result):
    """Harmonic bifurcation along an axisymmetric path, up to its fold.

    Attributes
    ----------
    modes : tuple of ModeResult
        Wave numbers ``n = 1, 2, ...`` scanned, each with its eigenvalue at the fold and
        its first crossing along the path.
    mu0_fold : float
        The ``n = 0`` eigenvalue at the fold (zero at a limit point of a load-controlled
        path; not at a coupled threshold, whose traction is frozen here), ``E h / R^2``.
    fold : PathPoint
        The last point: the fold (limit point) or the coupled threshold.
    first : ModeResult or None
        The wave number that crosses first along the path (None: none crosses before the
        fold, the axisymmetric threshold holds).
    scan_stopped : str
        Where and why the scan over ``n`` stopped.
    seconds : float
    refinements : int
        Equilibria solved to locate the crossings.
    notes : tuple of str
        How the first crossing was located where it is not an exact equilibrium of the
        path (a coupled path's estimated lower part).
    """

    modes: tuple[ModeResult, ...]
    mu0_fold: float
    fold: PathPoint
    first: ModeResult | None
    scan_stopped: str = quantity("", "where and why the scan over n stopped")
    seconds: float = quantity("s", "time of the check", key="harmonic_seconds")
    refinements: int
    notes: tuple[str, ...] = quantity(
        "", "how the first crossing was located", key="harmonic_notes", default=()
    )

    @output("", "no wave number n >= 1 becomes unstable before the fold")
    def axisymmetric_holds(self) -> bool:
        """No wave number n >= 1 becomes unstable before the fold."""
        return self.first is None

    @output("", "the wave number that becomes unstable first (None: none)")
    def asymmetric_n(self) -> int | None:
        return None if self.first is None else self.first.n

    @output("dp_b", "its load at the crossing", key="asymmetric_lam")
    def _asymmetric_lam(self) -> float | None:
        return None if self.first is None else self.first.crossing.lam

    @output("", "control displacement there / R", key="asymmetric_w_over_R")
    def _asymmetric_w(self) -> float | None:
        return None if self.first is None else self.first.crossing.w

    @output("", "its load over the fold's", key="asymmetric_lam_over_fold")
    def lam_ratio(self) -> float | None:
        """The first crossing's load over the fold's (None when none crosses)."""
        if self.first is None:
            return None
        return self.first.crossing.lam / self.fold.lam

    @output("", "the highest wave number checked", key="modes_scanned")
    def n_scanned(self) -> int:
        return self.modes[-1].n if self.modes else 0

    @output("E h/R^2", "each n's smallest eigenvalue at the fold", key="eigenvalues_at_fold")
    def mu_at_fold(self) -> dict[str, float]:
        """``{n: mu_n}`` at the fold, n = 0 included, in units of ``E h / R^2``."""
        out = {"0": self.mu0_fold}
        out.update({str(m.n): m.mu_fold for m in self.modes})
        return out

    def eigenvalues_at_fold(self) -> dict[str, float]:
        """:attr:`mu_at_fold`."""
        return self.mu_at_fold

    @output("", "each n's bracket of its crossing, over the fold's load")
    def brackets(self) -> dict[str, list[float]]:
        return {
            str(m.n): [lam / self.fold.lam for lam in m.bracket] for m in self.modes if m.bracket
        }

    def __repr__(self) -> str:
        what = (
            "axisymmetric holds"
            if self.first is None
            else f"n = {self.first.n} at {self.lam_ratio:.4g} of the fold"
        )
        return f"HarmonicCheck({what}, n scanned 1-{self.n_scanned})"


Refine = Callable[[PathPoint, PathPoint, float], PathPoint]


def _crossing(
    a: PathPoint,
    b: PathPoint,
    n: int,
    refine: Refine | None,
    rtol: float,
    max_iter: int,
    count: list[int],
    ends: tuple[float, float] | None = None,
) -> PathPoint:
    """The point between ``a`` (mode ``n`` stable) and ``b`` (unstable) where mu_n = 0.

    Illinois regula falsi on ``mu_n`` in the fraction ``t`` of the way from ``a`` to ``b``
    (``refine(a, b, t)`` is the equilibrium there) until the bracket's load spans less than
    ``rtol`` of ``b.lam``. Without ``refine``, the linear interpolation of the bracket.
    ``ends``: ``mu_n`` at ``a`` and ``b`` if known.
    """

    if ends is None:
        ends = (mode_eigenvalue(a.forms(), n), mode_eigenvalue(b.forms(), n))
    fa, fb = ends
    if refine is None or fa <= 0.0:
        t = 0.0 if fa <= 0.0 else fa / (fa - fb)
        return _interpolate(a, b, t) if t > 0.0 else a

    def done(p: Sample, q: Sample) -> bool:
        return abs(q.data.lam - p.data.lam) <= rtol * abs(b.lam)

    lo, hi = Sample(0.0, fa, a), Sample(1.0, fb, b)
    if done(lo, hi):
        return b
    last = [b]

    def evaluate(t: float, near: Sample):
        p = refine(a, b, t)
        count[0] += 1
        last[0] = p
        return mode_eigenvalue(p.forms(), n), p

    def interpolated(p: Sample, q: Sample, exc: BaseException) -> Root:
        # the equilibrium there was not found: the bracket so far, interpolated
        t = p.x + (q.x - p.x) * p.f / (p.f - q.f)
        return Root(Sample(t, 0.0, _interpolate(a, b, t)), 0, converged=False)

    tol = Tolerance(max_iter=max_iter, done=done)
    try:
        root = bracketed_root(
            evaluate,
            lo,
            hi,
            tol,
            errors=(ConvergenceError,),
            on_error=interpolated,
            where=f"harmonic crossing n = {n}",
        )
    except ConvergenceError:  # max_iter refinements: the last one
        return last[0]
    return root.data


def _interpolate(a: PathPoint, b: PathPoint, t: float) -> PathPoint:
    """The point a fraction ``t`` from ``a`` to ``b``, linearly (not an equilibrium)."""
    return PathPoint(
        a.model,
        a.q + t * (b.q - a.q),
        a.lam + t * (b.lam - a.lam),
        a.w + t * (b.w - a.w),
        a.load,
        False,
        True,
        _blend_flow(a.flow, b.flow, t),
    )


def _blend_flow(fa, fb, t: float):
    """The flow's stiffness a fraction ``t`` from ``fa`` to ``fb`` (linearly; either may be
    None: the other, or None)."""
    if fa is None or fb is None or fa is fb:
        return fa if fb is None else fb if fa is None else fa
    return lambda n: (1.0 - t) * fa(n) + t * fb(n)


def along_path(
    points: Sequence[PathPoint],
    modes: int,
    refine: Refine | None = None,
    *,
    rtol: float = 1e-7,
    max_refine: int = 40,
    modes_max: int | None = None,
    refine_all: bool = False,
) -> HarmonicCheck:
    """Harmonic bifurcation along ``points``, from the unloaded state to the fold (the last).

    For ``n = 1, 2, ...`` the sign of ``det K_n`` at the points shows where a real
    eigenvalue crosses zero (for ``n <= modes`` at every point up to the earliest bracket
    found so far, since a later crossing cannot come first; beyond, only where the sign or
    the eigenvalue at the fold shows a crossing); the first crossing is bracketed by two
    points and refined by
    regula falsi on ``mu_n`` (``refine(a, b, t)``: the equilibrium a fraction ``t`` of the
    way from ``a`` to ``b``; None: interpolated). The scan runs to ``n = modes`` and on
    while the eigenvalue at the fold still falls with ``n`` (a high-n crossing of a shallow
    cap would be missed by a fixed N), at most to ``modes_max``
    (:data:`skfsi.limits.HARMONIC_MODES_MAX`). Only the crossings in the earliest bracket
    (those that can come first) are refined; with ``refine_all`` every wave number's first
    crossing is bracketed (every point scanned) and refined.
    """

    t0 = time.perf_counter()
    modes_max = HARMONIC_MODES_MAX if modes_max is None else modes_max
    if len(points) < 2:
        raise ValueError("along_path needs at least two points (the start and the fold)")
    F = [p.forms() for p in points]
    mu0 = mode_eigenvalue(F[-1], 0)
    scanned: list[tuple[int, float, int | None]] = []  # (n, mu at the fold, bracket index)
    stopped = ""
    earliest = None  # the earliest bracket so far: a later crossing cannot come first
    n = 0
    while True:
        n += 1
        K_fold, M_fold, _ = mode_matrices(F[-1], n)
        lu_fold = ModeLU(K_fold)
        mu_fold = smallest_eigenvalue(K_fold, M_fold, lu_fold) * eigenvalue_unit(F[-1].model)
        last = len(F) - 1 if earliest is None or refine_all else earliest
        sign0 = mode_sign(F[0], n)
        bracket = None
        # wave numbers up to `modes`: every point up to the earliest bracket; beyond, only
        # those whose sign or eigenvalue at the fold shows a crossing
        if n <= modes or lu_fold.sign != sign0 or mu_fold < 0.0:
            for i in range(1, last + 1):
                sign = lu_fold.sign if i == len(F) - 1 else mode_sign(F[i], n)
                if sign != sign0:
                    bracket = i
                    break
        if bracket is None and mu_fold < 0.0 and last == len(F) - 1:
            # an even number of real eigenvalues crossed: find the first negative one
            mus = [mode_eigenvalue(f, n) for f in F]
            bracket = next((i for i in range(1, len(F)) if mus[i] < 0.0), None)
        if bracket is not None:
            earliest = bracket if earliest is None else min(earliest, bracket)
        scanned.append((n, mu_fold, bracket))
        # on past `modes` while mode n is unstable at the fold or its eigenvalue falls
        rises = len(scanned) > 1 and mu_fold > scanned[-2][1]
        if n >= modes and mu_fold > 0.0 and rises:
            stopped = (
                f"n = {n}: the eigenvalue at the fold is positive and rises from n = {n - 1} "
                f"({scanned[-2][1]:.3g} to {mu_fold:.3g} E h / R^2)"
            )
            break
        if n >= modes_max:
            stopped = (
                f"n = {n}: the limit skfsi.limits.HARMONIC_MODES_MAX, the eigenvalue at the "
                "fold still negative or falling"
            )
            break
    # the path's load rises to its fold: the earliest bracket holds the first crossing.
    # Of its wave numbers, refine those whose crossing, interpolated linearly in mu_n
    # across the bracket, lies within a quarter of the bracket of the earliest one.
    earliest = min((i for _, _, i in scanned if i is not None), default=None)
    ends: dict[int, tuple[float, float]] = {}
    if earliest is not None:
        fa_, fb_ = F[earliest - 1], F[earliest]
        for k, _, i in scanned:
            if i == earliest:
                ends[k] = (mode_eigenvalue(fa_, k), mode_eigenvalue(fb_, k))
        est = {k: (fa / (fa - fb) if fa > 0.0 else 0.0) for k, (fa, fb) in ends.items()}
        soonest = min(est.values())
    count = [0]
    results: list[ModeResult] = []
    for k, mu_fold, i in scanned:
        if i is None:
            results.append(ModeResult(k, mu_fold))
            continue
        a, b = points[i - 1], points[i]
        crossing = None
        if refine_all or (i == earliest and est[k] <= soonest + 0.25):
            crossing = _crossing(a, b, k, refine, rtol, max_refine, count, ends.get(k))
        results.append(ModeResult(k, mu_fold, (a.lam, b.lam), crossing))
    crossed = [m for m in results if m.crossing is not None]
    first = min(crossed, key=lambda m: (m.crossing.lam, m.n), default=None)
    fold = points[-1]
    notes = ()
    if first is not None and first.crossing.interpolated and refine is not None:
        notes = (
            f"the first crossing (n = {first.n}) could not be refined to an equilibrium: "
            "interpolated between the last path points that bracket it",
        )
    return HarmonicCheck(
        tuple(results), mu0, fold, first, stopped, time.perf_counter() - t0, count[0], notes
    )


# --- the shell under its own load (level 1) ------------------------------------------------


def _rising_part(states) -> list:
    """The states of a path from its start up to the last one before the first load maximum."""

    out = [states[0]]
    for st in states[1:]:
        if float(arc_tangent(st, 1.0)[-1]) <= 0.0:
            break
        out.append(st)
    return out

r"""Harmonic bifurcation: is the axisymmetric state stable against waves ``cos n varphi``?

Every threshold of skfsi follows the axisymmetric path of the cap. Along it, each
circumferential wave number ``n`` has its own tangent ``K_n`` (:mod:`.harmonic_element`:
the same Koiter energy, linearised about the nonlinear axisymmetric state, elastic +
prestress + the follower load's stiffness); ``n = 0`` is the axisymmetric tangent itself
(``tests/test_harmonic.py`` checks the identity to round-off). The state is stable against
mode ``n`` while ``K_n`` is positive: the smallest eigenvalue ``mu_n`` of ``K_n x = mu M
x`` (``M`` the L2 matrix of the displacement) is positive. Where some ``mu_n`` with ``n >=
1`` crosses zero before the fold of the path (where ``mu_0`` does), the cap leaves
axisymmetry there: a bifurcation that the axisymmetric threshold does not see.

Boundary conditions per mode (:func:`mode_constraints`), as the axisymmetric model has
them:

* **the rod** (``s_c > 0``): the shell is bonded to a rigid rod that does not move:
  ``U_x = U_x' = U_r = U_r' = V = 0`` at ``s_c`` in every mode (the axisymmetric model
  clamps ``u_x, u_x', u_r, u_r'`` there); in particular for ``n = 1`` the rod resists the
  rigid tilt and the lateral translation of the cap completely;
* **the point-held pole** (``s_c = 0``): the rod holds the pole point and clamps its tangent
  plane in every mode (``U_x = U_x' = U_r = V = 0``: no translation, no tilt), and the
  fields are regular there (``U_r' = V' = 0`` for ``n = 1`` and ``n >= 3``, ``U_r' + V' =
  0`` for ``n = 2``);
* **the free rim**: no condition (natural);
* the classical **clamped rim** (the benchmarks): ``U_x = U_r = V = 0`` and no rotation at
  the rim; its apex is free, with the regularity conditions of a pole (``n = 1`` may
  translate laterally: ``U_r + V = 0``, and tilt).

For ``n = 0`` the circumferential field (torsion) decouples from the axisymmetric one and
is not loaded; its dofs are removed, so ``K_0`` is the axisymmetric tangent.

The follower load keeps the traction of the axisymmetric state (a uniform pressure, or the
converged flow traction of a coupled state). At a coupled state the flow's own response to
the mode's shape can be added (:attr:`StateForms.flow`,
:mod:`skfsi.coupling.flow_stiffness`): ``K_n - lam c_p A_n`` with a dense ``A_n``; the
mode's matrices are then dense (:func:`mode_matrices`), as are their LU and eigenvalues.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from ..checks import ConvergenceError
from ..numerics.continuation import dlam_dw, equilibrium_at_w
from .harmonic_element import (
    BWH,
)
from .harmonic_modes import (
    EDGES,
    POLES,
    ModeLU,
    ModeResult,
    PathPoint,
    StateForms,
    boundary,
    check_modes,
    dense,
    eigenvalue_unit,
    forms,
    mode_constraints,
    mode_eigenvalue,
    mode_matrices,
    mode_sign,
    smallest_eigenvalue,
)
from .harmonic_modes import _band_matvec as _band_matvec
from .harmonic_modes import _traction_arrays as _traction_arrays
from .harmonic_path import (
    HarmonicCheck,
    Refine,
    _blend_flow,
    _interpolate,
    _rising_part,
    along_path,
)
from .koiter import Koiter, fourier_branch, koiter
from .loads import PRESSURE as PRESSURE
from .loads import Load, Traction
from .model import LoadedCap

__all__ = [
    "BWH",
    "EDGES",
    "POLES",
    "HarmonicCheck",
    "Koiter",
    "ModeLU",
    "ModeResult",
    "PathPoint",
    "StateForms",
    "along_path",
    "boundary",
    "check_modes",
    "coupled_harmonics",
    "dense",
    "eigenvalue_unit",
    "forms",
    "fourier_branch",
    "koiter",
    "mode_constraints",
    "mode_eigenvalue",
    "mode_matrices",
    "mode_sign",
    "shell_harmonics",
    "shell_refine",
    "smallest_eigenvalue",
]


def shell_refine(problem, model, load: Load) -> Refine:
    """The equilibrium between two points of a shell path, for :func:`along_path`.

    Controlled by the dof that moves most between them (it varies monotonically across a
    short bracket, whether the path was followed in ``w`` or in arc length): one Newton
    solve of ``problem`` (a :class:`CapModel` or :class:`LoadedCap`) at fixed dof.
    """

    def refine(a: PathPoint, b: PathPoint, t: float) -> PathPoint:
        free = model.free
        d = int(free[np.argmax(np.abs(b.q - a.q)[free])])
        target = a.q[d] + t * (b.q[d] - a.q[d])
        st = equilibrium_at_w(
            problem,
            a.q + t * (b.q - a.q),
            a.lam + t * (b.lam - a.lam),
            target,
            "harmonic crossing (shell path)",
            dof=d,
        )
        return PathPoint(model, st.q, st.lam, st.w, load)

    return refine


def shell_harmonics(snapping, modes: int = 8, **kw) -> HarmonicCheck:
    """Harmonic bifurcation along the path of a :class:`~skfsi.shell.snapping.Snapping`.

    The path from the unloaded cap to its first load maximum (the snap), under the load
    the snap was computed with (the model's own, or a :class:`LoadedCap`'s); crossings
    refined by Newton solves on the path. Keywords go to :func:`along_path`.
    """

    problem = snapping.model
    loaded = isinstance(problem, LoadedCap)
    model = problem.model if loaded else problem
    load = problem.load if loaded else model.default_load
    states = _rising_part(snapping.path.states)
    lim = snapping.limit
    points = [PathPoint(model, st.q, st.lam, st.w, load) for st in states]
    points.append(PathPoint(model, lim.q, lim.lam, lim.w, load))
    return along_path(points, modes, shell_refine(problem, model, load), **kw)


# --- a coupled path (levels 2, 3) -----------------------------------------------------------


def _blend(ta: Traction, tb: Traction, t: float) -> Traction:
    return Traction(ta.tn + t * (tb.tn - ta.tn), ta.tt + t * (tb.tt - ta.tt))


#: Steps of the coupled path's lower part (below the coupled march) estimated with an
#: interpolated traction, evenly spaced in w.
LOWER_POINTS = 8


def coupled_harmonics(
    model,
    states: Sequence,
    threshold,
    modes: int = 8,
    solve_at: Callable | None = None,
    rest_traction: Traction | None = None,
    flow: Callable | None = None,
    rest_solution: object | None = None,
    **kw,
) -> HarmonicCheck:
    """Harmonic bifurcation along a coupled path, up to its threshold.

    ``states`` are converged coupled equilibria (with ``w``, ``lam``, ``q`` and the
    converged ``traction`` per unit ``lam``, e.g. :class:`~skfsi.coupling.CoupledState`),
    ``threshold`` the one at the maximum of ``lam(w)``. Each state's traction is held as a
    follower load in ``K_n``; with ``flow`` (``flow(model, q, solution)``: the flow's own
    stiffness at a state from its kept flow solution, e.g.
    :func:`skfsi.coupling.flow_stiffness.flow_stiffness`) the flow's response to the mode
    is added (:attr:`StateForms.flow`), interpolated like the traction on the estimated
    part of the path (from ``rest_solution``'s, the unloaded cap's flow, if given; else
    the first state's).

    The coupled march starts near the threshold; below its first state the path is
    estimated at :data:`LOWER_POINTS` values of ``w`` by the shell under the traction
    interpolated in ``w`` between ``rest_traction`` (the unloaded cap's, per unit lam) and
    that state's (no flow solves). A crossing between coupled states is refined with
    ``solve_at(w, q0, lam0, T0)`` (each a few flow solves; :func:`along_path` gets ``rtol =
    1e-3`` and at most 4 of them unless ``kw`` says otherwise); one in the estimated part
    is located there and then corrected by two coupled solves next to it (``mu_n``
    interpolated linearly between them, in ``w``).
    Without ``solve_at`` crossings stay where the interpolated path puts them.
    """

    before = sorted((s for s in states if s.w < threshold.w), key=lambda s: s.w)
    chain = before + [threshold]
    first = chain[0]
    T_rest = first.traction if rest_traction is None else rest_traction

    def stiffness(q, solution):
        return None if flow is None else flow(model, q, solution)

    chain_flow = [stiffness(s.q, s.solution) for s in chain]
    F_rest = chain_flow[0]
    if flow is not None and rest_solution is not None:
        F_rest = stiffness(np.zeros(model.ndof), rest_solution)
    points = [
        PathPoint(model, np.zeros(model.ndof), 0.0, 0.0, T_rest, rest_traction is None, flow=F_rest)
    ]
    notes: list[str] = []
    if rest_traction is not None:
        lower: list[PathPoint] = []
        try:
            q, lam = np.zeros(model.ndof), 0.0
            slope, dq = dlam_dw(model.loaded(T_rest), q, lam)  # the path's tangent at rest
            for w in np.linspace(0.0, first.w, LOWER_POINTS + 1)[1:-1]:
                T = _blend(T_rest, first.traction, w / first.w)
                w_prev = lower[-1].w if lower else 0.0
                guess, lam0 = q + dq * (w - w_prev), lam + slope * (w - w_prev)
                st = equilibrium_at_w(model.loaded(T), guess, lam0, w, "coupled path, lower part")
                if not (st.lam > lam and st.slope > 0.0):  # below the march lam(w) rises
                    raise ConvergenceError("coupled path, lower part", "lam(w) does not rise", lam)
                model.check_physical(st.q, "coupled path, lower part", st.lam)
                q, lam, dq, slope = st.q, st.lam, st.dq_dw, st.slope
                F = _blend_flow(F_rest, chain_flow[0], w / first.w)
                lower.append(PathPoint(model, q, lam, float(w), T, False, flow=F))
        except ConvergenceError as exc:
            lower = []
            notes.append(
                "the path below the coupled march could not be estimated with an interpolated "
                f"traction ({exc}): between the unloaded cap and the march's first state at "
                f"w/R = {first.w:.4g} only the signs of det K_n at its ends are compared"
            )
        points += lower
    points += [
        PathPoint(model, s.q, s.lam, s.w, s.traction, flow=F)
        for s, F in zip(chain, chain_flow, strict=True)
    ]

    def shell_at(a: PathPoint, b: PathPoint, t: float) -> PathPoint:
        T = _blend(a.load, b.load, t)
        w = a.w + t * (b.w - a.w)
        st = equilibrium_at_w(
            model.loaded(T),
            a.q + t * (b.q - a.q),
            a.lam + t * (b.lam - a.lam),
            w,
            "coupled path, lower part",
        )
        return PathPoint(model, st.q, st.lam, st.w, T, False, flow=_blend_flow(a.flow, b.flow, t))

    def coupled_at(w: float, near: PathPoint, tangent=None) -> tuple[PathPoint, tuple | None]:
        """The coupled state at ``w`` from ``near`` (carried along ``tangent``, ``(dq_dw,
        slope)``, if given) and its own tangent (None: not known)."""
        q0, lam0 = near.q, near.lam
        if tangent is not None:
            q0, lam0 = q0 + tangent[0] * (w - near.w), lam0 + tangent[1] * (w - near.w)
        st = solve_at(w, q0, lam0, near.load)
        p = PathPoint(model, st.q, st.lam, st.w, st.traction, flow=stiffness(st.q, st.solution))
        dq, slope = getattr(st, "dq_dw", None), getattr(st, "slope", math.nan)
        return p, ((dq, slope) if dq is not None and math.isfinite(slope) else None)

    def refine(a: PathPoint, b: PathPoint, t: float) -> PathPoint:
        if a.exact and b.exact and solve_at is not None:
            return coupled_at(a.w + t * (b.w - a.w), a if t < 0.5 else b)[0]
        return shell_at(a, b, t)

    opts = {"rtol": 1e-3, "max_refine": 4, **kw}
    check = along_path(points, modes, refine, **opts)
    f = check.first
    notes = [*check.notes, *notes]
    if f is None or f.crossing.exact or solve_at is None:
        return replace(check, notes=tuple(notes)) if notes else check
    # the crossing on the estimated part: two coupled solves near it, mu_n interpolated
    t0 = time.perf_counter()
    try:
        best = _corrected_crossing(f.crossing, int(f.n), threshold, coupled_at)
        note = (
            f"the first crossing (n = {f.n}) was located on an estimated part of the path "
            "and then corrected by two coupled solves next to it (mu_n interpolated between)"
        )
    except ConvergenceError as exc:
        best = f.crossing
        note = (
            f"the first crossing (n = {f.n}) lies on an estimated part of the path; its "
            f"coupled correction failed ({exc}): the estimate is reported"
        )
    mode = replace(f, crossing=best)
    modes_ = tuple(mode if m.n == f.n else m for m in check.modes)
    return replace(
        check,
        modes=modes_,
        first=mode,
        seconds=check.seconds + time.perf_counter() - t0,
        refinements=check.refinements + 2,
        notes=(*notes, note),
    )


def _corrected_crossing(p0: PathPoint, n: int, threshold, coupled_at: Callable) -> PathPoint:
    """The crossing ``p0`` of wave number ``n``, found on the estimated part of a coupled
    path, corrected by two coupled states next to it: ``mu_n`` interpolated linearly in
    ``w`` between them (or extrapolated at most one step beyond).

    The second state is taken ``dw`` away from the first, on the side away from the
    crossing: at first from the first state's own guess; where that fails or lands off
    the path (``lam(w)`` rises along the coupled path below its threshold: a state that
    breaks this is another equilibrium at the same ``w``; measured at theta 45 deg, R/h
    50, delta 0.7: from 0.30447 to 0.31969 the shell's Newton landed at 0.28 of the
    fold at level 2 and failed at level 3), again from the first state carried along its
    tangent, the step halved up to twice. Raises :class:`ConvergenceError` where no
    second state is found.
    """
    where = f"coupled correction of the crossing (n = {n})"
    p1, tangent = coupled_at(p0.w, p0)
    mu1 = mode_eigenvalue(p1.forms(), n)
    # a step that the coupled solves' own error (their tolerance on the traction) does
    # not drown: 5 % of w, at least 1 % of the threshold's
    dw = max(0.05 * p0.w, 0.01 * threshold.w)
    side = -math.copysign(1.0, mu1)
    p2, why = None, "no step tried"
    for k in range(4 if tangent is not None else 1):
        w2 = p1.w + side * dw
        try:
            p2 = coupled_at(w2, p1, tangent if k else None)[0]
        except ConvergenceError as exc:
            p2, why = None, " ".join(str(exc).split())[:200]
        if p2 is not None:
            rises = (p2.lam - p1.lam) * (p2.w - p1.w) > 0.0
            if rises and 0.0 < p2.lam <= threshold.lam:
                break
            why = f"the state at w/R = {w2:.5g} is off the path (lam {p2.lam:.6g})"
            p2 = None
        # the retries: from the tangent, the step halved, below the threshold's w
        dw = 0.5 * dw if k else dw
        if side > 0.0:
            dw = min(dw, 0.5 * (threshold.w - p1.w))
    if p2 is None:
        raise ConvergenceError(where, why, p1.lam)
    mu2 = mode_eigenvalue(p2.forms(), n)
    t = min(max(mu1 / (mu1 - mu2), -1.0), 2.0) if mu1 != mu2 else 0.0
    best = replace(_interpolate(p1, p2, t), exact=True)
    if not (best.lam > 0.0 and 0.0 < best.w < threshold.w):
        best = p1
    return best

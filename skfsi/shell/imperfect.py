r"""The imperfect cap: a stress-free imperfection of the critical mode's shape, to its snap.

Koiter's analysis (:func:`~skfsi.shell.harmonic.koiter`) gives the knock-down of a small
imperfection asymptotically. Here the imperfect cap is solved without that approximation:
its stress-free shape is the perfect cap displaced by ``xi_bar h`` times the critical mode
of wave number ``n`` (normalised to a largest normal deflection h), the strains are
measured from those of that shape (:func:`~skfsi.shell.harmonic_element.local_forms_from`)
and the follower load acts on the displaced surface. The imperfect cap has no
bifurcation: its path, in the wave numbers ``0, n, ..., (K - 1) n``
(:class:`~skfsi.shell.ovalised.FourierShell`), starts unloaded and leaves the
axisymmetric one smoothly; it is followed by pseudo-arclength
(:func:`~skfsi.shell.ovalised.follow_branch`) to its load maximum or to a secondary
bifurcation in a symmetry class the truncation leaves out, as the perfect ovalised branch.

As ``xi_bar -> 0`` the imperfect snap tends to the perfect one (the ovalised branch's
limit point or secondary bifurcation, or the bifurcation itself where Koiter's ``b < 0``);
for ``b < 0`` and small ``xi_bar`` it follows Koiter's 2/3-power law (tests).
"""

from __future__ import annotations

import time

import numpy as np

from ..checks import ConvergenceError, in_range
from ..numerics.continuation import State, newton_to_load
from .harmonic import _band_matvec, koiter
from .harmonic_element import NODE_DOFS
from .harmonic_modes import mode_constraints, mode_matrices
from .koiter import _max_normal_deflection, _null_vector, _to_physical
from .ovalised import (
    COS,
    HARMONICS,
    Branch,
    FourierShell,
    PathSnap,
    SymmetryClass,
    _counted,
    follow_branch,
    mode_amplitude,
    mode_norm,
)

__all__ = [
    "IMPERFECTION_MAX",
    "fold_imperfect_branch",
    "fold_mode",
    "imperfect_branch",
    "imperfect_snap",
    "imperfection_fields",
]

#: The largest imperfection amplitude accepted, in units of h: the mode's shape is a small
#: perturbation of the cap (beyond a few h the stress-free shape is another shell).
IMPERFECTION_MAX = 5.0


def check_imperfection(imperfection: float) -> float:
    """The amplitude ``xi_bar`` (over h), checked: ``0 < xi_bar <= IMPERFECTION_MAX``."""
    return in_range(
        "imperfection", imperfection, 0.0, IMPERFECTION_MAX, hi_open=False, unit=" h",
        why="the amplitude of the mode's shape, a perturbation of the cap",
    )  # fmt: skip


def imperfection_fields(prob: FourierShell, k, imperfection: float) -> np.ndarray:
    """The fields ``(K, nd)`` of the imperfection ``imperfection h`` times Koiter's mode."""
    A0 = np.zeros((prob.harmonics, prob.nd))
    A0[1] = float(imperfection) * k.mode
    return A0


def turn_scale(k, imperfection: float) -> tuple[float, float]:
    """``(xi_t, d_t)``: where the imperfect path turns, by Koiter's asymptotics.

    The mode's amplitude ``xi_t = (alpha xi_bar / (2 |b|))^(1/3)`` (at most 1) and the
    load's distance below ``lam_c`` in its units, ``d_t = 3 |b| xi_t^2`` (Koiter's
    knock-down for ``b < 0``; for ``b > 0`` where the path bends onto the branch): the
    scales of :func:`imperfect_branch`'s steps, not results.
    """
    b = max(abs(k.b), 0.01)
    xs = min(1.0, (abs(k.alpha) * imperfection / (2.0 * b)) ** (1.0 / 3.0))
    return xs, min(0.4, 3.0 * b * xs**2)


def _start(prob: FourierShell, lam1: float | None, classes) -> tuple[object, np.ndarray]:
    """The imperfect path's first state and its tangent direction ``(dq, dlam)``.

    The unloaded cap, or (``lam1`` not None) its equilibrium at ``lam1`` by load control
    where that succeeds and no watched class changed sign on the way (else the arc length
    starts unloaded: a limit point or a crossing below ``lam1``).
    """

    start = State(np.zeros(prob.ndof), 0.0, 0.0, "unloaded")
    if lam1 is not None:
        try:
            q1 = newton_to_load(prob, start.q, 0.0, lam1, where="imperfect cap: load control")
            if all(prob.class_sign(q1, lam1, c) == prob.class_sign(start.q, 0.0, c)
                   for c in classes):  # fmt: skip
                start = State(q1, lam1, prob.w(q1), "load control")
        except ConvergenceError:
            pass
    _, g, K = prob.evaluate(start.q, start.lam)
    t = np.append(prob.solve(K, g), 1.0)
    return start, t / np.linalg.norm(t)


def imperfect_branch(
    point,
    n: int,
    imperfection: float,
    harmonics: int = HARMONICS,
    *,
    nq: int | None = None,
    koiter_result=None,
    ds: float | None = None,
    steps: int = 200,
    watch: bool = True,
    lam_stop: float | None = None,
    ds_max: float | None = None,
) -> Branch:
    """The path of the cap with a stress-free imperfection of mode ``n``'s shape, to its snap.

    ``point`` is the perfect cap's crossing of wave number ``n`` (as for
    :func:`~skfsi.shell.ovalised.ovalised_branch`): its Koiter mode (``koiter_result`` or
    :func:`~skfsi.shell.harmonic.koiter`) times ``imperfection`` h is the imperfection.
    The path starts at the unloaded imperfect cap; the step ``ds`` (R and lam units,
    default a quarter of the turn's extent, :func:`turn_scale`) shrinks where the path
    turns and grows up to ``ds_max`` (default the larger of ``ds`` and four times the
    perfect branch's step, half the mode of amplitude h). Below twice Koiter's knock-down
    the path is carried by load control.
    Returns a :class:`~skfsi.shell.ovalised.Branch` (``lam_c``, ``b`` the perfect
    bifurcation's; ``xi`` the mode's amplitude of the displacement from the imperfect
    shape; ``imperfection`` ``xi_bar``).
    """

    t0 = time.perf_counter()
    xi_bar = check_imperfection(imperfection)
    model = point.model
    k = koiter(point, n, xi_bar) if koiter_result is None else koiter_result
    perfect = FourierShell(model, int(n), int(harmonics), point.load, nq)
    prob = FourierShell(
        model, int(n), int(harmonics), point.load, perfect.nq,
        imperfection=imperfection_fields(perfect, k, xi_bar),
    )  # fmt: skip
    count = _counted(prob)
    amplitude = mode_amplitude(prob, point, k)
    scale = mode_norm(prob, k)
    xs, dlam = turn_scale(k, xi_bar)
    lam1 = k.lam_c * (1.0 - 2.0 * dlam)
    classes = prob.watched_classes if watch else []
    # up to twice Koiter's knock-down below the bifurcation the path barely bends: load
    # control in a few Newton solves (an arc-length step as long would jump, near the
    # nearly-bifurcating pair of paths of a small imperfection, onto the other one)
    start, t = _start(prob, lam1 if lam1 > 0.2 * k.lam_c else None, classes)
    if ds is None:  # a quarter of the turn's extent in load and in the mode's amplitude
        ds = 0.25 * float(np.hypot(dlam * k.lam_c, xs * scale))
    if ds_max is None:
        ds_max = max(ds, 4.0 * 0.5 * scale)
    fol = follow_branch(prob, start, t, ds, steps, amplitude, watch=watch, lam_stop=lam_stop,
                        ds_max=ds_max)  # fmt: skip
    states, snap = fol.states, fol.snap
    lam_snap = xi_snap = w_snap = None
    if snap is not None:
        lam_snap, xi_snap, w_snap = snap.lam, amplitude(snap.q), snap.w
    return Branch(
        int(n), prob.harmonics, prob.nq, k.lam_c, k.b,
        np.array([s.lam for s in states]), np.array([amplitude(s.q) for s in states]),
        np.array([s.w for s in states]), fol.end, lam_snap, xi_snap, w_snap, fol.secondary,
        time.perf_counter() - t0, count[0], states, prob, snap, xi_bar,
    )  # fmt: skip


def imperfect_snap(
    check, imperfection: float, harmonics: int = HARMONICS, koiter_result=None, **kw
) -> PathSnap:
    """The snap of the cap with an imperfection of its critical mode's shape.

    ``check`` is the perfect cap's :class:`~skfsi.shell.harmonic.HarmonicCheck`. Where a
    wave number crosses before the fold, its mode of amplitude ``imperfection`` h is the
    imperfection and :func:`imperfect_branch` (keywords passed on; its load bounded by
    twice the fold's) gives the snap: ``n`` that wave number, ``lam`` its limit point or
    secondary bifurcation; ``n = None`` (and the fold's load) if it reached neither.
    Where none crosses, the critical mode is the axisymmetric fold's
    (:func:`fold_imperfect_branch`): ``n = 0``, ``lam`` the imperfect cap's fold (or a
    bifurcation before it), None if neither was reached.
    """
    t0 = time.perf_counter()
    fold = check.fold
    if check.first is None:
        kw.pop("koiter_result", None)
        br = fold_imperfect_branch(check, imperfection, **kw)
        if br.lam_snap is None:
            return PathSnap(None, fold.lam, fold.lam, br.end, None, fold.w, br,
                            time.perf_counter() - t0)  # fmt: skip
        # xi None as the perfect fold's: the fold mode's amplitude is the whole displacement's
        return PathSnap(0, br.lam_snap, fold.lam, br.end, None, br.w_snap, br,
                        time.perf_counter() - t0)  # fmt: skip
    first = check.first
    kw.setdefault("lam_stop", 2.0 * fold.lam)
    br = imperfect_branch(first.crossing, first.n, imperfection, harmonics,
                          koiter_result=koiter_result, **kw)  # fmt: skip
    if br.lam_snap is not None:
        n, lam, xi, w = first.n, br.lam_snap, br.xi_snap, br.w_snap
    else:
        n, lam, xi, w = None, fold.lam, None, fold.w
    return PathSnap(n, lam, fold.lam, br.end, xi, w, br, time.perf_counter() - t0)


def fold_mode(point) -> tuple[np.ndarray, np.ndarray]:
    """The axisymmetric fold's mode at ``point`` (6 dofs per node, largest normal
    deflection h, oriented along the path: its control displacement positive) and the
    band of its mass matrix."""

    model = point.model
    rot, _ = mode_constraints(model, 0)
    K, M, _ = mode_matrices(point.forms(), 0)
    x = _to_physical(_null_vector(K, M), rot)
    x *= model.h_over_R / _max_normal_deflection(model, model.to_u(point.q), x)
    j = NODE_DOFS * model.elements if model.rim == "free" else 0
    if model.load_sign * x[j] < 0.0:
        x = -x
    return x, M


def fold_imperfect_branch(
    check, imperfection: float, *, ds: float | None = None, steps: int = 200,
    watch: bool = True, lam_stop: float | None = None,
) -> Branch:  # fmt: skip
    """The path of a cap whose first instability is its axisymmetric fold, with a
    stress-free imperfection of the fold's mode (:func:`fold_mode`: in the direction the
    cap deforms, which lowers the fold) of amplitude ``imperfection`` h, to its snap.

    The problem is :class:`~skfsi.shell.ovalised.FourierShell` in the wave numbers 0 and 1
    with the imperfection in 0 (its 1 stays zero: the path is axisymmetric); every wave
    number ``1 .. N`` of the check is watched, in one class (cos family), for a
    bifurcation before the imperfect fold. ``n`` of the result is 0, ``lam_c`` and ``b``
    are the fold's load and 0, ``xi`` the fold mode's amplitude in the axisymmetric part.
    """

    t0 = time.perf_counter()
    xi_bar = check_imperfection(imperfection)
    fold = check.fold
    model = fold.model
    x, M = fold_mode(fold)
    A0 = np.zeros((2, NODE_DOFS * (model.elements + 1)))
    A0[0] = xi_bar * x
    ns = tuple(range(1, check.n_scanned + 1))
    # the trapezoidal rule resolves the products of the watched wave numbers (2 N < nq)
    prob = FourierShell(model, 1, 2, fold.load, 2 * len(ns) + 4, imperfection=A0)
    count = _counted(prob)
    wM = _band_matvec(M, x)
    norm = float(x @ wM)

    def amplitude(q: np.ndarray) -> float:
        return float(prob.fields(q)[0] @ wM) / norm

    classes = [SymmetryClass(ns, COS)] if watch and ns else []
    # load control well below the fold: near it Newton may converge to the path's other
    # equilibrium at that load, past the fold (a knock-down is about linear in xi_bar)
    start, t = _start(prob, fold.lam * (1.0 - min(0.8, max(0.3, 3.0 * xi_bar))), classes)
    mode = np.zeros((2, prob.nd))
    mode[0] = x
    scale = float(np.linalg.norm(prob.from_fields(mode)))
    if ds is None:
        ds = 0.25 * float(np.hypot(min(0.4, max(0.02, xi_bar)) * fold.lam, scale))
    fol = follow_branch(prob, start, t, ds, steps, amplitude, lam_stop=lam_stop,
                        ds_max=max(ds, 2.0 * scale), classes=classes)  # fmt: skip
    snap = fol.snap
    end = fol.end
    if end == "secondary bifurcation":
        end = "bifurcation (a wave number of 1 .. N)"
    lam_snap = xi_snap = w_snap = None
    if snap is not None:
        lam_snap, xi_snap, w_snap = snap.lam, amplitude(snap.q), snap.w
    states = fol.states
    return Branch(
        0, 2, prob.nq, fold.lam, 0.0,
        np.array([s.lam for s in states]), np.array([amplitude(s.q) for s in states]),
        np.array([s.w for s in states]), end, lam_snap, xi_snap, w_snap, fol.secondary,
        time.perf_counter() - t0, count[0], states, prob, snap, xi_bar,
    )  # fmt: skip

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
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..checks import ConvergenceError
from .algebra import Algebra
from .roots import Sample, Tolerance, bracketed_root, hermite_extremum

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

# Newton stops once max |dq| (in R) and |dlam| fall below TOL: convergence is quadratic,
# so the error left after such a step is ~TOL^2, far below what any output needs.
TOL = 1e-8
MAX_ITER = 30


class Problem(Protocol):
    """What the continuation needs of a discretised problem ``r(q, lam) = 0``.

    :class:`~skfsi.shell.model.CapModel` is one; so is any wrapper that binds a load to
    it, or a coupled flow-shell problem. ``lam`` is the load multiplier, ``w`` the
    control displacement (the coordinate displacement control prescribes).
    """

    #: Number of dofs (the length of ``q``).
    ndof: int
    #: Dof that displacement control prescribes; ``w = load_sign * q[control_dof]``.
    control_dof: int
    #: +1 or -1: the sign relating ``q[control_dof]`` to ``w``.
    load_sign: float
    #: Indices of the unconstrained dofs.
    free: np.ndarray
    #: The tangent's storage: pinned copies, rows, columns, shifts, dense views.
    algebra: Algebra

    def evaluate(
        self, q: np.ndarray, lam: float, tangent: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``(r, g, K)``: residual, load derivative ``g = -dr/dlam`` and tangent.

        ``K = dr/dq`` in the problem's storage (:attr:`algebra`), with identity rows
        and columns at the constrained dofs; None when ``tangent`` is false.
        """
        ...

    def solve(self, K: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Solve ``K x = b`` (``b`` may have columns); NaN where ``K`` is singular.

        :func:`newton`, :func:`newton_to_load` and :func:`load_control` touch the tangent
        only through this method, so a problem may return its own tangent type (e.g. the
        shell bordered by a contact multiplier, :class:`skfsi.shell.contact.ContactCap`);
        displacement control and arc length also ask :attr:`algebra`.
        """
        ...

    def w(self, q: np.ndarray) -> float:
        """Control displacement of the dofs ``q``; linear in ``q`` (``w(t)`` is ``dw/ds``)."""
        ...

    def check_physical(self, q: np.ndarray, where: str, lam: float) -> None:
        """Raise :class:`~skfsi.checks.ConvergenceError` if ``q`` is not admissible."""
        ...

    def energy(self, q: np.ndarray) -> float:
        """Stored (elastic) energy at ``q``: :func:`minimize` descends it."""
        ...

    def mirrored(self) -> np.ndarray:
        """A start for the inverted branch (the mirror image of the reference)."""
        ...


@dataclass
class State:
    """An equilibrium: dofs ``q``, load ``lam = dp / dp_b``, control displacement ``w`` / R."""

    q: np.ndarray
    lam: float
    w: float
    method: str = ""
    slope: float = float("nan")  # d lam / d w, where known
    dq_dw: np.ndarray | None = None  # d q / d w, where known
    # Sign of the Schur complement of the w-controlled system: it flips across a fold in w
    fold_sign: float = float("nan")
    tangent: np.ndarray | None = None  # unit tangent (dq, dlam)/ds of arc-length states


@dataclass
class Path:
    """A sequence of equilibria."""

    states: list[State] = field(default_factory=list)

    @property
    def lam(self) -> np.ndarray:
        return np.array([s.lam for s in self.states])

    @property
    def w(self) -> np.ndarray:
        return np.array([s.w for s in self.states])

    def append(self, s: State) -> None:
        self.states.append(s)


def _converged(size: float, prev: float) -> bool:
    """Newton stopping test on the last two correction sizes.

    Stop when the correction is below TOL, or when it is contracting quadratically
    and the next one, estimated as ``size^3 / prev^2``, would be.
    """
    return size < TOL or (size < 1e-4 and size < 0.1 * prev and size**3 < TOL * prev**2)


def newton(
    model: Problem, q0: np.ndarray, lam: float, *, where: str = "Newton", max_iter: int = MAX_ITER
) -> np.ndarray:
    """Equilibrium at fixed load ``lam`` from the guess ``q0`` (Newton, backtracking)."""
    q = q0.copy()
    history: list[float] = []
    prev = np.inf
    for _ in range(max_iter):
        r, _, K = model.evaluate(q, lam)
        res = float(np.linalg.norm(r))
        history.append(res)
        dq = model.solve(K, -r)
        if not np.all(np.isfinite(dq)):
            raise ConvergenceError(where, "singular tangent", lam, history)
        size = float(np.max(np.abs(dq)))
        if size < TOL:  # at round-off the residual no longer guides a line search
            return q + dq
        alpha = 1.0
        for _ in range(8):  # backtrack while the residual grows
            r_try = model.evaluate(q + alpha * dq, lam, tangent=False)[0]
            if np.linalg.norm(r_try) <= res or alpha < 0.01:
                break
            alpha *= 0.5
        q = q + alpha * dq
        if alpha == 1.0 and _converged(size, prev):
            return q
        prev = size if alpha == 1.0 else np.inf
    raise ConvergenceError(where, f"no convergence in {max_iter} iterations", lam, history)


def newton_to_load(
    model: Problem, q: np.ndarray, lam0: float, lam: float, *, where: str = "load step"
) -> np.ndarray:
    """The equilibrium at ``lam`` carried from the one ``q`` at ``lam0`` (load control).

    Euler-predicted Newton steps, the increment halved where Newton fails (a softening
    path) and doubled after a success; one plain Newton solve if ``lam0 == lam`` (a new
    load of the same size, e.g. the next pass of a coupling). Raises
    :class:`~skfsi.checks.ConvergenceError` once the increment falls below a thousandth
    of ``lam - lam0`` (a limit point in between: no equilibrium nearby).
    """
    if lam0 == lam:
        return newton(model, q, lam, where=where)
    done, step = lam0, lam - lam0
    while abs(lam - done) > 1e-14 * abs(lam):
        step = step if abs(step) < abs(lam - done) else lam - done
        _, g, K = model.evaluate(q, done)
        dq = model.solve(K, g) * step
        guess = q + dq if np.all(np.isfinite(dq)) else q
        try:
            q = newton(model, guess, done + step, where=where)
        except ConvergenceError:
            if abs(step) < 1e-3 * abs(lam - lam0):
                raise
            step *= 0.5
            continue
        done += step
        step *= 2.0
    return q


def minimize(
    model: Problem, q0: np.ndarray, *, where: str = "energy minimisation", max_iter: int = 200
) -> np.ndarray:
    """Local minimum of the elastic energy (zero load) from ``q0``.

    Newton with a Levenberg-Marquardt shift ``mu I``: far from the minimum the tangent
    can be indefinite (the mirror-inverted cap is such a start), and the shift keeps each
    step a descent step; it decays to plain Newton near the minimum.
    """
    q = q0.copy()
    E = model.energy(q)
    mu = 1e-6
    history: list[float] = []
    for _ in range(max_iter):
        r, _, K = model.evaluate(q, 0.0)
        history.append(float(np.linalg.norm(r)))
        while True:
            dq = model.solve(model.algebra.shifted(K, model.free, mu), -r)
            if np.all(np.isfinite(dq)):
                if np.max(np.abs(dq)) < TOL:  # energy differences are round-off here
                    return newton(model, q + dq, 0.0, where=where)
                E_try = model.energy(q + dq)
                if E_try <= E:
                    break
            mu *= 10.0
            if mu > 1e6:
                raise ConvergenceError(where, "no descent direction", 0.0, history)
        q, E = q + dq, E_try
        mu = max(mu / 10.0, 1e-14)
    raise ConvergenceError(where, f"no convergence in {max_iter} iterations", 0.0, history)


def load_control(
    model: Problem, lam_max: float, steps: int = 20, q0: np.ndarray | None = None
) -> Path:
    """Follow the path by increments of ``lam`` up to ``lam_max``.

    Raises
    ------
    ConvergenceError
        At the first step Newton cannot converge, normally because ``lam`` exceeds
        the limit load: there is no nearby equilibrium beyond it.
    """
    q = np.zeros(model.ndof) if q0 is None else q0.copy()
    path_lam = 0.0
    path = Path([State(q, 0.0, model.w(q), "load")])
    for k, lam in enumerate(np.linspace(0.0, lam_max, steps + 1)[1:], start=1):
        # Euler predictor along dq/dlam = K^-1 g
        _, g, K = model.evaluate(q, path_lam)
        dq = model.solve(K, g) * (lam - path_lam)
        guess = q + dq if np.all(np.isfinite(dq)) else q
        try:
            q = newton(model, guess, lam, where=f"load control, step {k} of {steps}")
        except ConvergenceError as exc:
            raise ConvergenceError(
                exc.where,
                "no equilibrium found beyond the last converged load "
                f"{path.states[-1].lam:.6g}; a limit point lies in between and load "
                "control cannot pass it (use displacement control or arc length)",
                lam,
                exc.history,
            ) from None
        path.append(State(q, lam, model.w(q), "load"))
        path_lam = lam
    return path


def _dc_step(model: Problem, q: np.ndarray, lam: float, dof: int | None = None):
    """One linearisation of the displacement-controlled problem at ``(q, lam)``.

    The control coordinate is ``w`` (``model.control_dof``, signed) by default, or the
    raw dof ``dof``.

    With the control dof ``c`` pinned, ``K_p`` is ``K`` with row and column ``c`` set to
    the identity; it stays regular at load maxima, where ``K`` itself is singular. One
    banded solve with three right-hand sides gives both the Newton correction at
    fixed ``w`` and the path tangent ``(d q / d w, d lam / d w)``; the row-``c``
    equation closes each for its load increment.

    Returns ``(dq, dlam, dq_dw, slope, |r|, den)``; ``den``, the Schur complement of the
    bordered system, vanishes and changes sign where the path folds in ``w``.
    """
    c, sign = (model.control_dof, model.load_sign) if dof is None else (dof, 1.0)
    r, g, K = model.evaluate(q, lam)
    alg = model.algebra
    rhs = np.column_stack([-r, g, -sign * alg.column(K, c)])
    rhs[c] = 0.0
    sol = model.solve(alg.pinned(K, c), rhs)
    kc = alg.row(K, c)
    k_cc = float(kc[c])
    kc[c] = 0.0  # row c without its diagonal (dq_c is prescribed)
    den = kc @ sol[:, 1] - g[c]  # zero where the path folds in w
    dlam = -(r[c] + kc @ sol[:, 0]) / den
    slope = -(sign * k_cc + kc @ sol[:, 2]) / den
    dq = sol[:, 0] + sol[:, 1] * dlam
    dq_dw = sol[:, 2] + sol[:, 1] * slope
    dq_dw[c] = sign
    return dq, float(dlam), dq_dw, float(slope), float(np.linalg.norm(r)), float(den)


def equilibrium_at_w(
    model: Problem, q0: np.ndarray, lam0: float, w: float, where: str, dof: int | None = None
) -> State:
    """Equilibrium with the control coordinate fixed at ``w``; unknowns q and lam.

    The control coordinate is as in :func:`_dc_step`. The returned state carries the
    path slope (w.r.t. that coordinate) from the last linearisation, one Newton step
    before convergence, so accurate to about the size of that step.
    """
    q = q0.copy()
    if dof is None:
        q[model.control_dof] = model.load_sign * w
    else:
        q[dof] = w
    lam = lam0
    history: list[float] = []
    prev = np.inf
    for _ in range(MAX_ITER):
        dq, dlam, dq_dw, slope, res, den = _dc_step(model, q, lam, dof)
        history.append(res)
        if not (np.all(np.isfinite(dq)) and np.isfinite(dlam)):
            raise ConvergenceError(where, "singular displacement-control system", lam, history)
        q = q + dq
        lam = lam + dlam
        size = max(float(np.max(np.abs(dq))), abs(dlam))
        if _converged(size, prev):
            return State(q, lam, model.w(q), "displacement", slope, dq_dw, np.sign(den))
        prev = size
    raise ConvergenceError(where, f"no convergence in {MAX_ITER} iterations", lam, history)


def dlam_dw(
    model: Problem, q: np.ndarray, lam: float, dof: int | None = None
) -> tuple[float, np.ndarray]:
    """Slope ``d lam / d w`` of the path at an equilibrium, and ``d q / d w``.

    ``w`` is the control displacement, or the raw dof ``dof`` if given.
    """
    _, _, dq_dw, slope, _, _ = _dc_step(model, q, lam, dof)
    return slope, dq_dw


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


def _bordered(
    model: Problem, K: np.ndarray, col: np.ndarray, row: np.ndarray, corner: float, rhs: np.ndarray
) -> np.ndarray:
    """Solve ``[[K, col], [row, corner]] x = rhs`` by block elimination on ``K``.

    ``K`` is singular only exactly at a limit point, which an arc-length step does not
    land on; should it be numerically singular, a dense solve of the bordered matrix
    (regular there) takes over.
    """
    n = model.ndof
    sol = model.solve(K, np.column_stack([rhs[:n], col]))
    a, b = sol[:, 0], sol[:, 1]
    den = corner - row @ b
    if np.all(np.isfinite(sol)) and abs(den) > 1e-10 * (abs(corner) + np.abs(row) @ np.abs(b)):
        x_n = (rhs[n] - row @ a) / den
        return np.append(a - b * x_n, x_n)
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = model.algebra.dense(K)
    A[:n, n] = col
    A[n, :n] = row
    A[n, n] = corner
    return np.linalg.solve(A, rhs)


def _tangent(model: Problem, q: np.ndarray, lam: float, t_prev: np.ndarray) -> np.ndarray:
    """Unit tangent of the path: the null vector of ``[K, -g]``, oriented like ``t_prev``."""
    n = model.ndof
    _, g, K = model.evaluate(q, lam)
    rhs = np.zeros(n + 1)
    rhs[n] = 1.0
    t = _bordered(model, K, -g, t_prev[:n], t_prev[n], rhs)
    return t / np.linalg.norm(t)


#: Largest turn of the path tangent accepted in one arc-length step (cos of 20 deg): a
#: sharper turn means the corrector may have crossed to another part of the path.
MAX_TURN_ANGLE = math.radians(20.0)
MAX_TURN = math.cos(MAX_TURN_ANGLE)


def _arc_correct(model: Problem, x0: np.ndarray, t: np.ndarray, h: float):
    """Newton on ``r(x) = 0`` with the pseudo-arclength constraint ``t.(x - x0) = h``.

    Returns ``(x, history)``, ``x`` None if Newton failed.
    """
    n = model.ndof
    x = x0 + h * t
    history: list[float] = []
    for _ in range(MAX_ITER):
        r, g, K = model.evaluate(x[:n], x[n])
        c = t @ (x - x0) - h
        history.append(float(np.linalg.norm(r)))
        dx = _bordered(model, K, -g, t[:n], t[n], -np.append(r, c))
        x = x + dx
        if not np.all(np.isfinite(x)):
            return None, history
        if np.max(np.abs(dx)) < TOL:
            return x, history
    return None, history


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
    """
    n = model.ndof
    q, lam = start.q.copy(), start.lam
    path = Path([State(q, lam, model.w(q), "arc length")])
    if direction is None:
        _, g, K = model.evaluate(q, lam)
        t = np.append(model.solve(K, g), 1.0)
    else:
        t = np.append(direction[0], direction[1])
    t = _tangent(model, q, lam, t / np.linalg.norm(t))
    path.states[0].tangent = t
    h = ds
    k = 0
    while k < steps:
        x0 = np.append(q, lam)
        x, history = _arc_correct(model, x0, t, h)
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


def min_eigenvalue(model: Problem, q: np.ndarray, lam: float) -> float:
    """Smallest real part of the eigenvalues of the tangent on the free dofs.

    Positive: the equilibrium is stable under the (fixed) pressure ``lam``.
    """
    _, _, K = model.evaluate(q, lam)
    A = model.algebra.dense(K)
    f = model.free
    return float(np.min(np.linalg.eigvals(A[np.ix_(f, f)]).real))


def arc_tangent(st: State, direction: float) -> np.ndarray:
    """Unit tangent ``(dq, dlam)/ds`` of a state, oriented along the path.

    Arc-length states carry it; for a displacement-controlled state it is
    ``(dq/dw, dlam/dw)`` times the sign ``direction`` in which ``w`` was followed.
    """
    if st.tangent is not None:
        return st.tangent
    t = np.append(st.dq_dw, st.slope) * direction
    return t / np.linalg.norm(t)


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

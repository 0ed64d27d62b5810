"""The pseudo-arclength system bordered by the path's tangent: its solve
(:func:`_bordered`, block elimination on the problem's own tangent), the unit tangent
(:func:`_tangent`, :func:`arc_tangent`) and the corrector (:func:`_arc_correct`).
"""

from __future__ import annotations

import math

import numpy as np

from .equilibrium import MAX_ITER, TOL, Problem, State

__all__ = ["arc_tangent", "MAX_TURN", "MAX_TURN_ANGLE"]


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


#: A chord iteration (:func:`_arc_correct` with ``chord``) whose correction shrinks by less
#: than this factor gets a fresh tangent for the next one.
CHORD_RATE = 0.5


def _arc_correct(model: Problem, x0: np.ndarray, t: np.ndarray, h: float, chord: bool = False):
    """Newton on ``r(x) = 0`` with the pseudo-arclength constraint ``t.(x - x0) = h``.

    With ``chord`` the tangent of the first iterate (the predictor) is reused and the
    problem asked for residuals only (``evaluate(q, lam, tangent=False)``): chord
    (modified Newton) iterations, converging linearly at a fraction of the cost where a
    tangent costs several residuals (the multi-harmonic shell: 5 ms against 28 + 11 ms
    CPU with its factorisation). Where a correction shrinks by less than
    :data:`CHORD_RATE` the next iteration takes a fresh tangent and goes on with that; a
    chord correction larger than the one before is undone and retaken with a fresh
    tangent; should the chord iterations fail, Newton's run from the predictor. The
    stopping test is Newton's (the correction below ``TOL``): the converged state's
    error is then below ``CHORD_RATE / (1 - CHORD_RATE) TOL``. (The tangent of the step's
    start, tried first, made the residual grow a hundredfold on the ovalised branch: its
    soft mode turns within a step.)

    Returns ``(x, history)``, ``x`` None if Newton failed.
    """
    if chord:
        x, history = _corrector(model, x0, t, h, True)
        if x is not None:
            return x, history
    return _corrector(model, x0, t, h, False)


def _corrector(model: Problem, x0: np.ndarray, t: np.ndarray, h: float, chord: bool):
    """:func:`_arc_correct`'s iterations: Newton's, or with ``chord`` chord iterations."""
    n = model.ndof
    x = x0 + h * t
    history: list[float] = []
    K = None
    prev = np.inf
    for _ in range(MAX_ITER):
        reused = chord and K is not None
        if reused:
            r, g, _ = model.evaluate(x[:n], x[n], tangent=False)
        else:
            r, g, K = model.evaluate(x[:n], x[n])
        c = t @ (x - x0) - h
        history.append(float(np.linalg.norm(r)))
        dx = _bordered(model, K, -g, t[:n], t[n], -np.append(r, c))
        if not np.all(np.isfinite(dx)):
            return None, history
        size = float(np.max(np.abs(dx)))
        if reused and size > prev:
            K = None  # the chord correction grows: not taken, a fresh tangent here
            continue
        x = x + dx
        if size < TOL:
            return x, history
        if chord and size > CHORD_RATE * prev:
            K = None  # too slow a contraction: a fresh tangent next
        prev = size
    return None, history


def arc_tangent(st: State, direction: float) -> np.ndarray:
    """Unit tangent ``(dq, dlam)/ds`` of a state, oriented along the path.

    Arc-length states carry it; for a displacement-controlled state it is
    ``(dq/dw, dlam/dw)`` times the sign ``direction`` in which ``w`` was followed.
    """
    if st.tangent is not None:
        return st.tangent
    t = np.append(st.dq_dw, st.slope) * direction
    return t / np.linalg.norm(t)

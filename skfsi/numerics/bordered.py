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


def arc_tangent(st: State, direction: float) -> np.ndarray:
    """Unit tangent ``(dq, dlam)/ds`` of a state, oriented along the path.

    Arc-length states carry it; for a displacement-controlled state it is
    ``(dq/dw, dlam/dw)`` times the sign ``direction`` in which ``w`` was followed.
    """
    if st.tangent is not None:
        return st.tangent
    t = np.append(st.dq_dw, st.slope) * direction
    return t / np.linalg.norm(t)

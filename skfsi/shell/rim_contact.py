"""The rim's corner on the lip: a sharp lip's pin and a round edge's constraint.

Once the face's closest point reaches the rim, the contact is the rim's corner on the
lip's side (:func:`rim_corner`): held at a sharp lip's point (:class:`RimPinCap`) or on
the round edge (:class:`RimRoundCap`) (:mod:`skfsi.shell.contact` describes the model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .banded import BW
from .lip import ContactPoint, Lip, _Bordered, _OnTheLip, closest_point


def rim_corner(problem, q: np.ndarray, offset: float):
    """The rim's corner on the lip's side, ``c = X(theta) - offset n(theta)``, and its
    derivatives in the rim node's dofs ``(u_x, u_x', u_r, u_r')``.

    Returns ``(c, dc, d2c, n, t, dofs)``: ``c`` (2,), ``dc`` (2, 4), ``d2c`` (2, 4, 4), the
    rim's unit normal and tangent and the four global dofs. ``n = J a / |a|`` with
    ``a = X'(theta)`` (the slope dofs at the rim node: the Hermite slope there) and ``J``
    the quarter turn, as :func:`closest_point`'s normal.
    """
    e = 4 * problem.elements
    dofs = np.array([e, e + 1, e + 2, e + 3])
    u = problem.to_u(q)
    th = float(problem.theta)
    X = np.array([math.cos(th) - 1.0 + u[e], math.sin(th) + u[e + 2]])
    a = np.array([-math.sin(th) + u[e + 1], math.cos(th) + u[e + 3]])
    m = float(np.hypot(*a))
    t = a / m
    J = np.array([[0.0, -1.0], [1.0, 0.0]])
    n = J @ t
    # dn/da = J (I - t t^T) / m; d2n_i/da_k da_l from n_i = J_ij a_j / m
    P = np.eye(2) - np.outer(t, t)
    dn = J @ P / m
    Ja = J @ a
    d2n = (
        -np.einsum("ik,l->ikl", J, a)
        - np.einsum("il,k->ikl", J, a)
        - np.einsum("i,kl->ikl", Ja, np.eye(2))
        + 3.0 * np.einsum("i,k,l->ikl", Ja, a, a) / (m * m)
    ) / m**3
    c = X - offset * n
    dc = np.zeros((2, 4))
    dc[0, 0] = dc[1, 2] = 1.0
    dc[:, [1, 3]] = -offset * dn
    d2c = np.zeros((2, 4, 4))
    d2c[:, 1::2, 1::2] = -offset * d2n
    return c, dc, d2c, n, t, dofs


def _add_block(K: np.ndarray, dofs: np.ndarray, H: np.ndarray, fixed) -> np.ndarray:
    """``K`` (banded) with the dense block ``H`` added on ``dofs`` (a copy)."""
    K = K.copy()
    for i_loc, i in enumerate(dofs):
        if i in fixed:
            continue
        for j_loc, j in enumerate(dofs):
            if j not in fixed:
                K[BW + i - j, j] += H[i_loc, j_loc]
    return K


@dataclass(frozen=True, eq=False)
class RimPinCap(_OnTheLip):
    """A loaded cap whose rim rests on a sharp lip: the contact point has reached the rim.

    The lip is a ring, the rim an edge: their frictionless contact, a rounded lip's in
    the limit of its radius, holds the rim's corner on the lip (``c(q) = P``, two
    constraints; :func:`rim_corner`, the mid-surface's rim for ``offset = 0``) with a
    force ``f = (f_x, f_r)`` on the shell in any direction that keeps the lip beyond the
    rim and on its concave side: ``f . n >= 0`` and ``f . t <= 0`` at the rim (else the
    face, not the edge, touches: back to :class:`ContactCap`), ``x = (q, f_x, f_r)``.
    """

    problem: object
    lip: Lip
    offset: float = 0.0
    MULTIPLIERS = 2

    def __post_init__(self) -> None:
        if getattr(self.problem, "rim", "free") != "free":
            raise ValueError("lip contact needs the free-rim cap (rim = 'free')")
        if self.lip.radius > 0.0:
            raise ValueError("a lip with a round edge holds the rim by RimRoundCap")

    def evaluate(self, x: np.ndarray, lam: float, tangent: bool = True):
        n = self.problem.ndof
        q, f = x[:n], x[n : n + 2]
        r_s, g_s, K = self.problem.evaluate(q, lam, tangent)
        c = self.c_p
        corner, dc, d2c, _, _, dofs = rim_corner(self.problem, q, self.offset)
        r = np.concatenate([r_s, [0.0, 0.0]])
        r[dofs] -= c * (dc.T @ f)
        r[n : n + 2] = c * (corner - self.lip.point)
        g = np.concatenate([g_s, [0.0, 0.0]])
        if not tangent:
            return r, g, None
        if self.offset > 0.0:
            K = _add_block(K, dofs, -c * np.einsum("i,ikl->kl", f, d2c), self.problem.fixed)
        cols = np.zeros((n, 2))
        cols[dofs] = -c * dc.T
        return r, g, _Bordered(K, cols, -cols.T, np.zeros((2, 2)))

    def point(self, q: np.ndarray) -> ContactPoint:
        """The rim, as a contact point (its frame; the gap is the distance to the lip)."""
        cp = closest_point(self.problem, q, self.lip, float(self.problem.theta))
        return cp

    def frame_force(self, x: np.ndarray) -> tuple[float, float]:
        """``(f . n, f . t)`` of the lip's force on the rim, in the rim's deformed frame."""
        n = self.problem.ndof
        _, _, _, nn, tt, _ = rim_corner(self.problem, x[:n], self.offset)
        f = x[n : n + 2]
        return float(f @ nn), float(f @ tt)

    def reactions(self, x: np.ndarray, lam: float) -> np.ndarray:
        """Support forces on the shell with the lip's force included (pole: index 0)."""
        n = self.problem.ndof
        out = np.array(self.problem.reactions(x[:n], lam), dtype=float)
        _, dc, _, _, _, dofs = rim_corner(self.problem, x[:n], self.offset)
        out[dofs] -= self.c_p * (dc.T @ x[n : n + 2])
        return out


@dataclass(frozen=True, eq=False)
class RimRoundCap(_OnTheLip):
    """A loaded cap whose rim's corner rests on the lip's round edge.

    The corner ``c(q)`` (:func:`rim_corner`) lies on the edge's circle, ``|c - C| = rho``
    (one constraint), and the frictionless edge pushes it along its own normal
    ``e = (c - C) / rho`` with ``f >= 0``: ``x = (q, f)``. The corner slides round the
    edge as the shell deforms. The force is the corner's only while ``e`` lies in the
    corner's normal cone (``e . n >= 0``, ``e . t <= 0``): along ``+t`` the face touches
    instead (:class:`ContactCap`).
    """

    problem: object
    lip: Lip
    offset: float = 0.0
    MULTIPLIERS = 1

    def __post_init__(self) -> None:
        if getattr(self.problem, "rim", "free") != "free":
            raise ValueError("lip contact needs the free-rim cap (rim = 'free')")
        if not self.lip.radius > 0.0:
            raise ValueError("a sharp lip holds the rim by RimPinCap")

    def _phi(self, q: np.ndarray):
        corner, dc, d2c, nn, tt, dofs = rim_corner(self.problem, q, self.offset)
        d = corner - self.lip.point
        rho = float(np.hypot(*d))
        e = d / rho
        grad = e @ dc
        P = np.eye(2) - np.outer(e, e)
        hess = dc.T @ P @ dc / rho + np.einsum("i,ikl->kl", e, d2c)
        return rho - self.lip.radius, grad, hess, e, nn, tt, dofs

    def evaluate(self, x: np.ndarray, lam: float, tangent: bool = True):
        n = self.problem.ndof
        q, f = x[:n], float(x[n])
        r_s, g_s, K = self.problem.evaluate(q, lam, tangent)
        c = self.c_p
        phi, grad, hess, _, _, _, dofs = self._phi(q)
        r = np.append(r_s, 0.0)
        r[dofs] -= c * f * grad
        r[n] = c * phi
        g = np.append(g_s, 0.0)
        if not tangent:
            return r, g, None
        K = _add_block(K, dofs, -c * f * hess, self.problem.fixed)
        col = np.zeros(n)
        col[dofs] = -c * grad
        col[self.problem.fixed] = 0.0
        return r, g, _Bordered(K, col[:, None], -col[None, :], np.zeros((1, 1)))

    def point(self, q: np.ndarray) -> ContactPoint:
        """The rim, as a contact point (its frame; the gap is the distance to the lip)."""
        return closest_point(self.problem, q, self.lip, float(self.problem.theta))

    def direction(self, q: np.ndarray) -> np.ndarray:
        """The edge's normal at the corner, ``e = (c - C) / |c - C|``: the force's direction."""
        return self._phi(q)[3]

    def frame_force(self, x: np.ndarray) -> tuple[float, float]:
        """``(f . n, f . t)`` of the lip's force on the rim, in the rim's deformed frame."""
        n = self.problem.ndof
        _, _, _, e, nn, tt, _ = self._phi(x[:n])
        f = float(x[n]) * e
        return float(f @ nn), float(f @ tt)

    def reactions(self, x: np.ndarray, lam: float) -> np.ndarray:
        """Support forces on the shell with the lip's force included (pole: index 0)."""
        n = self.problem.ndof
        out = np.array(self.problem.reactions(x[:n], lam), dtype=float)
        _, grad, _, _, _, _, dofs = self._phi(x[:n])
        out[dofs] -= self.c_p * float(x[n]) * grad
        return out

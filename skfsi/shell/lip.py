"""The valve's lip and the shell's closest point to it (:mod:`skfsi.shell.contact`).

:class:`Lip` (the ring, its round edge), :func:`closest_point` (the material point of
the meridian nearest to it, the signed gap and its derivatives as
:class:`ContactPoint`), and what every problem of the shell held on the lip shares:
the banded tangent bordered by the constraint's rows (:class:`_OnTheLip`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..checks import ConvergenceError
from .element import hermite
from .loads import Traction

#: Local dofs of one element that interpolate u_x and u_r (node a: 0-3, node b: 4-7).
_IX = np.array([0, 1, 4, 5])
_IR = np.array([2, 3, 6, 7])
#: Closest-point Newton: stop when the step in s is below this (rad).
S_TOL = 1e-13
#: Any traction: its scale is that of every force on the shell (``CapModel.scale_of``).
_UNIT_TRACTION = Traction(np.zeros((1, 1)), np.zeros((1, 1)))


class RimReached(ConvergenceError):
    """The face's contact point slid to the rim: the rim's edge rests on the lip
    (:class:`RimPinCap` takes over)."""


@dataclass(frozen=True)
class Lip:
    """The lip: a rigid ring at ``(x, r)`` in the shell's units (lengths in R, pole at 0).

    ``radius``: the round edge's radius ``rho`` (R; half the wall's thickness, 0: sharp);
    ``(x, r)`` is then the centre of the edge's circle in the meridian plane.
    """

    x: float
    r: float
    radius: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.x) and math.isfinite(self.r) and self.r > 0.0):
            raise ValueError(f"the lip must lie off the axis, got (x, r) = ({self.x}, {self.r})")
        if not (math.isfinite(self.radius) and 0.0 <= self.radius < self.r):
            raise ValueError(
                f"the lip's edge radius = {self.radius} is outside the allowed range [0, r = "
                f"{self.r}) (half the wall's thickness, in R)"
            )

    @property
    def point(self) -> np.ndarray:
        return np.array([self.x, self.r])

    @property
    def front(self) -> np.ndarray:
        """The edge's upstream-most point (the flow's lip)."""
        return np.array([self.x - self.radius, self.r])


@dataclass(frozen=True)
class ContactPoint:
    """The closest point of the meridian to the lip and what the contact needs there.

    ``s`` the material coordinate (colatitude, rad), ``element`` its element, ``gap`` the
    signed normal distance (R), ``n``, ``t`` the unit normal and tangent, ``stretch``
    ``|X'|``, ``kappa`` ``n . X''``, ``N``, ``D`` the element's Hermite values and
    s-derivatives at ``s``, ``at_rim`` whether the closest point is the rim (an end).
    """

    s: float
    element: int
    gap: float
    n: np.ndarray
    t: np.ndarray
    stretch: float
    kappa: float
    N: np.ndarray
    D: np.ndarray
    at_rim: bool
    distance: float

    def dofs(self) -> np.ndarray:
        """Global dofs of the element holding the point (8)."""
        return 4 * self.element + np.arange(8)

    def row(self, v: np.ndarray, deriv: bool = False) -> np.ndarray:
        """The 8-vector ``v . N(s*)`` (or ``v . N'(s*)``) over the element's dofs."""
        B = self.D if deriv else self.N
        out = np.zeros(8)
        out[_IX] = v[0] * B
        out[_IR] = v[1] * B
        return out

    def gap_gradient(self) -> np.ndarray:
        """``dg/dq`` on the element's dofs: ``n . N(s*)``."""
        return self.row(self.n)

    def gap_hessian(self) -> np.ndarray:
        """``d^2 g / dq^2`` on the element's dofs (module docstring)."""
        T = self.row(self.t)
        Np = self.row(self.n, deriv=True)
        a = self.stretch
        D = a * a + self.gap * self.kappa
        return (
            (self.kappa / D) * np.outer(T, T)
            - (a / D) * (np.outer(Np, T) + np.outer(T, Np))
            - (self.gap / D) * np.outer(Np, Np)
        )


def _point(model, u: np.ndarray, s: float):
    """``(X, X', X'', element, N, D)`` of the deformed meridian at the colatitude ``s``."""
    nodes = model.s
    e = int(np.clip(np.searchsorted(nodes, s, side="right") - 1, 0, model.elements - 1))
    L = nodes[e + 1] - nodes[e]
    xi = min(max((s - nodes[e]) / L, 0.0), 1.0)
    N, D, D2 = hermite(xi, L)
    ue = u[4 * e : 4 * e + 8]
    ux, ur = ue[_IX], ue[_IR]
    c, sn = math.cos(s), math.sin(s)
    X = np.array([c - 1.0 + N @ ux, sn + N @ ur])
    X1 = np.array([-sn + D @ ux, c + D @ ur])
    X2 = np.array([-c + D2 @ ux, -sn + D2 @ ur])
    return X, X1, X2, e, N.copy(), D.copy()


def closest_point(model, q: np.ndarray, lip: Lip, s_guess: float | None = None) -> ContactPoint:
    """The point of the deformed meridian nearest to the lip (a local minimum of the distance).

    The nearest of samples along the meridian (8 per element, or ``s_guess``'s
    neighbourhood) starts a Newton iteration on ``(X - P) . X' = 0``, kept within the
    meshed meridian; a minimum at the rim is the rim (``at_rim``).
    """
    u = model.to_u(q)
    P = lip.point
    lo, hi = float(model.s[0]), float(model.theta)
    if s_guess is None:
        samples = np.linspace(lo, hi, 8 * model.elements + 1)
        dist = [np.hypot(*(_point(model, u, s)[0] - P)) for s in samples]
        s = float(samples[int(np.argmin(dist))])
    else:
        s = min(max(float(s_guess), lo), hi)
    for _ in range(50):
        X, X1, X2, *_ = _point(model, u, s)
        d = X - P
        phi = d @ X1
        dphi = X1 @ X1 + d @ X2
        step = -phi / dphi if dphi > 0.0 else -math.copysign(0.1 * (hi - lo), phi)
        s_new = min(max(s + step, lo), hi)
        if abs(s_new - s) < S_TOL:
            s = s_new
            break
        s = s_new
    X, X1, X2, e, N, D = _point(model, u, s)
    a = float(np.hypot(*X1))
    t = X1 / a
    n = np.array([-t[1], t[0]])
    d = X - P
    at_rim = s >= hi - 1e-12 and d @ X1 < 0.0
    gap = float(d @ n)
    distance = float(np.hypot(*d))
    if at_rim:  # the rim, an end: the distance, signed by the side the lip is on
        gap = math.copysign(distance, gap)
    return ContactPoint(s, e, gap, n, t, a, float(n @ X2), N, D, bool(at_rim), distance)


@dataclass(frozen=True)
class _Bordered:
    """The tangent of a contact problem: the shell's band bordered by its multipliers.

    ``[[K, cols], [rows, corner]]``: ``cols`` (n, k), ``rows`` (k, n), ``corner`` (k, k).
    """

    K: np.ndarray
    cols: np.ndarray
    rows: np.ndarray
    corner: np.ndarray


def _bordered_solve(problem, K: _Bordered, b: np.ndarray) -> np.ndarray:
    """Solve the bordered system by block elimination (banded solves, a k x k system)."""
    n = problem.ndof
    k = K.cols.shape[1]
    b = np.asarray(b, dtype=float)
    one = b.ndim == 1
    B = b.reshape(n + k, -1)
    sol = problem.solve(K.K, np.column_stack([B[:n], K.cols]))
    a, V = sol[:, : B.shape[1]], sol[:, B.shape[1] :]
    y = np.linalg.solve(K.corner - K.rows @ V, B[n:] - K.rows @ a)
    x = np.vstack([a - V @ y, y])
    return x[:, 0] if one else x


class _OnTheLip:
    """What :class:`ContactCap` and :class:`RimPinCap` share: a loaded cap (``problem``)
    with ``MULTIPLIERS`` more unknowns, the :class:`~skfsi.numerics.continuation.Problem`
    members delegated to it, the bordered solve."""

    MULTIPLIERS = 1

    @property
    def ndof(self) -> int:
        return self.problem.ndof + self.MULTIPLIERS

    @property
    def control_dof(self) -> int:
        return self.problem.control_dof

    @property
    def load_sign(self) -> float:
        return self.problem.load_sign

    @property
    def free(self) -> np.ndarray:
        n = self.problem.ndof
        return np.concatenate([self.problem.free, n + np.arange(self.MULTIPLIERS)])

    @property
    def c_p(self) -> float:
        """The load scale ``c_p`` of a force field (``CapModel.scale_of`` of a traction)."""
        return self.problem.scale_of(_UNIT_TRACTION)

    def solve(self, K: _Bordered, b: np.ndarray) -> np.ndarray:
        """Solve the bordered system by block elimination (banded solves)."""
        return _bordered_solve(self.problem, K, b)

    def w(self, x: np.ndarray) -> float:
        return self.problem.w(x[: self.problem.ndof])

    def check_physical(self, x: np.ndarray, where: str, lam: float) -> None:
        self.problem.check_physical(x[: self.problem.ndof], where, lam)

    def energy(self, x: np.ndarray) -> float:
        return self.problem.energy(x[: self.problem.ndof])

    def __getattr__(self, name: str):
        return getattr(self.problem, name)

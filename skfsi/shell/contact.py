r"""Unilateral contact of the shell with a rigid ring: the valve's lip.

The snapped cap of the valve rests on the inner tube's lip, a circle that is a point
:math:`P = (x_l, r_l)` in the meridian plane (lengths in ``R``, the pole at ``x = 0``,
as the shell's own coordinates). Contact is frictionless and unilateral:

* the **gap** is the signed distance of the lip from the deformed mid-surface along
  its normal, at the **closest point** :math:`s^*` of the meridian,

  .. math::

      s^* = \arg\min_s |X(s) - P|, \qquad (X(s^*) - P) \cdot X'(s^*) = 0, \qquad
      g = (X(s^*) - P) \cdot n(s^*),

  ``n`` the shell's normal towards the centre of the undeformed sphere (upstream at the
  pole): the lip lies on the ``-n`` side, ``g > 0`` while they are apart. :math:`s^*`
  is a function of the shell's state: the contact point slides along the face as the
  shell deforms (it is recomputed at every evaluation);
* the lip's **force** on the shell is a ring force ``f n(s*)`` per radian, ``f >= 0``,
  in units of ``dp_b R^2`` (the flow's forces per radian at unit ``lam`` are in the same
  units after :func:`skfsi.coupling.traction_from_forces`); the shell's residual gains
  ``- c_p f dg/dq`` (``c_p`` the model's load scale, as for every load);
* **complementarity** ``g >= 0, f >= 0, f g = 0``: a Lagrange multiplier with an
  active set (:func:`contact_equilibrium`): with the contact active, ``g(q) = 0`` is a
  constraint and ``f`` its multiplier; inactive, ``f = 0``. After each converged solve
  the set is checked (an active contact pulling, ``f < 0``, is released; an inactive
  one penetrating, ``g < 0``, is engaged) and the solve repeated; a set that would
  return to one already tried is cycling, which a single contact does only at the
  switch itself, and is reported as an error.

The face and a lip with a wall. The shell has a thickness ``h``: it touches the lip with
its **face**, the mid-surface offset by ``h/2`` along the normal on the lip's side
(``offset`` = h/2 / R; 0 is the mid-surface contact, the limit h -> 0). The lip is the
end of a tube wall of thickness ``t`` centred on ``r = Ri`` (the flow's zero-thickness
tube is its mid-plane), its edge a **full round** of radius ``rho = t/2`` whose centre
:math:`C` is :attr:`Lip.point` (the upstream-most point, the flow's lip, lies ``rho``
upstream of it; ``rho = 0`` is a sharp lip). Offset curves share their normals, so the
closest point of the face to the round edge is the mid-surface's closest point to
:math:`C`, and contact is ``g = offset + rho`` (:attr:`ContactCap.reach`): the gap above
with its derivatives, shifted. Once the closest point reaches the rim, the contact is
the rim's **corner** on the lip's side, :math:`c = X(\theta) - h/2\, n(\theta)`
(:func:`rim_corner`): held at a sharp lip's point (:class:`RimPinCap`, the force in the
corner's normal cone) or on the round edge, ``|c - C| = rho`` with the force along
``(c - C)/rho`` (:class:`RimRoundCap`: the corner slides round the edge).

Linearisation. At the closest point the variation of ``s*`` drops out of the gap's
first variation, :math:`\delta g = n \cdot N(s^*)\, \delta q`. Its second variation
(the consistent tangent of the contact force, which keeps Newton quadratic while the
point slides) is, with ``a = X'``, ``t = a / |a|``, ``kappa = n . X''``,
``D = |a|^2 + g kappa``, ``T = t . N(s*)`` and ``N' = n . N'(s*)`` (rows of the
element's dofs),

.. math::

    \Delta\delta g = \frac{\kappa}{D} T T^\top - \frac{|a|}{D}(N' T^\top + T N'^\top)
        - \frac{g}{D} N' N'^\top .

The constrained system is the shell's banded tangent bordered by one row and column
(the multiplier), solved by block elimination with two banded solves
(:meth:`ContactCap.solve`): the continuation's :func:`~skfsi.numerics.continuation.newton`
and the coupling's load-controlled shell passes take it as they take the bare shell,
since they touch the tangent only through the problem's own ``solve``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..checks import ConvergenceError
from ..numerics.continuation import newton, newton_to_load
from .banded import BW
from .element import hermite
from .loads import Traction

__all__ = [
    "Lip",
    "ContactPoint",
    "ContactCap",
    "RimPinCap",
    "RimRoundCap",
    "RimReached",
    "rim_corner",
    "ContactState",
    "closest_point",
    "contact_equilibrium",
]

#: Local dofs of one element that interpolate u_x and u_r (node a: 0-3, node b: 4-7).
_IX = np.array([0, 1, 4, 5])
_IR = np.array([2, 3, 6, 7])
#: Closest-point Newton: stop when the step in s is below this (rad).
S_TOL = 1e-13
#: A contact force this negative (relative to the largest one seen, or absolute) counts
#: as pulling; a gap this negative (in R) as penetrating: the active set's tolerances.
F_TOL = 1e-12
G_TOL = 1e-12
#: The active set starts in contact where the start's gap is below this (R).
START_GAP = 1e-9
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


@dataclass(frozen=True, eq=False)
class ContactCap(_OnTheLip):
    """A loaded cap (:class:`~skfsi.shell.model.LoadedCap`) pressed against a lip.

    A :class:`~skfsi.numerics.continuation.Problem` for Newton and load control, with one
    more unknown than the shell: ``x = (q, f)``, ``f`` the lip's ring force (module
    docstring). ``active``: the contact constraint ``g(q) = 0`` is on (else ``f = 0``).
    ``s_guess``: where to start the closest-point search.
    """

    problem: object  # LoadedCap (or CapModel) with a free rim
    lip: Lip
    active: bool = True
    s_guess: float | None = None
    #: the face's offset from the mid-surface towards the lip, h/2 / R (0: mid-surface)
    offset: float = 0.0
    _last: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if getattr(self.problem, "rim", "free") != "free":
            raise ValueError("lip contact needs the free-rim cap (rim = 'free')")
        if not (math.isfinite(self.offset) and self.offset >= 0.0):
            raise ValueError(f"offset = {self.offset} is outside the allowed range [0, inf)")

    @property
    def reach(self) -> float:
        """The mid-surface's normal distance from the lip's centre in contact (R)."""
        return self.offset + self.lip.radius

    def point(self, q: np.ndarray) -> ContactPoint:
        """The closest point of the shell ``q`` (the shell's dofs) to the lip."""
        cp = closest_point(self.problem, q, self.lip, self._last.get("s", self.s_guess))
        self._last["s"] = cp.s
        return cp

    def evaluate(self, x: np.ndarray, lam: float, tangent: bool = True):
        n = self.problem.ndof
        q, f = x[:n], float(x[n])
        r_s, g_s, K = self.problem.evaluate(q, lam, tangent)
        c = self.c_p
        r = np.append(r_s, 0.0)
        g = np.append(g_s, 0.0)
        col = np.zeros(n)
        row = np.zeros(n)
        fixed = self.problem.fixed
        if self.active:
            cp = self.point(q)
            if cp.at_rim:
                raise RimReached(
                    "lip contact",
                    f"the contact point reached the rim (s = {cp.s:.6g} rad): the lip slides "
                    "off the shell's face",
                    lam,
                )
            dofs = cp.dofs()
            b = cp.gap_gradient()
            b_full = np.zeros(n)
            b_full[dofs] = b
            b_full[fixed] = 0.0
            r[:n] -= c * f * b_full
            r[n] = c * (cp.gap - self.reach)
            col = -c * b_full
            row = c * b_full
            if tangent:
                H = -c * f * cp.gap_hessian()
                K = K.copy()
                for i_loc, i in enumerate(dofs):
                    if i in fixed:
                        continue
                    for j_loc, j in enumerate(dofs):
                        if j in fixed:
                            continue
                        K[BW + i - j, j] += H[i_loc, j_loc]
            corner = 0.0
        else:
            r[n] = f
            corner = 1.0
        bordered = _Bordered(K, col[:, None], row[None, :], np.array([[corner]]))
        return r, g, (bordered if tangent else None)

    def reactions(self, x: np.ndarray, lam: float) -> np.ndarray:
        """Support forces on the shell with the lip's force included (pole: index 0)."""
        n = self.problem.ndof
        q, f = x[:n], float(x[n])
        out = np.array(self.problem.reactions(q, lam), dtype=float)
        if self.active:
            cp = self.point(q)
            out[cp.dofs()] -= self.c_p * f * cp.gap_gradient()
        return out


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


@dataclass
class ContactState:
    """An equilibrium of the shell against the lip at load ``lam``.

    ``q`` the shell's dofs, ``force`` the lip's ring force per radian (dp_b R^2, >= 0),
    ``point`` the closest point of the mid-surface to the lip's centre (its ``s``),
    ``active`` whether they touch, ``switches`` the active-set changes it took, ``reach``
    the contact's normal distance (:attr:`ContactCap.reach`); :attr:`gap` is the face's
    distance from the lip.
    """

    q: np.ndarray
    lam: float
    force: float
    point: ContactPoint
    active: bool
    switches: int = 0
    reach: float = 0.0

    @property
    def x(self) -> np.ndarray:
        return np.append(self.q, self.force)

    @property
    def gap(self) -> float:
        return self.point.gap - self.reach

    @property
    def s(self) -> float:
        return self.point.s


def contact_equilibrium(
    problem,
    lip: Lip,
    q0: np.ndarray,
    lam: float,
    *,
    force0: float = 0.0,
    lam0: float | None = None,
    active: bool | None = None,
    s_guess: float | None = None,
    where: str = "lip contact",
    solve=None,
    offset: float = 0.0,
) -> ContactState:
    """The equilibrium of ``problem`` (a loaded cap) at load ``lam`` against the lip.

    Newton on the shell and the multiplier (:class:`ContactCap`) for an active set
    (``active``; default: active if the start's gap is not positive), checked after
    convergence and switched where it is violated (module docstring); at most three
    solves. ``(q0, force0)`` is an equilibrium at ``lam0`` if given: load steps carry it
    to ``lam`` (:func:`~skfsi.numerics.continuation.newton_to_load`), else one Newton
    solve; ``solve(contact_cap, x0, lam, where)`` replaces either. Raises
    :class:`~skfsi.checks.ConvergenceError` if Newton fails or the set cycles.
    ``offset``: the face's offset (:class:`ContactCap`; 0: the mid-surface touches).
    """
    start_lam = {"lam": lam0}  # after a switch the start is the last solve's, at lam
    if solve is None:

        def solve(cap, x0, lam, where):
            if start_lam["lam"] is None:
                return newton(cap, x0, lam, where=where)
            return newton_to_load(cap, x0, start_lam["lam"], lam, where=where)

    start = closest_point(problem, q0, lip, s_guess)
    reach = offset + lip.radius
    if active is None:
        active = start.gap - reach <= START_GAP or force0 > 0.0
    tried: list[bool] = []
    x0 = np.append(q0, force0 if active else 0.0)
    s = start.s
    for switches in range(3):
        tried.append(active)
        cap = ContactCap(problem, lip, active, s, offset)
        try:
            x = solve(cap, x0, lam, f"{where} ({'in contact' if active else 'apart'})")
        except ConvergenceError:
            # no equilibrium near the start with this set (e.g. apart, the shell would
            # pass through the lip): the other set, once
            if (not active) in tried:
                raise
            active = not active
            x0 = np.append(q0, force0 if active else 0.0)
            continue
        n = problem.ndof
        cp = cap.point(x[:n])
        force = float(x[n])
        scale = max(abs(force), abs(force0), 1.0)
        if active and force < -F_TOL * scale:
            nxt = False
        elif not active and cp.gap - reach < -G_TOL:
            nxt = True
        else:
            return ContactState(
                x[:n].copy(), lam, force if active else 0.0, cp, active, switches, reach
            )
        if nxt in tried:
            raise ConvergenceError(
                where,
                f"the contact's active set cycles at lam = {lam:.6g} (in contact the lip "
                f"pulls, f = {force:.3g}; apart the shell penetrates it): an equilibrium "
                "at the switch itself",
                lam,
            )
        active = nxt
        x0 = x.copy()
        x0[n] = 0.0
        s = cp.s
        start_lam["lam"] = lam
    raise ConvergenceError(where, "the active set did not settle in 3 solves", lam)

"""The discretised cap: mesh, boundary conditions, residual and tangent.

A :class:`CapModel` is dimensionless (lengths in ``R``); its load parameter is
``lam = dp / dp_b`` with Zoelly's ``dp_b = 2 E (h/R)^2 / sqrt(3 (1 - nu^2))``, so
that snapping happens at ``lam = O(0.1)`` for every thickness.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..checks import ConvergenceError, SkfsiWarning, in_range
from ..limits import H_OVER_R_MAX, H_OVER_R_MIN
from . import banded
from .element import BW, FOLLOWER, GAUSS_X, TRACTION, VOLUME, assemble, hermite_values
from .loads import PRESSURE, Load, Pressure, Traction, VolumePressure

__all__ = ["CapModel", "LoadedCap", "MIN_ELEMENTS", "default_elements"]

MIN_ELEMENTS = 4
#: Elements per bending length N sqrt(h/R) / theta used by default; below
#: UNDER_RESOLVED the path shows spurious early load maxima (dp_s off by ~100 %).
RESOLUTION = 5.0
UNDER_RESOLVED = 2.5


def default_elements(theta: float, h_over_R: float) -> int:
    """Elements that resolve the bending length sqrt(h R): dp_s to ~1e-5.

    ``validation/shell_convergence.py`` shows the error collapsing onto one curve in
    the elements per bending length ``N sqrt(h/R) / theta`` (no membrane locking) and
    falling below 1e-4 from about 4 on; 5 is used, and at least 32 elements, which the
    pole singularity needs for thick shells (h/R = 0.05: 9e-5).
    """
    return int(max(32, math.ceil(RESOLUTION * theta / math.sqrt(h_over_R))))


#: Smallest first element at a point-held pole, rad (see ``CapModel.s``).
POLE_ELEMENT = 0.03
RIMS = ("free", "clamped")
LOADS = ("follower", "volume", "traction")
_NONE = np.zeros((0, 0))


@dataclass(frozen=True)
class CapModel:
    """A spherical cap on cubic Hermite elements.

    Parameters
    ----------
    theta : float
        Opening half-angle, rad, in (0, pi).
    h_over_R : float
        Slenderness h/R, in [1e-5, 0.2].
    nu : float
        Poisson ratio, in (-1, 0.5].
    s_c : float
        Colatitude of the rod-clamped pole region, rad, in [0, theta). The clamped
        region is rigid, so the mesh starts at ``s_c``.
    elements : int
        Number of elements, >= 4.
    rim : {"free", "clamped"}
        ``"free"``: the paper's case, the pole is held (axially and, for ``s_c > 0``,
        clamped), the rim is free and the pressure acts on the concave side.
        ``"clamped"``: the classical benchmark, the rim is clamped, the pole is free
        to move axially and the pressure acts on the convex side.
    load : {"follower", "traction", "volume"}
        ``"follower"``: a uniform pressure ``lam dp_b`` on the concave side, as the
        pressure's virtual work (correct). ``"traction"``: the field ``traction`` times
        ``lam`` (from the flow solver). ``"volume"``: the gradient of the SI's
        enclosed-volume potential, which adds a spurious rim force at a free rim; kept
        only to measure that error.
    traction : (tn, tt) arrays of shape (elements, 4), optional
        For ``load="traction"``: the normal and tangential traction on the shell per unit
        deformed area, in units of ``dp_b``, at the Gauss points :attr:`gauss_s` (functions
        of the material coordinate, so they follow the shell). ``tn`` acts along the
        normal pointing to the centre of the undeformed sphere (upstream), ``tt`` along
        the meridian towards the rim; a uniform pressure on the concave side is
        ``tn = -1, tt = 0``.
    grading : float
        In [0, 1): element size at the rim is ``(1 - grading)`` and at the pole
        ``(1 + grading)`` times the mean.
    """

    theta: float
    h_over_R: float
    nu: float = 0.5
    s_c: float = 0.0
    elements: int = 40
    rim: str = "free"
    load: str = "follower"
    grading: float = 0.5
    traction: tuple[np.ndarray, np.ndarray] | None = field(default=None, compare=False, repr=False)

    @classmethod
    def from_shell(cls, shell, elements: int | None = None, **kw) -> CapModel:
        """The model of a :class:`skfsi.Shell`: its theta, h/R, nu and rod s_c.

        ``elements`` defaults to :func:`~skfsi.shell.default_elements` (the bending
        length resolved); other keywords as the class (``rim``, ``load``, ...).
        """
        n = default_elements(shell.theta, shell.h_over_R) if elements is None else elements
        return cls(
            theta=shell.theta, h_over_R=shell.h_over_R, nu=shell.nu, s_c=shell.s_c, elements=n, **kw
        )

    def __post_init__(self) -> None:
        theta = in_range("theta", self.theta, 0.0, math.pi, unit=" rad", hi_text="pi")
        in_range(
            "h/R",
            self.h_over_R,
            H_OVER_R_MIN,
            H_OVER_R_MAX,
            lo_open=False,
            hi_open=False,
            why="outside the thin-shell model's range",
        )
        in_range("nu", self.nu, -1.0, 0.5, hi_open=False)
        in_range(
            "s_c", self.s_c, 0.0, theta, lo_open=False, unit=" rad", hi_text=f"theta = {theta:.6g}"
        )
        if isinstance(self.elements, bool) or not isinstance(self.elements, int | np.integer):
            raise ValueError(f"elements must be an integer, got {self.elements!r}")
        if self.elements < MIN_ELEMENTS:
            raise ValueError(
                f"elements = {self.elements} is outside the allowed range [{MIN_ELEMENTS}, inf)"
            )
        if self.rim not in RIMS:
            raise ValueError(f"rim = {self.rim!r} is not one of {RIMS}")
        if self.load not in LOADS:
            raise ValueError(f"load = {self.load!r} is not one of {tuple(LOADS)}")
        in_range("grading", self.grading, 0.0, 1.0, lo_open=False)
        if self.load == "traction":
            shape = (self.elements, GAUSS_X.size)
            tr = self.traction
            if tr is None or len(tr) != 2 or any(np.shape(a) != shape for a in tr):
                raise ValueError(
                    f"traction must be a pair (tn, tt) of arrays of shape {shape} "
                    "for load = 'traction'"
                )
            if not all(np.all(np.isfinite(a)) for a in tr):
                raise ValueError("traction must be finite")
            object.__setattr__(self, "traction", tuple(np.ascontiguousarray(a, float) for a in tr))
        per_length = self.elements * math.sqrt(self.h_over_R) / (theta - self.s_c)
        if per_length < UNDER_RESOLVED:
            warnings.warn(
                f"elements = {self.elements} resolves the bending length sqrt(h R) with only "
                f"{per_length:.2g} elements (N sqrt(h/R) / theta < {UNDER_RESOLVED}): expect "
                f"spurious load maxima; use at least "
                f"{math.ceil(UNDER_RESOLVED * (theta - self.s_c) / math.sqrt(self.h_over_R))}",
                SkfsiWarning,
                stacklevel=3,
            )

    # --- discretisation ---------------------------------------------------------

    @cached_property
    def s(self) -> np.ndarray:
        """Node colatitudes from ``s_c`` to ``theta``, graded towards the rim.

        The free rim carries a bending boundary layer of width ~ sqrt(h R), resolved by
        the grading. A point-held pole (``s_c = 0``) is deliberately not refined: there
        the meridional compression of this small-strain model is singular, and elements
        that resolve it (below ~0.02 rad for h/R = 0.02, larger for thicker shells)
        fold the meridian through the axis (see :meth:`check_physical`). Its first
        element is therefore at least ``POLE_ELEMENT`` long; a rod (``s_c > 0``)
        removes the singularity and the floor.
        """
        n = self.elements
        lo = self.s_c
        first = 0.0
        if self.s_c == 0.0:
            first = min(POLE_ELEMENT, self.theta / 8)
            if first > (1.0 + self.grading) * self.theta / n:
                lo, n = first, n - 1
        t = np.linspace(0.0, 1.0, n + 1)
        # d s / d t = 1 + grading cos(pi t): (1 + grading) at the pole, (1 - grading) at the rim
        t = t + self.grading * np.sin(np.pi * t) / np.pi
        s = lo + (self.theta - lo) * t
        return np.concatenate([[0.0], s]) if lo != self.s_c else s

    @property
    def ndof(self) -> int:
        return 4 * (self.elements + 1)

    @cached_property
    def fixed(self) -> np.ndarray:
        """Indices of the constrained dofs (in the rotated basis, see :meth:`to_u`)."""
        last = 4 * self.elements
        if self.rim == "free":
            # pole: u_x = 0 (held), u_x' = 0 and u_r = 0 (symmetry); a rod clamps all.
            pole = [0, 1, 2, 3] if self.s_c > 0 else [0, 1, 2]
            return np.array(pole)
        # classical: symmetric pole free to move axially; rim clamped, the rim
        # node's slope dofs rotated to (tangent, normal) and the normal one fixed.
        pole = [0, 1, 2, 3] if self.s_c > 0 else [1, 2]
        return np.array([*pole, last, last + 2, last + 3])

    @cached_property
    def free(self) -> np.ndarray:
        mask = np.ones(self.ndof, bool)
        mask[self.fixed] = False
        return np.flatnonzero(mask)

    @cached_property
    def _rim_rotation(self) -> np.ndarray | None:
        """For a clamped rim, slope dofs (u_x', u_r') = Rot @ (t-part, n-part)."""
        if self.rim == "free":
            return None
        c, s = math.cos(self.theta), math.sin(self.theta)
        t0 = (-s, c)  # tangent of the reference meridian at the rim
        n0 = (-c, -s)  # normal
        return np.array([[t0[0], n0[0]], [t0[1], n0[1]]])

    def to_u(self, q: np.ndarray) -> np.ndarray:
        """Physical dofs from the solver's dofs (they differ only at a clamped rim)."""
        if self._rim_rotation is None:
            return q
        u = q.copy()
        i = 4 * self.elements
        u[[i + 1, i + 3]] = self._rim_rotation @ q[[i + 1, i + 3]]
        return u

    @cached_property
    def load_sign(self) -> float:
        """+1: pressure on the concave side (downstream push); -1: on the convex side."""
        return 1.0 if self.rim == "free" else -1.0

    @cached_property
    def load_scale(self) -> float:
        """``c_p`` per unit ``lam`` of the model's default load (see :meth:`scale_of`)."""
        return self.scale_of(self.default_load)

    def scale_of(self, load: Load) -> float:
        """``c_p`` per unit ``lam``: 8 (1 - nu^2) (dp/E) / (h/R) with dp = lam dp_b.

        Signed by the side a pressure acts on; a traction field carries its own sign.
        """
        sign = 1.0 if isinstance(load, Traction) else self.load_sign
        return 16.0 * self.h_over_R * math.sqrt((1.0 - self.nu**2) / 3.0) * sign

    @cached_property
    def default_load(self) -> Load:
        """The load used when :meth:`evaluate` is given none (the constructor's ``load``)."""
        if self.load == "traction":
            return Traction(*self.traction)
        return VolumePressure() if self.load == "volume" else PRESSURE

    def loaded(self, load: Load) -> LoadedCap:
        """This model with ``load`` bound: the problem the continuation functions follow."""
        return LoadedCap(self, self._check_load(load))

    def _check_load(self, load: Load | None) -> Load:
        if load is None:
            return self.default_load
        if isinstance(load, Traction):
            if load.tn.shape != (self.elements, GAUSS_X.size):
                raise ValueError(
                    f"traction must have shape ({self.elements}, {GAUSS_X.size}) "
                    f"(elements, Gauss points), got {load.tn.shape}"
                )
        elif not isinstance(load, Pressure | VolumePressure):
            raise ValueError(f"load must be a Pressure, Traction or VolumePressure, got {load!r}")
        return load

    @cached_property
    def gauss_s(self) -> np.ndarray:
        """Colatitudes of the Gauss points, (elements, 4): where a traction is sampled."""
        s = self.s
        return s[:-1, None] + GAUSS_X[None, :] * np.diff(s)[:, None]

    def _assemble(self, q: np.ndarray, tangent: bool, load: Load | None = None):
        load = self._check_load(load)
        tn, tt = (load.tn, load.tt) if isinstance(load, Traction) else (_NONE, _NONE)
        kind = TRACTION if isinstance(load, Traction) else FOLLOWER
        kind = VOLUME if isinstance(load, VolumePressure) else kind
        beta = self.h_over_R**2 / 3.0
        return assemble(self.s, self.to_u(q), self.nu, beta, kind, tangent, tn, tt)

    @cached_property
    def control_dof(self) -> int:
        """Axial dof that displacement control prescribes: the rim, or the pole if clamped."""
        return 4 * self.elements if self.rim == "free" else 0

    def w(self, q: np.ndarray) -> float:
        """Control displacement / R, positive in the direction the load pushes."""
        return self.load_sign * q[self.control_dof]

    # --- residual and tangent ---------------------------------------------------

    def _rotate(self, vec: np.ndarray, band: np.ndarray | None) -> None:
        """Apply the rim rotation to a residual (R^T r) and a banded tangent (R^T K R)."""
        Rot = self._rim_rotation
        if Rot is None:
            return
        i = 4 * self.elements
        idx = np.array([i + 1, i + 3])
        vec[idx] = Rot.T @ vec[idx]
        if band is None:
            return
        # the rotation touches the rim node only: rotate its dense block
        lo = max(0, self.ndof - 8)
        T = np.eye(self.ndof - lo)
        T[np.ix_(idx - lo, idx - lo)] = Rot
        banded.set_dense(band, T.T @ banded.dense(band, lo) @ T, lo)

    def evaluate(self, q: np.ndarray, lam: float, tangent: bool = True, load: Load | None = None):
        """Residual, load vector and tangent at dofs ``q`` and load ``lam``.

        Returns ``(r, g, K)``: ``r = f_int - lam c_p g`` and ``g`` (times ``c_p``)
        with the constrained entries zeroed, and the banded tangent
        ``d r / d q`` with identity rows and columns at the constrained dofs
        (``None`` when ``tangent`` is false). ``load`` defaults to :attr:`default_load`.
        """
        load = self._check_load(load)
        _, f_int, g, K_int, K_g = self._assemble(q, tangent, load)
        c_p = self.scale_of(load)
        cg = c_p * g
        r = f_int - lam * cg
        K = K_int - (lam * c_p) * K_g if tangent else None
        self._rotate(r, K)
        self._rotate(cg, None)
        r[self.fixed] = 0.0
        cg[self.fixed] = 0.0
        if K is not None:
            for i in self.fixed:
                for j in range(max(0, i - BW), min(self.ndof, i + BW + 1)):
                    K[BW + i - j, j] = 0.0
                    K[BW + j - i, i] = 0.0
                K[BW, i] = 1.0
        return r, cg, K

    def energy(self, q: np.ndarray) -> float:
        """Elastic energy in units of pi E h R^2 / (4 (1 - nu^2))."""
        return self._assemble(q, False, PRESSURE)[0]

    def reactions(self, q: np.ndarray, lam: float, load: Load | None = None) -> np.ndarray:
        """Support forces on the shell, ``f_int - lam c_p g`` (zero at free dofs at equilibrium).

        In the energy units per unit length of R; ``reactions[0]`` is the pole's axial
        reaction (the rod's pull).
        """
        load = self._check_load(load)
        _, f_int, g, _, _ = self._assemble(q, False, load)
        return f_int - lam * self.scale_of(load) * g

    def check_physical(self, q: np.ndarray, where: str, lam: float) -> None:
        """Raise ``ConvergenceError`` if the meridian crosses the axis.

        That is r < 0 at a node, or r' < 0 at a point-held pole.

        The energy depends on r only through r^2 and r b_22, so the discrete problem has
        mirror-through-the-axis solutions; a point-held pole, refined too far, can reach
        them through its log-singular compression. Such a state is not a shell.
        """
        u = self.to_u(q)
        r = np.sin(self.s) + u[2::4]
        dr0 = np.cos(self.s[0]) + u[3]
        if np.any(r[1:] <= 0.0) or (self.s_c == 0.0 and dr0 <= 0.0):
            raise ConvergenceError(
                where,
                "unphysical equilibrium: the meridian crosses the axis "
                "near the pole (point-support singularity); use fewer "
                "elements near the pole or a rod radius s_c > 0",
                lam,
            )

    #: The tangent's storage, for :mod:`skfsi.numerics.continuation`: banded.
    algebra = banded.ALGEBRA

    def solve(self, K: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Solve the banded system ``K x = b`` (``b`` may have several columns).

        A singular matrix yields non-finite entries, which the callers turn into a
        :class:`~skfsi.checks.ConvergenceError`. See :func:`skfsi.shell.banded.solve`.
        """
        return banded.solve(K, b)

    def mirrored(self) -> np.ndarray:
        """Dofs of the mirror-inverted cap (x -> -x about the pole plane): an isometry."""
        q = np.zeros(self.ndof)
        s = self.s
        q[0::4] = 2.0 * (1.0 - np.cos(s))  # x_inv - x0 = (1 - cos s) - (cos s - 1)
        q[1::4] = 2.0 * np.sin(s)
        if self._rim_rotation is not None:
            i = 4 * self.elements
            q[[i + 1, i + 3]] = self._rim_rotation.T @ q[[i + 1, i + 3]]
        return q

    def shape(self, q: np.ndarray, per_element: int = 8) -> tuple[np.ndarray, np.ndarray]:
        """Meridian ``(x, r)`` / R of the deformed cap, sampled inside each element."""
        u = self.to_u(q).reshape(-1, 4)  # per node: (u_x, u_x', u_r, u_r')
        xi = np.linspace(0.0, 1.0, per_element, endpoint=False)
        # the kernel's basis at unit length; its slope functions scale with the length
        N1 = hermite_values(xi, 1.0)[0]  # (per_element, 4)
        L = np.diff(self.s)[:, None]  # (elements, 1)
        s = (self.s[:-1, None] + xi[None, :] * L).ravel()
        ux = np.stack([u[:-1, 0], u[:-1, 1], u[1:, 0], u[1:, 1]], axis=1)  # (elements, 4)
        ur = np.stack([u[:-1, 2], u[:-1, 3], u[1:, 2], u[1:, 3]], axis=1)
        scale = np.array([1.0, 0.0, 1.0, 0.0]) + np.array([0.0, 1.0, 0.0, 1.0]) * L
        ux, ur = ux * scale, ur * scale  # the slopes' dofs times the element's length
        xs = np.cos(s) - 1.0 + (ux @ N1.T).ravel()
        rs = np.sin(s) + (ur @ N1.T).ravel()
        xs = np.append(xs, math.cos(self.theta) - 1.0 + u[-1, 0])
        rs = np.append(rs, math.sin(self.theta) + u[-1, 2])
        return xs, rs

    # --- geometry at material points --------------------------------------------

    def interpolation(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where the colatitudes ``s`` fall and the Hermite basis there.

        Returns ``(e, N, D)``: the element of each point (n,), and the 4 cubic Hermite
        functions of that element (value at a, slope at a, value at b, slope at b) and
        their s-derivatives at the points, (n, 4) each. A field ``f`` with nodal values and
        slopes ``f_k`` is ``sum_k N[:, k] f_k[e, k]`` there.
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        lo, hi = self.s[0], self.s[-1]
        if np.any((s < lo - 1e-12) | (s > hi + 1e-12)):
            raise ValueError(f"s must lie in [{lo:.6g}, {hi:.6g}] rad (the meshed meridian)")
        e = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, self.elements - 1)
        L = self.s[e + 1] - self.s[e]
        xi = np.clip((s - self.s[e]) / L, 0.0, 1.0)
        N, D, _ = hermite_values(xi, L)  # the kernels' basis, bit for bit
        return e, N, D

    def _fields(self, q: np.ndarray, s: np.ndarray):
        """``(x, r, x', r')`` of the deformed meridian at colatitudes ``s``, lengths in R."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        u = self.to_u(q).reshape(-1, 4)  # per node: (u_x, u_x', u_r, u_r')
        e, N, D = self.interpolation(s)
        ux = np.column_stack([u[e, 0], u[e, 1], u[e + 1, 0], u[e + 1, 1]])
        ur = np.column_stack([u[e, 2], u[e, 3], u[e + 1, 2], u[e + 1, 3]])
        x = np.cos(s) - 1.0 + (N * ux).sum(axis=1)
        r = np.sin(s) + (N * ur).sum(axis=1)
        dx = -np.sin(s) + (D * ux).sum(axis=1)
        dr = np.cos(s) + (D * ur).sum(axis=1)
        return x, r, dx, dr

    def position(self, q: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Deformed position ``(x, r)`` / R of the material points ``s``, shape (2, n)."""
        x, r, _, _ = self._fields(q, s)
        return np.vstack([x, r])

    def frame(self, q: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Deformed unit normal, unit tangent and stretch at the material points ``s``.

        Returns ``(n, t, J)``: ``t = X' / J`` along the meridian towards the rim, ``n =
        (-r', x') / J`` towards the centre of the undeformed sphere (upstream), the same
        frame in which a :class:`~skfsi.shell.loads.Traction` is given, and ``J = |X'|``
        the meridional stretch; (2, n), (2, n), (n,).
        """
        _, _, dx, dr = self._fields(q, s)
        J = np.hypot(dx, dr)
        return np.vstack([-dr, dx]) / J, np.vstack([dx, dr]) / J, J


@dataclass(frozen=True, eq=False)
class LoadedCap:
    """A :class:`CapModel` with a load bound to it: the problem that continuation follows.

    It is the model with :meth:`evaluate` and :meth:`reactions` using ``load``; every
    other member is the model's.
    """

    model: CapModel
    load: Load

    def evaluate(self, q: np.ndarray, lam: float, tangent: bool = True):
        return self.model.evaluate(q, lam, tangent, self.load)

    def reactions(self, q: np.ndarray, lam: float) -> np.ndarray:
        return self.model.reactions(q, lam, self.load)

    def __getattr__(self, name: str):
        return getattr(self.model, name)

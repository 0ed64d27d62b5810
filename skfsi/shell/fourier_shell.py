"""The cap truncated to the wave numbers ``0, n, ..., (K - 1) n``: a continuation problem.

:class:`FourierShell` is the nonlinear shell in the cos family of those wave numbers
(``U_x, U_r ~ cos m varphi``, ``V ~ sin m varphi``): the residual and its exact tangent
from :func:`~skfsi.shell.harmonic_element.fourier_forms` (sparse, :mod:`.fourier_algebra`),
the state's 3-D surface, and the tangents of the symmetry classes the truncation leaves
out (:func:`symmetry_classes`), watched along a branch for a secondary bifurcation
(:mod:`skfsi.shell.ovalised`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar

import numpy as np
import scipy.sparse as sp

from ..checks import ConvergenceError, integer
from ..limits import HARMONIC_MODES_MAX
from .element import hermite
from .fourier_algebra import ALGEBRA, Assembly, Tangent, TangentAlgebra, constraint_basis
from .harmonic import _traction_arrays
from .harmonic_element import COS, D_ROWS, NODE_DOFS, ODD_MASK, PV, SIN, fourier_forms
from .loads import Load
from .surface import ShellSurface

__all__ = ["FourierShell", "SymmetryClass", "default_nq", "symmetry_classes"]


def default_nq(n: int, harmonics: int) -> int:
    """Quadrature points per period ``2 pi / n`` of the state: ``2 K + 4`` (even).

    validation/ovalised_convergence.py: at K = 6 the limit load with 16 points per period
    differs from 28 and 56 by 2e-5 (the secondary bifurcation's load by 4e-4).
    """
    return 2 * int(harmonics) + 4


@dataclass(frozen=True)
class SymmetryClass:
    """Perturbations of one symmetry class: wave numbers ``ps``, family ``fam`` (COS/SIN)."""

    ps: tuple[int, ...]
    fam: int

    @property
    def name(self) -> str:
        fam = "cos" if self.fam == COS else "sin"
        return f"{fam} m = {', '.join(str(p) for p in self.ps)}"


def symmetry_classes(n: int, harmonics: int) -> list[SymmetryClass]:
    """The classes a branch of wave number ``n`` truncated to ``K`` harmonics leaves out.

    Residues ``j = 0 .. n // 2`` of the wave numbers modulo ``n``, each in both families,
    but the branch's own (``j = 0``, cos); wave numbers ``|j + k n|`` up to ``K n`` (so at
    least as fine as the branch's own, which stops at ``(K - 1) n``).
    """
    top = int(harmonics) * int(n)
    out = []
    for j in range(n // 2 + 1):
        ps = sorted({abs(j + k * n) for k in range(-harmonics - 1, harmonics + 2)} - {-1})
        ps = tuple(p for p in ps if p <= top)
        for fam in (COS, SIN):
            if j == 0 and fam == COS:
                continue
            out.append(SymmetryClass(ps, fam))
    return out


@dataclass(frozen=True, eq=False)
class FourierShell:
    """The cap truncated to the wave numbers ``0, n, ..., (K - 1) n``: a continuation problem.

    Parameters
    ----------
    model : CapModel
        The axisymmetric model: mesh, material, pole and rim.
    n : int
        The wave number of the branch, >= 1.
    harmonics : int
        ``K``, the number of wave numbers kept (>= 2).
    load : Load, optional
        The follower load (default the model's own: a uniform pressure; a
        :class:`~skfsi.shell.loads.Traction` is held as a follower load, the flow's
        response to the shape not modelled).
    nq : int, optional
        Trapezoidal points per period ``2 pi / n`` (even; default :func:`default_nq`).
    pole, edge : str, optional
        The conditions of :func:`~skfsi.shell.harmonic.mode_constraints` (default the
        model's).
    imperfection : array, optional
        A stress-free imperfection: fields of the wave numbers ``0, n, ..., (K - 1) n``
        (shape ``(K, nd)``, 6 dofs per node, lengths in R), the cap's stress-free shape
        the perfect one displaced by them (:func:`~skfsi.shell.harmonic_element.fourier_forms`).
        ``q`` is measured from that shape; the follower load acts on the displaced one.

    The unknowns ``q`` are the free dofs (rotated basis) of every wave number, lengths in R;
    ``lam`` the model's load multiplier (``dp / dp_b``).
    """

    #: Arc-length steps are corrected by chord iterations on the predictor's tangent
    #: (:func:`~skfsi.numerics.bordered._arc_correct`; the step start's diverged): a
    #: residual costs a fifth of a tangent with its factorisation (K = 8, 38 elements:
    #: 5 ms against 28 + 11 ms CPU).
    chord: ClassVar[bool] = True

    model: object
    n: int
    harmonics: int = 4
    load: Load | None = None
    nq: int | None = None
    pole: str | None = None
    edge: str | None = None
    imperfection: np.ndarray | None = None

    def __post_init__(self) -> None:

        integer("n", self.n, 1, HARMONIC_MODES_MAX, why="a harmonic wave number")
        integer("harmonics", self.harmonics, 2, 24, why="wave numbers 0, n, ..., (K-1) n")
        nq = default_nq(self.n, self.harmonics) if self.nq is None else self.nq
        integer("nq", nq, 4, 400, why="trapezoidal points per period of the state")
        if nq % 2:
            raise ValueError(f"nq = {nq} must be even (the state's reflection symmetry)")
        object.__setattr__(self, "nq", int(nq))
        nd = NODE_DOFS * (self.model.elements + 1)
        A0 = np.zeros((0, nd)) if self.imperfection is None else self.imperfection
        A0 = np.ascontiguousarray(A0, dtype=float)
        if A0.shape[0] and A0.shape != (self.harmonics, nd):
            raise ValueError(
                f"imperfection: fields of shape {A0.shape}, expected ({self.harmonics}, {nd})"
            )
        object.__setattr__(self, "_A0", A0)
        if self.load is None:
            object.__setattr__(self, "load", self.model.default_load)

    # --- layout ---------------------------------------------------------------------

    @cached_property
    def ms(self) -> np.ndarray:
        return np.array([j * self.n for j in range(self.harmonics)], dtype=np.int64)

    @cached_property
    def nd(self) -> int:
        """Dofs per wave number (6 per node)."""
        return NODE_DOFS * (self.model.elements + 1)

    @cached_property
    def _basis(self) -> tuple[sp.csc_matrix, list[np.ndarray]]:
        return constraint_basis(self.model, self.ms, COS, self.pole, self.edge)

    @property
    def P(self) -> sp.csc_matrix:
        return self._basis[0]

    @cached_property
    def PT(self) -> sp.csr_matrix:
        return self.P.T.tocsr()

    @cached_property
    def ndof(self) -> int:
        return self.P.shape[1]

    @cached_property
    def free(self) -> np.ndarray:
        return np.arange(self.ndof)

    @cached_property
    def _offsets(self) -> np.ndarray:
        return np.cumsum([0] + [f.size for f in self._basis[1]])

    def full_index(self, h: int, j: int) -> int:
        """The unknown holding full dof ``j`` (6 per node) of wave number ``ms[h]``."""
        free = self._basis[1][h]
        k = int(np.searchsorted(free, j))
        if k >= free.size or free[k] != j:
            raise ValueError(f"dof {j} of wave number {self.ms[h]} is constrained")
        return int(self._offsets[h] + k)

    @cached_property
    def control_dof(self) -> int:
        """The axisymmetric control dof (the rim's ``u_x``, or the apex's if clamped)."""
        j = NODE_DOFS * self.model.elements if self.model.rim == "free" else 0
        return self.full_index(0, j)

    @property
    def load_sign(self) -> float:
        return self.model.load_sign

    @property
    def algebra(self) -> TangentAlgebra:
        return ALGEBRA

    @cached_property
    def c_p(self) -> float:
        return self.model.scale_of(self.load)

    @cached_property
    def _traction(self) -> tuple[np.ndarray, np.ndarray]:

        return _traction_arrays(self.model, self.load)

    def fields(self, q: np.ndarray) -> np.ndarray:
        """``A`` (K, nd): the physical field of every wave number (6 dofs per node)."""
        return (self.P @ q).reshape(self.harmonics, self.nd)

    def from_fields(self, A: np.ndarray) -> np.ndarray:
        """The unknowns of the fields ``A`` (their constrained parts dropped)."""
        return self.PT @ np.ravel(A)

    def from_axisymmetric(self, q_axi: np.ndarray) -> np.ndarray:
        """The unknowns of an axisymmetric state ``q_axi`` of :attr:`model`."""
        A = np.zeros((self.harmonics, self.nd))
        u = self.model.to_u(np.asarray(q_axi, dtype=float))
        for d in range(4):
            A[0, d::NODE_DOFS] = u[d::4]
        return self.from_fields(A)

    # --- the forms --------------------------------------------------------------------

    def _forms(self, q, lam, ps, fam, residual, tangent, P=None):
        model = self.model
        beta = model.h_over_R**2 / 3.0
        tn, tt = self._traction
        A = np.ascontiguousarray(self.fields(q))
        E, R, G, rows, cols, vals = fourier_forms(
            model.s,
            model.nu,
            beta,
            tn,
            tt,
            A,
            self.ms,
            self.n,
            self.nq,
            np.asarray(ps, dtype=np.int64),
            fam,
            float(lam) * self.c_p,
            residual,
            tangent,
            D_ROWS,
            PV,
            ODD_MASK,
            self._A0,
        )
        K = None
        if tangent:
            asm = self._assembly(len(ps), self.P if P is None else P)
            K = asm.tangent(vals)
        return E, R, G, K

    def _assembly(self, npp: int, P: sp.csc_matrix) -> Assembly:
        """The fixed CSC pattern of ``P^T K P`` for ``npp`` wave numbers, cached per ``P``."""
        cache = self.__dict__.setdefault("_assemblies", {})
        key = id(P)
        if key not in cache:
            cache[key] = (Assembly(self.model.elements, npp, self.nd, P), P)
        return cache[key][0]

    def evaluate(self, q: np.ndarray, lam: float, tangent: bool = True):
        """``(r, g, K)``: residual ``r = f_int - lam c_p G``, ``g = -dr/dlam`` and the tangent.

        ``K`` is a :class:`Tangent` (None when ``tangent`` is false).
        """
        _, R, G, K = self._forms(q, lam, self.ms, COS, True, tangent)
        g = self.c_p * (self.PT @ G)
        r = self.PT @ R - lam * g
        return r, g, K

    def solve(self, K: Tangent, b: np.ndarray) -> np.ndarray:
        """Solve ``K x = b`` (NaN where ``K`` is singular)."""
        return K.solve(b)

    def w(self, q: np.ndarray) -> float:
        """The control displacement / R (the axisymmetric part's rim, or apex)."""
        return self.load_sign * float(q[self.control_dof])

    def energy(self, q: np.ndarray) -> float:
        """The varphi-mean elastic energy (units of :func:`fourier_forms`)."""
        return float(self._forms(q, 0.0, self.ms, COS, False, False)[0])

    def check_physical(self, q: np.ndarray, where: str, lam: float) -> None:
        """Raise :class:`ConvergenceError` if the axisymmetric part's meridian crosses the axis."""
        A = self.fields(q)
        s = self.model.s
        r = np.sin(s) + A[0, 2::NODE_DOFS]
        if np.any(r[1:] <= 0.0):
            raise ConvergenceError(where, "unphysical state: the meridian crosses the axis", lam)

    def meridian(self, q: np.ndarray) -> np.ndarray:
        """The meridian at ``varphi = 0`` as dofs of :attr:`model` (``cos m 0 = 1``: the sum).

        For :meth:`CapModel.shape <skfsi.shell.model.CapModel.shape>`: the 3-D shape's
        section through the mode's crest (its circumferential displacement is zero there).
        """
        tot = self.fields(q).sum(axis=0)
        u = np.zeros(self.model.ndof)
        for d in range(4):
            u[d::4] = tot[d::NODE_DOFS]
        Rot = self.model._rim_rotation
        if Rot is not None:  # back to the model's rotated slope dofs at a clamped rim
            i = 4 * self.model.elements
            u[[i + 1, i + 3]] = Rot.T @ u[[i + 1, i + 3]]
        return u

    def surface(
        self, q: np.ndarray, per_element: int = 4, nphi: int = 73
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The deformed 3-D surface ``(X, Y, Z)`` in units of R, shape ``(points, nphi)``.

        ``Z`` along the axis (the flow's direction, the pole at 0), ``X, Y`` across it;
        ``per_element`` points per element along the meridian, ``nphi`` around.
        """

        A = self.fields(q)
        s_nodes = self.model.s
        phi = np.linspace(0.0, 2.0 * np.pi, nphi)
        s_pts, vals = [], []
        for e in range(self.model.elements):
            L = s_nodes[e + 1] - s_nodes[e]
            last = e == self.model.elements - 1
            for t in np.linspace(0.0, 1.0, per_element + 1)[: None if last else -1]:
                N, _, _ = hermite(float(t), L)
                d0 = NODE_DOFS * e
                idx = [d0, d0 + 1, d0 + NODE_DOFS, d0 + NODE_DOFS + 1]
                # (U_x, U_r, V) of every wave number at this point
                vals.append([[A[h, [i + 2 * f for i in idx]] @ N for f in range(3)]
                             for h in range(self.harmonics)])  # fmt: skip
                s_pts.append(s_nodes[e] + t * L)
        s_pts = np.array(s_pts)
        vals = np.array(vals)  # (points, harmonics, 3)
        c = np.cos(np.outer(self.ms, phi))  # (harmonics, nphi)
        sn = np.sin(np.outer(self.ms, phi))
        ux = np.einsum("ph,hk->pk", vals[:, :, 0], c)
        ur = np.einsum("ph,hk->pk", vals[:, :, 1], c)
        v = np.einsum("ph,hk->pk", vals[:, :, 2], sn)
        x = (np.cos(s_pts) - 1.0)[:, None] + ux  # axial, from the undeformed pole
        r = np.sin(s_pts)[:, None] + ur
        X = r * np.cos(phi) - v * np.sin(phi)
        Y = r * np.sin(phi) + v * np.cos(phi)
        return X, Y, -x

    def shell_surface(self, q: np.ndarray) -> ShellSurface:
        """The state ``q`` as a :class:`~skfsi.shell.surface.ShellSurface` (units of R, the
        flow's axes: z along the axis as the flow's x, where :meth:`surface` has -x)."""
        X, Y, Z = self.surface(q)
        X0, Y0, Z0 = self.surface(np.zeros_like(q))
        return ShellSurface(np.stack([X0, Y0, -Z0], axis=-1), np.stack([X, Y, -Z], axis=-1))

    def write_vtu(self, path: str, q: np.ndarray) -> None:
        """Write the surface of state ``q`` as a quad mesh with its displacement (meshio, VTU;
        :meth:`ShellSurface.write_vtu <skfsi.shell.surface.ShellSurface.write_vtu>`)."""
        self.shell_surface(q).write_vtu(path)

    def mirrored(self) -> np.ndarray:
        return self.from_axisymmetric(self.model.mirrored())

    # --- the other symmetry classes ------------------------------------------------------

    @cached_property
    def classes(self) -> list[SymmetryClass]:
        return symmetry_classes(self.n, self.harmonics)

    def _class_basis(self, c: SymmetryClass) -> sp.csc_matrix:
        cache = self.__dict__.setdefault("_class_bases", {})
        if c not in cache:
            cache[c] = constraint_basis(self.model, c.ps, c.fam, self.pole, self.edge)[0]
        return cache[c]

    def class_tangent(self, q: np.ndarray, lam: float, c: SymmetryClass) -> Tangent:
        """The tangent in the perturbations of class ``c`` at the state ``(q, lam)``."""
        return self._forms(q, lam, c.ps, c.fam, False, True, self._class_basis(c))[3]

    @cached_property
    def watched_classes(self) -> list[SymmetryClass]:
        """The classes watched for a secondary bifurcation: every one the truncation leaves
        out but the pattern's rotation's (the sin family of the branch's own wave numbers).

        The phi quadrature breaks the rotation's symmetry to its error, so that class's
        tangent is nearly, not exactly, singular along the whole branch and its bordered
        sign is not robust: it flipped on a finer mesh near the branch's start (level 1),
        at the first coupled state of the 60 deg shell (level 3) and back at w/R 0.364
        where the predictor showed no change, and at 1.02 times the crossing load of the
        53 deg valve shell (level 1). A secondary bifurcation in it would be missed.
        """
        return [c for c in self.classes if not self.holds_rotation(c)]

    def holds_rotation(self, c: SymmetryClass) -> bool:
        """Does class ``c`` hold the pattern's rotation about the axis?"""
        return c.fam == SIN and all(int(m) in c.ps for m in self.ms[1:])

    def rotation_vector(self, q: np.ndarray, c: SymmetryClass) -> np.ndarray | None:
        """The rotation of the pattern about the axis in class ``c`` (None: not in it).

        ``d/dphi_0`` of the state turned by ``phi_0``: ``m A_m`` in the sin family.
        """
        if not self.holds_rotation(c):
            return None
        A = self.fields(q)
        full = np.zeros(len(c.ps) * self.nd)
        for h, m in enumerate(self.ms):
            if m == 0:
                continue
            k = c.ps.index(int(m))
            full[k * self.nd : (k + 1) * self.nd] = m * A[h]
        return self._class_basis(c).T @ full

    def class_sign(self, q: np.ndarray, lam: float, c: SymmetryClass) -> int:
        """Sign of the class tangent's determinant (bordered by the pattern's rotation)."""
        K = self.class_tangent(q, lam, c)
        t = self.rotation_vector(q, c)
        if t is None or not np.any(t):
            return K.sign
        t = t / np.linalg.norm(t)
        # det [[K, t], [t^T, 0]] = -det K (t^T K^-1 t) (the Schur complement on K): K is
        # nearly singular here (the rotation, to the truncation's error), not exactly, so
        # its own LU gives the sign at the cost of one solve; bordered LU only where K is
        # exactly singular (a bordered LU of the dense border cost twice the class's LU)
        sK = K.sign
        if sK != 0:
            schur = -float(t @ K.solve(t))
            if np.isfinite(schur) and schur != 0.0:
                return sK * (1 if schur > 0.0 else -1)
        B = sp.bmat([[K.K, sp.csc_matrix(t[:, None])], [sp.csc_matrix(t[None, :]), None]])
        return Tangent(B.tocsc()).sign

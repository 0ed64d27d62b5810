r"""The ovalised shell: the bifurcated branch of a harmonic bifurcation, to its own snap.

Where the harmonic check (:mod:`.harmonic`) finds a wave number ``n`` that becomes unstable
before the axisymmetric fold, the cap leaves the axisymmetric path there. This module
follows the path it takes instead:

* :class:`FourierShell` is the nonlinear shell truncated to the wave numbers ``0, n, ...,
  (K - 1) n`` of the cos family (``U_x, U_r ~ cos m varphi``, ``V ~ sin m varphi``): the
  residual and its exact tangent from :func:`~skfsi.shell.harmonic_element.fourier_forms`
  (sparse triplets, ``scipy.sparse`` and ``splu``), a problem of the continuation engine
  (:mod:`skfsi.numerics.continuation`) like the axisymmetric
  :class:`~skfsi.shell.model.CapModel`, with its own tangent storage (:data:`ALGEBRA`);
* :func:`ovalised_branch` switches onto the bifurcated branch at the first crossing
  (Koiter's asymptotic state, :func:`~skfsi.shell.harmonic.koiter`, as the predictor) and
  follows it by pseudo-arclength until its load passes a maximum (the ovalised shell's own
  snap), a secondary bifurcation occurs, or the branch returns to the axisymmetric one.

Boundary conditions per wave number are the harmonic check's
(:func:`~skfsi.shell.harmonic.mode_constraints`): at a point-held pole the rod holds the
pole point and clamps its tangent plane in every harmonic ``m >= 1`` (``U_x = U_x' = U_r =
V = 0``, with regularity), and the axisymmetric model's pole (``u_x = u_x' = u_r = 0``) in
``m = 0``. The point-held pole of a thin shell carries a boundary layer; validation/
ovalised_convergence.py shows the limit load's sensitivity to it (a rod of radius ``s_c``).

**Secondary bifurcations.** A limit point of the branch is a zero of the tangent's
eigenvalue in the branch's own symmetry class (the cos family of the multiples of ``n``).
The state, ``2 pi / n`` periodic and symmetric under ``varphi -> -varphi``, leaves the
perturbations split into classes by the residue ``j`` of their wave numbers modulo ``n``
(wave numbers ``|j + k n|``, ``0 <= j <= n / 2``) and by family (cos or sin): these other
classes (the odd harmonics 1, 3, 5, ... of an ``n = 2`` branch among them: ``n = 1`` is the
tilt the pole resists) are watched along the branch by the sign of their tangent's
determinant, truncated at least as finely as the branch's own (wave numbers up to ``K n``).
The sin family of the multiples of ``n`` holds the rotation of the pattern about the axis
(an exact null vector of the untruncated problem): its tangent is bordered with that
vector, whose determinant changes sign only where another eigenvalue crosses.

The follower load is a uniform pressure (level 1) or the axisymmetric state's traction
held as a follower load: the flow's own response to the non-axisymmetric shape is not
modelled.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from ..checks import ConvergenceError
from ..numerics.algebra import SPARSE
from .harmonic_element import COS, D_ROWS, NODE_DOFS, ODD_MASK, PV, SIN, fourier_forms
from .loads import Load
from .surface import ShellSurface

__all__ = [
    "ALGEBRA",
    "COS",
    "SIN",
    "Branch",
    "FourierShell",
    "SymmetryClass",
    "branch_start",
    "Tangent",
    "HARMONICS",
    "PathSnap",
    "default_nq",
    "path_snap",
    "ovalised_branch",
    "symmetry_classes",
]


def default_nq(n: int, harmonics: int) -> int:
    """Quadrature points per period ``2 pi / n`` of the state: ``2 K + 4`` (even).

    validation/ovalised_convergence.py: at K = 6 the limit load with 16 points per period
    differs from 28 and 56 by 2e-5 (the secondary bifurcation's load by 4e-4).
    """
    return 2 * int(harmonics) + 4


#: Harmonics kept by default (0, n, ..., (K - 1) n). validation/ovalised_convergence.py,
#: theta = 60 deg, R/h = 50: the limit load over the fold 0.7182 (K = 4), 0.6524 (6),
#: 0.6475 (8), 0.6472 (10); with K = 4 and 6 a spurious secondary bifurcation in the odd
#: class (at 0.42 and 0.52 of the fold) that K = 8 and 10 do not have (theirs, in the odd
#: sin class, lies just below the limit point: 0.6470, 0.6465).
HARMONICS = 8


def _perm_parity(p: np.ndarray) -> int:
    """+1 or -1: the sign of the permutation ``p``."""
    p = np.asarray(p)
    seen = np.zeros(p.size, bool)
    sign = 1
    for i in range(p.size):
        if seen[i]:
            continue
        j, length = i, 0
        while not seen[j]:
            seen[j] = True
            j = p[j]
            length += 1
        if length % 2 == 0:
            sign = -sign
    return sign


class Tangent:
    """A sparse tangent (CSC) and its LU, factorised once on first use.

    The continuation engine asks a problem for solves with its own tangent; this is the
    tangent of :class:`FourierShell`: ``solve`` (several right-hand sides at once),
    ``sign`` (of the determinant: it flips where one real eigenvalue crosses zero) and
    ``dense`` (for small checks).
    """

    def __init__(self, K: sp.csc_matrix) -> None:
        self.K = K
        self._lu = None
        self.singular = False

    @property
    def lu(self):
        if self._lu is None and not self.singular:
            try:
                # minimum degree on K + K^T: 20 % less fill and time than COLAMD here
                self._lu = splu(self.K, permc_spec="MMD_AT_PLUS_A")
            except RuntimeError:  # "Factor is exactly singular"
                self.singular = True
        return self._lu

    @property
    def shape(self) -> tuple[int, int]:
        return self.K.shape

    def solve(self, b: np.ndarray) -> np.ndarray:
        lu = self.lu
        if lu is None:
            return np.full(np.shape(b), np.nan)
        return lu.solve(np.asarray(b, dtype=float))

    @property
    def sign(self) -> int:
        lu = self.lu
        if lu is None:
            return 0
        d = lu.U.diagonal()
        if np.any(d == 0.0):
            return 0
        neg = int(np.count_nonzero(d < 0.0))
        s = -1 if neg % 2 else 1
        return s * _perm_parity(lu.perm_r) * _perm_parity(lu.perm_c)

    def dense(self) -> np.ndarray:
        return self.K.toarray()

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        return self.K @ x


class TangentAlgebra:
    """The continuation engine's view of a :class:`Tangent` (:mod:`skfsi.numerics.algebra`).

    :data:`skfsi.numerics.algebra.SPARSE` on the matrix; solves reuse the tangent's LU.
    """

    def pinned(self, K: Tangent, i: int) -> Tangent:
        return Tangent(SPARSE.pinned(K.K, i))

    def row(self, K: Tangent, i: int) -> np.ndarray:
        return SPARSE.row(K.K, i)

    def column(self, K: Tangent, j: int) -> np.ndarray:
        return SPARSE.column(K.K, j)

    def shifted(self, K: Tangent, free: np.ndarray, mu: float) -> Tangent:
        return Tangent(SPARSE.shifted(K.K, free, mu))

    def dense(self, K: Tangent) -> np.ndarray:
        return K.dense()

    def solve(self, K: Tangent, b: np.ndarray) -> np.ndarray:
        return K.solve(b)


#: The storage of :class:`FourierShell`'s tangents.
ALGEBRA = TangentAlgebra()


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


def _constraint_basis(model, ps, fam, pole, edge) -> tuple[sp.csc_matrix, list[np.ndarray]]:
    """``P`` (full dofs x free dofs): the free dofs of every wave number, rotated basis.

    The full dofs are numbered ``h * nd + j`` (harmonic-major); ``x_full = P x``. Per wave
    number the conditions of :func:`~skfsi.shell.harmonic.mode_constraints` (the sin
    family of ``m >= 1`` is the cos family turned by a quarter wave: the same conditions);
    the sin family of ``m = 0`` is the torsion alone (``V`` held at the pole, and at a
    clamped rim).
    """
    from .harmonic import mode_constraints

    nd = NODE_DOFS * (model.elements + 1)
    last = NODE_DOFS * model.elements
    blocks = []
    frees = []
    for p in ps:
        if fam == SIN and p == 0:
            rot = []
            fixed = {NODE_DOFS * k + d for k in range(model.elements + 1) for d in range(4)}
            fixed.add(4)
            if (edge or model.rim) == "clamped":
                fixed.add(last + 4)
            fixed = np.array(sorted(fixed))
        else:
            rot, fixed = mode_constraints(model, int(p), pole, edge)
        T = sp.lil_matrix((nd, nd))
        T.setdiag(1.0)
        for i, j, angle in rot:
            c, s = math.cos(angle), math.sin(angle)
            T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
        free = np.setdiff1d(np.arange(nd), fixed)
        blocks.append(T.tocsc()[:, free])
        frees.append(free)
    return sp.block_diag(blocks, format="csc"), frees


class _Assembly:
    """The triplets of :func:`fourier_forms` straight into the CSC data of ``P^T K P``.

    The kernel writes the element matrices in a fixed order (element, wave number, local
    dof, wave number, local dof: rows ``h nd + 6 e + k``), so the reduced tangent's
    pattern and the sparse map ``M`` from the triplet values to its data (the products
    ``P[i, a] P[j, b]`` of the constraint basis) are built once per basis; each tangent is
    then one sparse mat-vec ``M @ vals`` (about 1 ms at K = 8, 38 elements, where the COO
    to CSC conversion, the index sort and the two sparse products took about 25 ms).
    """

    def __init__(self, elements: int, npp: int, nd: int, P: sp.csc_matrix) -> None:
        e = np.arange(elements)[:, None, None, None, None]
        h = np.arange(npp)[None, :, None, None, None]
        k = np.arange(12)[None, None, :, None, None]
        shape = (elements, npp, 12, npp, 12)
        rows = np.broadcast_to(h * nd + NODE_DOFS * e + k, shape).ravel()
        cols = np.broadcast_to(
            np.moveaxis(h, 1, 3) * nd + NODE_DOFS * e + np.moveaxis(k, 2, 4), shape
        ).ravel()
        Pr = P.tocsr()
        Pr.sort_indices()
        ip, ix, pv = Pr.indptr, Pr.indices, Pr.data
        count = np.diff(ip)

        def expand(full):
            # every nonzero P[full[t], a]: (t, a, P[full[t], a])
            c = count[full]
            t = np.repeat(np.arange(full.size), c)
            pos = ip[full][t] + np.arange(t.size) - np.repeat(np.cumsum(c) - c, c)
            return t, ix[pos], pv[pos]

        t1, a, pa = expand(rows)
        t2, b, pb = expand(cols[t1])
        n = P.shape[1]
        key = b.astype(np.int64) * n + a[t2]
        pattern, where = np.unique(key, return_inverse=True)
        self.n = n
        self.indices = (pattern % n).astype(np.int32)
        self.indptr = np.searchsorted(pattern // n, np.arange(n + 1)).astype(np.int32)
        self.M = sp.csr_matrix((pa[t2] * pb, (where, t1[t2])), shape=(pattern.size, rows.size))

    def matrix(self, vals: np.ndarray) -> sp.csc_matrix:
        K = sp.csc_matrix((self.M @ vals, self.indices, self.indptr), shape=(self.n, self.n))
        K.has_sorted_indices = True
        return K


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

    model: object
    n: int
    harmonics: int = 4
    load: Load | None = None
    nq: int | None = None
    pole: str | None = None
    edge: str | None = None
    imperfection: np.ndarray | None = None

    def __post_init__(self) -> None:
        from ..checks import integer
        from ..limits import HARMONIC_MODES_MAX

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
        return _constraint_basis(self.model, self.ms, COS, self.pole, self.edge)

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
        from .harmonic import _traction_arrays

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
            K = Tangent(self._assembly(len(ps), self.P if P is None else P).matrix(vals))
        return E, R, G, K

    def _assembly(self, npp: int, P: sp.csc_matrix) -> _Assembly:
        """The fixed CSC pattern of ``P^T K P`` for ``npp`` wave numbers, cached per ``P``."""
        cache = self.__dict__.setdefault("_assemblies", {})
        key = id(P)
        if key not in cache:
            cache[key] = (_Assembly(self.model.elements, npp, self.nd, P), P)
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
        from .element import hermite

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
            cache[c] = _constraint_basis(self.model, c.ps, c.fam, self.pole, self.edge)[0]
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


# --- the branch ----------------------------------------------------------------------------


@dataclass(frozen=True, repr=False)
class Branch:
    """The bifurcated (ovalised) branch of wave number ``n``, from its bifurcation on.

    Attributes
    ----------
    n, harmonics, nq : int
        The wave number, the harmonics kept (``0, n, ..., (K - 1) n``), the quadrature.
    lam_c : float
        The bifurcation load (``dp / dp_b``); ``b`` Koiter's coefficient there.
    lam, xi, w : arrays
        Along the branch: the load, the amplitude of the mode (its largest normal
        deflection over h, as Koiter's ``xi``), the axisymmetric part's control
        displacement / R.
    end : str
        "limit point", "secondary bifurcation", "returned to the axisymmetric path" or
        "steps exhausted".
    lam_snap : float or None
        The first instability along the branch: its limit point's load (the ovalised
        shell's own snap) or the secondary bifurcation's (the bracket's lower end,
        refined where possible); None if neither was reached.
    secondary : str or None
        The class of a secondary bifurcation (``end == "secondary bifurcation"``).
    """

    n: int
    harmonics: int
    nq: int
    lam_c: float
    b: float
    lam: np.ndarray
    xi: np.ndarray
    w: np.ndarray
    end: str
    lam_snap: float | None
    xi_snap: float | None
    w_snap: float | None
    secondary: str | None
    seconds: float
    evaluations: int
    states: list = field(default_factory=list)
    problem: FourierShell | None = None
    snap_state: object = None
    #: the amplitude of a stress-free imperfection of the mode's shape / h (0: perfect;
    #: :func:`~skfsi.shell.imperfect.imperfect_branch`)
    imperfection: float = 0.0

    def __repr__(self) -> str:
        snap = "none" if self.lam_snap is None else f"{self.lam_snap:.6g}"
        return (
            f"Branch(n = {self.n}, K = {self.harmonics}, lam_c {self.lam_c:.6g}, "
            f"{self.end}: lam {snap}, {len(self.lam)} states)"
        )


#: Relative load tolerance of a secondary bifurcation between two branch states.
SECONDARY_RTOL = 1e-3


def _secondary(prob: FourierShell, a, b, c: SymmetryClass, signs: dict):
    """The secondary bifurcation in class ``c`` between branch states ``a`` and ``b``.

    Bisection (:func:`skfsi.numerics.roots.bracketed_root`) on the class determinant's
    sign in the arc length along ``a``'s tangent, each point placed on the branch by the
    engine's pseudo-arclength corrector, until the bracket's loads agree to
    :data:`SECONDARY_RTOL`; the state on the stable side (``a``'s) is returned.
    """
    from ..numerics.continuation import State, _arc_correct
    from ..numerics.roots import Sample, Tolerance, bracketed_root

    n = prob.ndof
    x0 = np.append(a.q, a.lam)
    t = a.tangent
    if t is None:  # the branch's first state: the chord to the next
        t = np.append(b.q, b.lam) - x0
        t /= np.linalg.norm(t)
    s0 = signs[c]

    def evaluate(h: float, near):
        x, history = _arc_correct(prob, x0, t, h)
        if x is None:
            raise ConvergenceError("secondary bifurcation", "corrector failed", a.lam, history)
        st = State(x[:n], float(x[n]), prob.w(x[:n]), "secondary bifurcation")
        return (1.0 if prob.class_sign(st.q, st.lam, c) == s0 else -1.0), st

    hb = float(t @ (np.append(b.q, b.lam) - x0))
    lo, hi = Sample(0.0, 1.0, a), Sample(hb, -1.0, b)
    tol = Tolerance(done=lambda p, q: abs(p.data.lam - q.data.lam) <= SECONDARY_RTOL * a.lam)
    root = bracketed_root(evaluate, lo, hi, tol, method="bisect", where="secondary bifurcation")
    ends = root.bracket or (lo, hi)
    return next(e.data for e in ends if e.f > 0.0)


#: The largest arc-length step along the branch, in units of its first (``ds``). With 4 the
#: steps grew past the tangent's 20 deg turn and a quarter of them were rejected (theta 60
#: deg, R/h 50, K = 8: 29 corrector runs, 171 evaluations); 2.5: 17 runs, 106 evaluations.
DS_MAX = 2.5

#: Arc-length tolerance of the branch's limit point (in R and lam units): the load's error is
#: of its square (the load is stationary there), and two fewer corrector solves than 1e-10.
LIMIT_TOL = 1e-7


def _limit_point(prob: FourierShell, a, b):
    """The branch's load maximum between states ``a`` and ``b`` (``d lam / d s`` changes sign),
    refined in the arc length by :func:`skfsi.numerics.continuation.limit_point_arc`."""
    from ..numerics.continuation import limit_point_arc

    st = limit_point_arc(prob, a, b, tol=LIMIT_TOL)
    st.method = "maximum"
    return st


def _koiter_fields(point, k, xi: float, harmonics: int, nd: int) -> tuple[np.ndarray, np.ndarray]:
    """Koiter's asymptotic state at amplitude ``xi`` and its derivative in ``xi``: fields."""
    A = np.zeros((harmonics, nd))
    dA = np.zeros((harmonics, nd))
    u = point.model.to_u(point.q)
    for d in range(4):
        A[0, d::NODE_DOFS] = u[d::4]
    A[0] += xi**2 * k.v0
    dA[0] = 2.0 * xi * k.v0
    A[1] = xi * k.mode
    dA[1] = k.mode
    if harmonics > 2:
        A[2] = xi**2 * k.v2n
        dA[2] = 2.0 * xi * k.v2n
    return A, dA


def branch_start(prob: FourierShell, point, k, xi0: float):
    """The branch's first state, at mode amplitude about ``xi0``, and its tangent there.

    Koiter's asymptotic state (:func:`_koiter_fields`) is the predictor; the
    pseudo-arclength corrector of the continuation engine, with zero step along Koiter's
    tangent, places it on the branch. Returns ``(State, tangent)``.
    """
    from ..numerics.continuation import State, _arc_correct

    A, dA = _koiter_fields(point, k, xi0, prob.harmonics, prob.nd)
    x0 = np.append(prob.from_fields(A), k.lam_c * (1.0 + k.b * xi0**2))
    t = np.append(prob.from_fields(dA), 2.0 * k.lam_c * k.b * xi0)
    t /= np.linalg.norm(t)
    x, history = _arc_correct(prob, x0, t, 0.0)
    if x is None:
        raise ConvergenceError(
            f"ovalised branch (n = {prob.n}): the start at xi = {xi0}",
            "Newton failed",
            k.lam_c,
            history,
        )
    nn = prob.ndof
    return State(x[:nn], float(x[nn]), prob.w(x[:nn]), "branch start"), t


def mode_amplitude(prob: FourierShell, point, k) -> Callable[[np.ndarray], float]:
    """``xi(q)``: the amplitude of Koiter's mode ``k.mode`` in the wave-number-n field of
    ``q`` (its mass-weighted projection; the mode's largest normal deflection is h)."""
    from .harmonic import _band_matvec, mode_matrices

    Mn = mode_matrices(point.forms(), prob.n)[1]
    wM = _band_matvec(Mn, k.mode)
    norm = float(k.mode @ wM)

    def amplitude(q: np.ndarray) -> float:
        return float(prob.fields(q)[1] @ wM) / norm

    return amplitude


def mode_norm(prob: FourierShell, k) -> float:
    """The norm of the unknowns of Koiter's mode of amplitude h (the branch's step scale)."""
    mode = np.zeros((prob.harmonics, prob.nd))
    mode[1] = k.mode
    return float(np.linalg.norm(prob.from_fields(mode)))


@dataclass
class Followed:
    """A branch followed by :func:`follow_branch`: its states, how it ended, its snap."""

    states: list
    end: str
    secondary: str | None
    snap: object


def follow_branch(
    prob: FourierShell,
    start,
    t: np.ndarray,
    ds: float,
    steps: int,
    amplitude: Callable[[np.ndarray], float],
    *,
    watch: bool = True,
    xi_return: float | None = None,
    lam_stop: float | None = None,
    ds_max: float | None = None,
    classes: list[SymmetryClass] | None = None,
) -> Followed:
    """Pseudo-arclength from ``start`` (direction ``t``) to the branch's first instability.

    The path of :func:`ovalised_branch` and of the imperfect cap
    (:func:`~skfsi.shell.imperfect.imperfect_branch`): it stops where its load passes a
    maximum (refined: the limit point), where the determinant of a watched symmetry class
    (:attr:`FourierShell.watched_classes`, with ``watch``) changes sign (a secondary
    bifurcation, refined by bisection; it wins where it comes before the maximum), where
    the mode's amplitude falls below ``xi_return`` (the branch returns to the
    axisymmetric path), or above ``lam_stop``, or when the steps run out. ``classes``
    replaces the watched classes.
    """
    from ..numerics.continuation import arc_length

    nn = prob.ndof
    if classes is None:
        classes = prob.watched_classes if watch else []
    signs = {c: prob.class_sign(start.q, start.lam, c) for c in classes}
    seen: dict = {"secondary": None, "class": None, "end": "steps exhausted"}

    def stop(st) -> bool:
        limit = st.tangent is not None and st.tangent[-1] <= 0.0
        if xi_return is not None and not limit and amplitude(st.q) < xi_return:
            seen["end"] = "returned to the axisymmetric path"
            return True
        # the classes are watched on the step that passes the limit point too: a secondary
        # bifurcation just below it (theta 60 deg, R/h 50, K = 8: the odd sin class at
        # 6.5e-4 below the maximum; the odd cos class at 24 elements) must not hide behind it
        for c in classes:
            s = prob.class_sign(st.q, st.lam, c)
            if s != signs[c] and s != 0:
                seen["end"] = "secondary bifurcation"
                seen["secondary"] = c.name
                seen["class"] = c
                seen["limit"] = limit
                return True
        if limit:
            seen["end"] = "limit point"
            return True
        if lam_stop is not None and st.lam > lam_stop:
            seen["end"] = f"load above {lam_stop:.6g}"
            return True
        return False

    path = arc_length(prob, start, ds, steps, direction=(t[:nn], t[nn]), stop=stop,
                      ds_max=ds_max)  # fmt: skip
    states = path.states
    snap_state = None
    prev = states[-2] if len(states) > 1 else None
    if seen["end"] == "limit point" or seen.get("limit"):
        snap_state = _limit_point(prob, prev, states[-1])
        c = seen["class"]
        if c is not None and prob.class_sign(snap_state.q, snap_state.lam, c) == signs[c]:
            # the class changes sign past the maximum: the limit point comes first
            seen["class"] = seen["secondary"] = None
    if seen["class"] is not None:
        # the secondary bifurcation, below the maximum where the step passed both
        end = states[-1] if snap_state is None else snap_state
        snap_state = _secondary(prob, prev, end, seen["class"], signs)
    end = (
        "secondary bifurcation" if seen["class"] is not None
        else "limit point" if snap_state is not None else seen["end"]
    )  # fmt: skip
    return Followed(states, end, seen["secondary"], snap_state)


def ovalised_branch(
    point,
    n: int,
    harmonics: int = HARMONICS,
    *,
    nq: int | None = None,
    koiter_result=None,
    xi0: float = 0.5,
    ds: float | None = None,
    steps: int = 120,
    watch: bool = True,
    lam_stop: float | None = None,
    ds_max: float | None = None,
) -> Branch:
    """Follow the branch that bifurcates from the axisymmetric path at ``point`` in mode ``n``.

    ``point`` is the crossing (a :class:`~skfsi.shell.harmonic.PathPoint` where ``mu_n``
    = 0, e.g. ``check.first.crossing`` of :func:`~skfsi.shell.harmonic.shell_harmonics`).
    Koiter's asymptotic state at amplitude ``xi0`` (in h) is the predictor; the corrector
    places it on the branch (pseudo-arclength normal to Koiter's tangent), then
    pseudo-arclength continuation (:func:`~skfsi.shell.continuation.arc_length`, step
    ``ds`` in units of R and lam, default half the norm of the mode of amplitude h, growing
    to four times that) follows the branch until

    * Koiter's ``b < 0`` (an unstable-symmetric bifurcation: the branch's load falls from
      it): the bifurcation itself is the snap, nothing is followed;
    * its load passes a maximum: the limit point, refined
      (:func:`~skfsi.shell.continuation.limit_points`), is the ovalised shell's snap;
    * with ``watch``, the determinant of a symmetry class the truncation leaves out
      (:func:`symmetry_classes`) changes sign: a secondary bifurcation, bracketed by two
      states (the lower one's load reported);
    * the mode's amplitude falls below ``xi0 / 4``: the branch returns to the
      axisymmetric path;
    * the load exceeds ``lam_stop`` (e.g. a multiple of the axisymmetric fold), or the
      steps run out.
    """
    from .harmonic import koiter

    t0 = time.perf_counter()
    model = point.model
    k = koiter(point, n) if koiter_result is None else koiter_result
    prob = FourierShell(model, int(n), int(harmonics), point.load, nq)
    count = [0]
    evaluate = prob.evaluate

    def counted(q, lam, tangent=True):
        count[0] += 1
        return evaluate(q, lam, tangent)

    object.__setattr__(prob, "evaluate", counted)
    if k.b < 0.0:
        # unstable-symmetric: the branch falls from the bifurcation, which is the snap
        x = np.array([0.0])
        return Branch(
            int(n), prob.harmonics, prob.nq, k.lam_c, k.b, np.array([k.lam_c]), x,
            np.array([point.w]), "unstable bifurcation (b < 0)", k.lam_c, 0.0, point.w,
            None, time.perf_counter() - t0, 0, [], prob, None,
        )  # fmt: skip
    amplitude = mode_amplitude(prob, point, k)
    start, t = branch_start(prob, point, k, xi0)
    if ds is None:  # half the mode of amplitude h per step, four times that at most
        ds = 0.5 * mode_norm(prob, k)
    fol = follow_branch(
        prob, start, t, ds, steps, amplitude, watch=watch, xi_return=0.25 * xi0,
        lam_stop=lam_stop, ds_max=(DS_MAX if ds_max is None else ds_max) * ds,
    )  # fmt: skip
    states, snap_state = fol.states, fol.snap
    lam_snap = xi_snap = w_snap = None
    if snap_state is not None:
        lam_snap, xi_snap, w_snap = snap_state.lam, amplitude(snap_state.q), snap_state.w
    return Branch(
        int(n),
        prob.harmonics,
        prob.nq,
        k.lam_c,
        k.b,
        np.array([s.lam for s in states]),
        np.array([amplitude(s.q) for s in states]),
        np.array([s.w for s in states]),
        fol.end,
        lam_snap,
        xi_snap,
        w_snap,
        fol.secondary,
        time.perf_counter() - t0,
        count[0],
        states,
        prob,
        snap_state,
    )


@dataclass(frozen=True, repr=False)
class PathSnap:
    """The first instability along the path the shell takes, from its harmonic check.

    Attributes
    ----------
    n : int or None
        0: the axisymmetric fold (no wave number crosses before it, or the bifurcated
        branch returns to the axisymmetric path); ``n >= 1``: the ovalised branch's limit
        point or a secondary bifurcation on it; None: the branch was followed to neither
        (``end`` says why) and the fold is reported.
    lam, lam_fold : float
        The snap's load and the axisymmetric fold's (``dp / dp_b``, or the coupled load).
    end : str
        How the branch ended (:attr:`Branch.end`), or why none was followed.
    xi : float or None
        The mode's amplitude at the snap, over h.
    w : float
        The axisymmetric part's control displacement at the snap / R.
    branch : Branch or None
    seconds : float
    """

    n: int | None
    lam: float
    lam_fold: float
    end: str
    xi: float | None
    w: float
    branch: Branch | None
    seconds: float

    @property
    def ratio(self) -> float:
        """The snap's load over the axisymmetric fold's."""
        return self.lam / self.lam_fold

    def __repr__(self) -> str:
        return f"PathSnap(n = {self.n}, {self.ratio:.4g} of the fold: {self.end})"


def path_snap(check, harmonics: int = HARMONICS, koiter_result=None, **kw) -> PathSnap:
    """The snap along the path the shell takes, given its harmonic check ``check``.

    ``check`` is a :class:`~skfsi.shell.harmonic.HarmonicCheck` of an axisymmetric path up
    to its fold. Where no wave number crosses first, the fold is the snap (``n = 0``, no
    further cost). Else the branch of the first crossing is followed
    (:func:`ovalised_branch`, keywords passed on; its load bounded by twice the fold's);
    its limit point, or a secondary bifurcation on it, is the snap.
    """
    t0 = time.perf_counter()
    fold = check.fold
    if check.first is None:
        return PathSnap(0, fold.lam, fold.lam, "no wave number crosses before the fold", None,
                        fold.w, None, 0.0)  # fmt: skip
    first = check.first
    kw.setdefault("lam_stop", 2.0 * fold.lam)
    br = ovalised_branch(first.crossing, first.n, harmonics, koiter_result=koiter_result, **kw)
    if br.lam_snap is not None:
        n, lam, xi, w = first.n, br.lam_snap, br.xi_snap, br.w_snap
    elif br.end.startswith("returned"):
        n, lam, xi, w = 0, fold.lam, None, fold.w
    else:
        n, lam, xi, w = None, fold.lam, None, fold.w
    return PathSnap(n, lam, fold.lam, br.end, xi, w, br, time.perf_counter() - t0)

"""The sparse algebra of :class:`~skfsi.shell.fourier_shell.FourierShell`: its tangent, its
constraint basis and the assembly of the kernel's triplets into ``P^T K P``.

* :class:`Tangent`: a CSC tangent and its LU factors (solves, the determinant's sign):
  banded LAPACK (``dgbtrf``) in the node-major order of :func:`node_order`, SuperLU where
  no order is given;
  :data:`ALGEBRA` the continuation engine's view of it (:mod:`skfsi.numerics.algebra`);
* :func:`constraint_basis`: the free dofs of every wave number in the rotated basis of
  :func:`~skfsi.shell.harmonic.mode_constraints`;
* :class:`Assembly`: the fixed CSC pattern of ``P^T K P`` and the map from the kernel's
  triplet values to its data.
"""

from __future__ import annotations

import math
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.linalg import lapack
from scipy.sparse.linalg import splu

from ..numerics.algebra import SPARSE
from .harmonic import mode_constraints
from .harmonic_element import NODE_DOFS, SIN

__all__ = [
    "ALGEBRA",
    "Assembly",
    "Tangent",
    "TangentAlgebra",
    "band_layout",
    "constraint_basis",
    "node_order",
]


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


def _parity_of_swaps(piv: np.ndarray) -> int:
    """+1 or -1: the sign of LAPACK's row interchanges ``piv`` (row i swapped with piv[i])."""
    return -1 if np.count_nonzero(piv != np.arange(piv.size)) % 2 else 1


class _Banded:
    """LAPACK's banded LU (``dgbtrf``) of ``K[order][:, order]``: solves and the det's sign.

    The multi-harmonic tangent couples every wave number of two neighbouring nodes: in the
    node-major order its band is ``12 K`` wide, and the banded LU costs 0.58 of SuperLU's
    (theta 60 deg, R/h 50, K = 8, 38 elements: 7.9 ms against 13.5 ms CPU, the fill
    included).
    """

    def __init__(self, K: sp.csc_matrix, order: np.ndarray, layout: tuple | None = None) -> None:
        n = K.shape[0]
        kl, ku, pos = band_layout(K, order) if layout is None else layout
        ab = np.zeros((2 * kl + ku + 1, n), order="F")
        ab.ravel(order="K")[pos] = K.data
        lu, piv, info = lapack.dgbtrf(ab, kl, ku, overwrite_ab=1)
        if info < 0:  # pragma: no cover - an argument LAPACK rejects
            raise ValueError(f"dgbtrf: argument {-info} illegal")
        self.singular = info > 0  # U[info-1, info-1] is exactly zero
        self.lu, self.piv, self.kl, self.ku, self.order = lu, piv, kl, ku, order

    def solve(self, b: np.ndarray) -> np.ndarray:
        b = np.asarray(b, dtype=float)
        x, info = lapack.dgbtrs(self.lu, self.kl, self.ku, b[self.order], self.piv)
        out = np.empty_like(x)
        out[self.order] = x
        return out

    @property
    def sign(self) -> int:
        d = self.lu[self.kl + self.ku]
        if np.any(d == 0.0):
            return 0
        # the same permutation of rows and columns leaves the determinant as it is
        s = -1 if np.count_nonzero(d < 0.0) % 2 else 1
        return s * _parity_of_swaps(self.piv)


def band_layout(K: sp.csc_matrix, order: np.ndarray) -> tuple[int, int, np.ndarray]:
    """Where ``K``'s CSC data go in the LAPACK band array of ``K[order][:, order]``.

    Returns ``(kl, ku, pos)``: the half bandwidths and, per stored entry of ``K``, its
    flat index in the Fortran-ordered ``(2 kl + ku + 1, n)`` array of ``dgbtrf``. It
    depends on the pattern alone, so :class:`Assembly` computes it once per pattern: the
    fancy-indexed reordering ``K[order][:, order]`` per factorisation cost a quarter of the
    banded LU's time (K = 8, 38 elements).
    """
    n = K.shape[0]
    inv = np.empty(n, dtype=np.int64)
    inv[order] = np.arange(n)
    r = inv[K.indices]
    c = inv[np.repeat(np.arange(n), np.diff(K.indptr))]
    kl = int(np.max(r - c, initial=0))
    ku = int(np.max(c - r, initial=0))
    return kl, ku, c * (2 * kl + ku + 1) + (kl + ku + r - c)


class _Sparse:
    """SuperLU's factors (``splu``): solves and the determinant's sign."""

    def __init__(self, K: sp.csc_matrix) -> None:
        # minimum degree on K + K^T: 20 % less fill and time than COLAMD here
        self.lu = splu(K, permc_spec="MMD_AT_PLUS_A")
        self.singular = False

    def solve(self, b: np.ndarray) -> np.ndarray:
        return self.lu.solve(np.asarray(b, dtype=float))

    @property
    def sign(self) -> int:
        lu = self.lu
        d = lu.U.diagonal()
        if np.any(d == 0.0):
            return 0
        neg = int(np.count_nonzero(d < 0.0))
        s = -1 if neg % 2 else 1
        return s * _perm_parity(lu.perm_r) * _perm_parity(lu.perm_c)


class Tangent:
    """A sparse tangent (CSC) and its LU, factorised once on first use.

    The continuation engine asks a problem for solves with its own tangent; this is the
    tangent of :class:`FourierShell`: ``solve`` (several right-hand sides at once),
    ``sign`` (of the determinant: it flips where one real eigenvalue crosses zero) and
    ``dense`` (for small checks). With ``order`` (a permutation of the dofs that makes
    ``K`` banded, :func:`node_order`) the LU is LAPACK's banded one, else SuperLU's.
    """

    def __init__(
        self, K: sp.csc_matrix, order: np.ndarray | None = None, layout: tuple | None = None
    ) -> None:
        self.K = K
        self.order = order
        #: :func:`band_layout` of ``K``'s pattern in ``order``, if known (else computed)
        self.layout = layout
        self._lu = None
        self.singular = False

    @property
    def lu(self):
        if self._lu is None and not self.singular:
            try:
                lu = (
                    _Sparse(self.K) if self.order is None
                    else _Banded(self.K, self.order, self.layout)
                )  # fmt: skip
            except RuntimeError:  # SuperLU: "Factor is exactly singular"
                self.singular = True
                return None
            if lu.singular:
                self.singular = True
                return None
            self._lu = lu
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
        return 0 if lu is None else lu.sign

    def dense(self) -> np.ndarray:
        return self.K.toarray()

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        return self.K @ x


class TangentAlgebra:
    """The continuation engine's view of a :class:`Tangent` (:mod:`skfsi.numerics.algebra`).

    :data:`skfsi.numerics.algebra.SPARSE` on the matrix; solves reuse the tangent's LU.
    """

    def pinned(self, K: Tangent, i: int) -> Tangent:
        return Tangent(SPARSE.pinned(K.K, i), K.order)

    def row(self, K: Tangent, i: int) -> np.ndarray:
        return SPARSE.row(K.K, i)

    def column(self, K: Tangent, j: int) -> np.ndarray:
        return SPARSE.column(K.K, j)

    def shifted(self, K: Tangent, free: np.ndarray, mu: float) -> Tangent:
        return Tangent(SPARSE.shifted(K.K, free, mu), K.order)

    def dense(self, K: Tangent) -> np.ndarray:
        return K.dense()

    def solve(self, K: Tangent, b: np.ndarray) -> np.ndarray:
        return K.solve(b)


#: The storage of :class:`FourierShell`'s tangents.
ALGEBRA = TangentAlgebra()


def constraint_basis(model, ps, fam, pole, edge) -> tuple[sp.csc_matrix, list[np.ndarray]]:
    """``P`` (full dofs x free dofs): the free dofs of every wave number, rotated basis.

    The full dofs are numbered ``h * nd + j`` (harmonic-major); ``x_full = P x``. Per wave
    number the conditions of :func:`~skfsi.shell.harmonic.mode_constraints` (the sin
    family of ``m >= 1`` is the cos family turned by a quarter wave: the same conditions);
    the sin family of ``m = 0`` is the torsion alone (``V`` held at the pole, and at a
    clamped rim).
    """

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
        # the identity with 2 x 2 rotations of dof pairs (i, j): built as COO (a LIL
        # matrix's item assignments cost 0.1 s per basis at K = 8)
        diag = np.ones(nd)
        ri, ci, vi = [], [], []
        for i, j, angle in rot:
            c, s = math.cos(angle), math.sin(angle)
            diag[i] = diag[j] = 0.0
            ri += [i, i, j, j]
            ci += [i, j, i, j]
            vi += [c, -s, s, c]
        keep = np.flatnonzero(diag)
        T = sp.coo_matrix(
            (
                np.concatenate([diag[keep], vi]),
                (np.concatenate([keep, ri]), np.concatenate([keep, ci])),
            ),
            shape=(nd, nd),
        )
        free = np.setdiff1d(np.arange(nd), fixed)
        blocks.append(T.tocsc()[:, free])
        frees.append(free)
    return sp.block_diag(blocks, format="csc"), frees


def node_order(P: sp.csc_matrix, nd: int) -> np.ndarray:
    """The free dofs of ``P`` (full dofs ``h nd + j``, 6 per node) ordered node by node.

    Each free dof is a rotation of full dofs of one node and one wave number; in this
    order a tangent couples only neighbouring nodes: banded, half bandwidth below twice
    the free dofs of a node over all wave numbers.
    """
    P = sp.csc_matrix(P)
    first = np.minimum.reduceat(P.indices, P.indptr[:-1])
    return np.lexsort((first, (first % nd) // NODE_DOFS)).astype(np.int64)


class Assembly:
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
        #: the node-major order of the dofs, in which the tangent is banded
        self.order = node_order(P, nd)

    @cached_property
    def layout(self) -> tuple[int, int, np.ndarray]:
        """:func:`band_layout` of the pattern in :attr:`order`."""
        K = sp.csc_matrix(
            (np.ones(self.indices.size), self.indices, self.indptr), shape=(self.n, self.n)
        )
        return band_layout(K, self.order)

    def tangent(self, vals: np.ndarray) -> Tangent:
        """The :class:`Tangent` of the triplet values ``vals`` (banded in :attr:`order`)."""
        return Tangent(self.matrix(vals), self.order, self.layout)

    def matrix(self, vals: np.ndarray) -> sp.csc_matrix:
        K = sp.csc_matrix((self.M @ vals, self.indices, self.indptr), shape=(self.n, self.n))
        K.has_sorted_indices = True
        return K

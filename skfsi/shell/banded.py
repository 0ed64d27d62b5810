"""Banded matrices in LAPACK's general-band (gbsv) layout, and their solve.

The shell's tangent couples dofs at most ``BW`` apart (two cubic Hermite nodes of four
dofs each), so it is stored as an array ``ab`` of shape ``(2 BW + 1, n)`` with

    ``ab[BW + i - j, j] = A[i, j]``  for ``|i - j| <= BW``,

i.e. column ``j`` of ``A`` sits in column ``j`` of ``ab``, the diagonal in row ``BW``.
This is the layout of :func:`scipy.linalg.solve_banded` with ``(l, u) = (BW, BW)`` and,
with ``BW`` rows of fill-in room added on top, of LAPACK's ``dgbsv``.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dgbsv, dpbtrf

from .element import BW

__all__ = [
    "ALGEBRA",
    "BW",
    "BandedAlgebra",
    "col",
    "dense",
    "is_positive_definite",
    "pin",
    "row",
    "set_dense",
    "solve",
]


def row(K: np.ndarray, i: int) -> tuple[slice, np.ndarray]:
    """Row ``i`` of the banded ``K``: ``(columns, values)``, the band's part of the row."""
    n = K.shape[1]
    j0, j1 = max(0, i - BW), min(n, i + BW + 1)
    cols = np.arange(j0, j1)
    return slice(j0, j1), K[BW + i - cols, cols]


def col(K: np.ndarray, j: int) -> np.ndarray:
    """Column ``j`` of the banded ``K`` as a dense vector of length ``n``."""
    n = K.shape[1]
    c = np.zeros(n)
    i0, i1 = max(0, j - BW), min(n, j + BW + 1)
    c[i0:i1] = K[BW + np.arange(i0, i1) - j, j]
    return c


def _band_index(
    lo: int, hi: int, bw: int = BW
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Dense ``(i, j)`` and band ``(bw + i - j, j)`` indices of the band within ``[lo, hi)``."""
    i, j = np.meshgrid(np.arange(lo, hi), np.arange(lo, hi), indexing="ij")
    inside = np.abs(i - j) <= bw
    i, j = i[inside], j[inside]
    return i - lo, j - lo, bw + i - j, j


def dense(K: np.ndarray, lo: int = 0, hi: int | None = None) -> np.ndarray:
    """The block ``A[lo:hi, lo:hi]`` of the banded ``K`` as a dense array (default: all).

    The half bandwidth is ``K``'s own, ``(K.shape[0] - 1) / 2`` (``BW`` for the shell's
    tangent; the harmonic tangents of :mod:`~skfsi.shell.harmonic` are wider).
    """
    hi = K.shape[1] if hi is None else hi
    A = np.zeros((hi - lo, hi - lo))
    di, dj, bi, bj = _band_index(lo, hi, (K.shape[0] - 1) // 2)
    A[di, dj] = K[bi, bj]
    return A


def set_dense(K: np.ndarray, A: np.ndarray, lo: int = 0) -> None:
    """Write the band part of the dense block ``A`` into ``K`` at ``[lo:, lo:]``, in place.

    Entries of ``A`` outside the band are dropped; the caller guarantees they are zero.
    """
    di, dj, bi, bj = _band_index(lo, lo + A.shape[0], (K.shape[0] - 1) // 2)
    K[bi, bj] = A[di, dj]


def pin(K: np.ndarray, i: int, *, copy: bool = True) -> np.ndarray:
    """``K`` with row and column ``i`` replaced by those of the identity.

    The constrained system: the dof ``i`` decouples (``x_i = b_i``). A copy unless
    ``copy`` is false.
    """
    Kc = K.copy() if copy else K
    n = K.shape[1]
    j = np.arange(max(0, i - BW), min(n, i + BW + 1))
    Kc[BW + i - j, j] = 0.0
    Kc[BW + j - i, i] = 0.0
    Kc[BW, i] = 1.0
    return Kc


def solve(K: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve ``K x = b`` for the banded ``K`` (LU with partial pivoting, LAPACK ``dgbsv``).

    ``b`` may have several columns. A singular matrix yields NaN, which the callers
    turn into a :class:`~skfsi.checks.ConvergenceError` with their context.
    """
    ab = np.zeros((3 * BW + 1, K.shape[1]))  # dgbsv needs BW extra rows for the fill-in
    ab[BW:] = K
    x, info = dgbsv(BW, BW, ab, b, overwrite_ab=1)[2:]
    if info > 0:
        return np.full(np.shape(b), np.nan)
    return x


def is_positive_definite(K: np.ndarray) -> bool:
    """Is the symmetric banded ``K`` positive definite? (banded Cholesky, LAPACK ``dpbtrf``)

    Only the upper triangle is read, so ``K`` must be symmetric (the Hessian of an
    energy). O(n BW^2) and unthreaded, where a dense eigenvalue problem is O(n^3) and,
    with a multithreaded BLAS on a loaded machine, 10-100x slower still.
    """
    # rows 0..BW of the gbsv layout are LAPACK's upper symmetric-band layout
    info = dpbtrf(K[: BW + 1], lower=0)[1]
    if info < 0:
        raise ValueError(f"dpbtrf: argument {-info} is invalid")
    return info == 0


class BandedAlgebra:
    """The shell tangent's storage for :mod:`skfsi.numerics.continuation` (its
    :class:`~skfsi.numerics.algebra.Algebra`): LAPACK's general band with ``BW``."""

    def pinned(self, K: np.ndarray, i: int) -> np.ndarray:
        return pin(K, i)

    def row(self, K: np.ndarray, i: int) -> np.ndarray:
        cols, vals = row(K, i)
        out = np.zeros(K.shape[1])
        out[cols] = vals
        return out

    def column(self, K: np.ndarray, j: int) -> np.ndarray:
        return col(K, j)

    def shifted(self, K: np.ndarray, free: np.ndarray, mu: float) -> np.ndarray:
        Ks = K.copy()
        Ks[BW, free] += mu
        return Ks

    def dense(self, K: np.ndarray) -> np.ndarray:
        return dense(K)

    def solve(self, K: np.ndarray, b: np.ndarray) -> np.ndarray:
        return solve(K, b)


#: The algebra of the axisymmetric shell's banded tangent.
ALGEBRA = BandedAlgebra()

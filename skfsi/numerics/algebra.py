"""The linear algebra a continuation asks of its problem's tangent.

:mod:`~skfsi.numerics.continuation` never looks inside a tangent ``K``: it solves with
it (the problem's ``solve``) and asks the problem's :attr:`algebra` for the few other
things it needs — ``K`` with one dof pinned (displacement control), one row and one
column of ``K`` (the bordered systems), ``K`` shifted on its free diagonal (the
Levenberg-Marquardt descent) and a dense copy (the fallback at an exact singularity and
the eigenvalue check). So the storage is the problem's choice: the axisymmetric shell's
tangent is banded (:data:`skfsi.shell.banded.ALGEBRA`), a multi-harmonic shell's is
sparse (:data:`SPARSE`), a small test problem's dense (:data:`DENSE`).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

__all__ = ["DENSE", "SPARSE", "Algebra", "DenseAlgebra", "SparseAlgebra"]


class Algebra(Protocol):
    """What the continuation asks of a tangent ``K`` besides solving with it."""

    def pinned(self, K: Any, i: int) -> Any:
        """``K`` with row and column ``i`` replaced by those of the identity (a copy)."""
        ...

    def row(self, K: Any, i: int) -> np.ndarray:
        """Row ``i`` of ``K`` as a dense vector."""
        ...

    def column(self, K: Any, j: int) -> np.ndarray:
        """Column ``j`` of ``K`` as a dense vector."""
        ...

    def shifted(self, K: Any, free: np.ndarray, mu: float) -> Any:
        """``K + mu I`` on the dofs ``free`` (a copy)."""
        ...

    def dense(self, K: Any) -> np.ndarray:
        """``K`` as a dense array."""
        ...

    def solve(self, K: Any, b: np.ndarray) -> np.ndarray:
        """``K^-1 b`` (``b`` may have columns); NaN where ``K`` is singular."""
        ...


class DenseAlgebra:
    """Tangents stored as dense arrays (small problems, tests)."""

    def pinned(self, K: np.ndarray, i: int) -> np.ndarray:
        Kp = K.copy()
        Kp[i, :] = 0.0
        Kp[:, i] = 0.0
        Kp[i, i] = 1.0
        return Kp

    def row(self, K: np.ndarray, i: int) -> np.ndarray:
        return np.array(K[i, :], dtype=float)

    def column(self, K: np.ndarray, j: int) -> np.ndarray:
        return np.array(K[:, j], dtype=float)

    def shifted(self, K: np.ndarray, free: np.ndarray, mu: float) -> np.ndarray:
        Ks = K.copy()
        Ks[free, free] += mu
        return Ks

    def dense(self, K: np.ndarray) -> np.ndarray:
        return np.asarray(K, dtype=float)

    def solve(self, K: np.ndarray, b: np.ndarray) -> np.ndarray:
        try:
            return np.linalg.solve(K, b)
        except np.linalg.LinAlgError:
            return np.full(np.shape(b), np.nan)


class SparseAlgebra:
    """Tangents stored as scipy sparse matrices, solved by SuperLU (``splu``)."""

    def pinned(self, K: sp.spmatrix, i: int) -> sp.csc_matrix:
        keep = np.ones(K.shape[0])
        keep[i] = 0.0
        D = sp.diags(keep)
        e = sp.csc_matrix(([1.0], ([i], [i])), shape=K.shape)
        return (D @ K @ D + e).tocsc()

    def row(self, K: sp.spmatrix, i: int) -> np.ndarray:
        return np.asarray(sp.csr_matrix(K)[i].toarray()).ravel()

    def column(self, K: sp.spmatrix, j: int) -> np.ndarray:
        return np.asarray(sp.csc_matrix(K)[:, j].toarray()).ravel()

    def shifted(self, K: sp.spmatrix, free: np.ndarray, mu: float) -> sp.csc_matrix:
        d = np.zeros(K.shape[0])
        d[free] = mu
        return (K + sp.diags(d)).tocsc()

    def dense(self, K: sp.spmatrix) -> np.ndarray:
        return K.toarray()

    def solve(self, K: sp.spmatrix, b: np.ndarray) -> np.ndarray:
        try:
            lu = splu(sp.csc_matrix(K))
        except RuntimeError:  # SuperLU: "Factor is exactly singular"
            return np.full(np.shape(b), np.nan)
        return lu.solve(np.asarray(b, dtype=float))


#: The algebra of dense and of sparse tangents.
DENSE = DenseAlgebra()
SPARSE = SparseAlgebra()

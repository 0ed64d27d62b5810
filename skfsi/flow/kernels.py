r"""Numba kernels of the Taylor-Hood assembly: the reduced system's sparsity and values.

An element's local dofs are ``[u_x (nb), u_r (nb), p (nbp)]`` with global numbers
``dofs[e]`` (``2 s + c`` for velocity component ``c`` of scalar dof ``s``, ``n_u + q`` for
pressure dof ``q``); ``free[g]`` is the reduced number of global dof ``g`` (-1: prescribed).
The couplings of the Stokes matrix are ``u_x-u_x``, ``u_r-u_r`` and velocity-pressure
(the components do not couple, pressure-pressure is zero): the sparsity keeps exactly
those, as scikit-fem's assembly does (the LU's ordering and fill depend on it).

:func:`csc_pattern` finds, once per topology, the CSC structure of the free-free block and
where every local entry goes; :func:`scatter` adds the element matrices there, and also
makes the lifting ``-K_fD x_D`` and the residual ``K x``.
"""

from __future__ import annotations

import numpy as np

from .._numba import njit  # cache outside the package: see skfsi._numba

__all__ = ["csc_pattern", "residual", "scatter"]


@njit(cache=True)
def _coupled(a: int, b: int, nb: int) -> bool:
    """Do local dofs ``a`` and ``b`` couple (u_x-u_x, u_r-u_r, velocity-pressure)?"""
    ca = 0 if a < nb else (1 if a < 2 * nb else 2)
    cb = 0 if b < nb else (1 if b < 2 * nb else 2)
    if ca == 2 and cb == 2:
        return False
    if ca == 2 or cb == 2:
        return True
    return ca == cb


@njit(cache=True)
def csc_pattern(dofs: np.ndarray, free: np.ndarray, n: int, nb: int):
    """The free-free block's CSC structure and the data position of each local entry.

    Parameters
    ----------
    dofs : (ne, m) int64
        Global dofs of each element's local dofs.
    free : (N,) int64
        Reduced number of each global dof, -1 if prescribed.
    n : int
        Number of free dofs.
    nb : int
        Scalar velocity functions per element.

    Returns
    -------
    indptr (n + 1,), indices (nnz,), pos (ne, m, m)
        ``pos[e, a, b]`` is the data index of the entry (row ``a``, column ``b``) of element
        ``e``, -1 if it is not free-free or not a coupling.
    """
    ne, m = dofs.shape
    # incidence: for each free dof, the (element, local index) pairs holding it (explicit
    # loops for the running sums, and no sort below: numba's np.cumsum and np.sort cost
    # ~0.5 s and ~1.8 s of the first run's compile, the whole kernel 8.5 s before)
    start = np.zeros(n + 1, dtype=np.int64)
    for e in range(ne):
        for a in range(m):
            f = free[dofs[e, a]]
            if f >= 0:
                start[f + 1] += 1
    for j in range(n):
        start[j + 1] += start[j]
    fill = start[:-1].copy()
    inc_e = np.empty(start[n], dtype=np.int64)
    inc_a = np.empty(start[n], dtype=np.int64)
    for e in range(ne):
        for a in range(m):
            f = free[dofs[e, a]]
            if f >= 0:
                inc_e[fill[f]] = e
                inc_a[fill[f]] = a
                fill[f] += 1
    marker = np.empty(n, dtype=np.int64)
    marker[:] = -1
    # first pass: the number of rows of each column
    indptr = np.zeros(n + 1, dtype=np.int64)
    for j in range(n):
        for t in range(start[j], start[j + 1]):
            e, b = inc_e[t], inc_a[t]
            for a in range(m):
                i = free[dofs[e, a]]
                if i >= 0 and marker[i] != j and _coupled(a, b, nb):
                    marker[i] = j
                    indptr[j + 1] += 1
    for j in range(n):
        indptr[j + 1] += indptr[j]
    # second pass: the pattern is symmetric (_coupled is), so column i's rows are row i's
    # columns; appending each column j to the lists of its rows i, in increasing j,
    # leaves every list sorted
    indices = np.empty(indptr[n], dtype=np.int64)
    marker[:] = -1
    k = indptr[:-1].copy()
    for j in range(n):
        for t in range(start[j], start[j + 1]):
            e, b = inc_e[t], inc_a[t]
            for a in range(m):
                i = free[dofs[e, a]]
                if i >= 0 and marker[i] != j and _coupled(a, b, nb):
                    marker[i] = j
                    indices[k[i]] = j
                    k[i] += 1
    # third pass: where each local entry goes
    loc = np.zeros(n, dtype=np.int64)
    pos = np.empty((ne, m, m), dtype=np.int64)
    pos[:] = -1
    for j in range(n):
        for q in range(indptr[j], indptr[j + 1]):
            loc[indices[q]] = q
        for t in range(start[j], start[j + 1]):
            e, b = inc_e[t], inc_a[t]
            for a in range(m):
                i = free[dofs[e, a]]
                if i >= 0 and _coupled(a, b, nb):
                    pos[e, a, b] = loc[i]
    return indptr, indices, pos


@njit(cache=True)
def scatter(
    L: np.ndarray,
    M: np.ndarray,
    B: np.ndarray,
    dofs: np.ndarray,
    free: np.ndarray,
    pos: np.ndarray,
    nnz: int,
    n: int,
    x: np.ndarray,
):
    """The free-free block's data and the lifting ``-K_fD x_D``.

    ``L``, ``M`` (ne, nb, nb) and ``B`` (ne, nbp, nb, 2): the element matrices of
    :meth:`~skfsi.flow.taylor_hood.TaylorHood.element_matrices`; the element matrix is
    ``[[L, 0, -B_x^T], [0, L + M, -B_r^T], [-B_x, -B_r, 0]]``. ``x`` (N,): the prescribed
    values in a full vector.
    """
    ne, nb = L.shape[0], L.shape[1]
    nbp = B.shape[1]
    data = np.zeros(nnz)
    lift = np.zeros(n)
    for e in range(ne):
        for c in range(2):
            for i in range(nb):
                a = c * nb + i
                fa = free[dofs[e, a]]
                for j in range(nb):
                    b = c * nb + j
                    v = L[e, i, j] + M[e, i, j] if c == 1 else L[e, i, j]
                    p = pos[e, a, b]
                    if p >= 0:
                        data[p] += v
                    elif fa >= 0:
                        gb = dofs[e, b]
                        if free[gb] < 0:
                            lift[fa] -= v * x[gb]
        for k in range(nbp):
            a = 2 * nb + k
            ga = dofs[e, a]
            fa = free[ga]
            for c in range(2):
                for i in range(nb):
                    b = c * nb + i
                    gb = dofs[e, b]
                    fb = free[gb]
                    v = -B[e, k, i, c]
                    p = pos[e, a, b]
                    if p >= 0:
                        data[p] += v
                        data[pos[e, b, a]] += v
                    else:
                        if fa >= 0 and fb < 0:
                            lift[fa] -= v * x[gb]
                        if fb >= 0 and fa < 0:
                            lift[fb] -= v * x[ga]
    return data, lift


@njit(cache=True)
def residual(L: np.ndarray, M: np.ndarray, B: np.ndarray, dofs: np.ndarray, x: np.ndarray, N: int):
    """``K x`` for the full vector ``x`` (N,) from the element matrices (as :func:`scatter`)."""
    ne, nb = L.shape[0], L.shape[1]
    nbp = B.shape[1]
    res = np.zeros(N)
    for e in range(ne):
        for c in range(2):
            for i in range(nb):
                ga = dofs[e, c * nb + i]
                acc = 0.0
                for j in range(nb):
                    v = L[e, i, j] + M[e, i, j] if c == 1 else L[e, i, j]
                    acc += v * x[dofs[e, c * nb + j]]
                res[ga] += acc
        for k in range(nbp):
            ga = dofs[e, 2 * nb + k]
            for c in range(2):
                for i in range(nb):
                    gb = dofs[e, c * nb + i]
                    v = -B[e, k, i, c]
                    res[ga] += v * x[gb]
                    res[gb] += v * x[ga]
    return res

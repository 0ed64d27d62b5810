r"""The Taylor-Hood assembly's index work: the reduced system's sparsity and values.

An element's local dofs are ``[u_x (nb), u_r (nb), p (nbp)]`` with global numbers
``dofs[e]`` (``2 s + c`` for velocity component ``c`` of scalar dof ``s``, ``n_u + q`` for
pressure dof ``q``); ``free[g]`` is the reduced number of global dof ``g`` (-1: prescribed).
The couplings of the Stokes matrix are ``u_x-u_x``, ``u_r-u_r`` and velocity-pressure
(the components do not couple, pressure-pressure is zero): the sparsity keeps exactly
those, as scikit-fem's assembly does (the LU's ordering and fill depend on it).

:func:`csc_pattern` finds, once per topology, the CSC structure of the free-free block and
where every local entry goes; :func:`scatter` adds the element matrices there, and also
makes the lifting ``-K_fD x_D`` and the residual ``K x``.

numpy and scipy, not numba kernels (they were until the first run's compile was
measured: 2.6 s CPU of the main job's, ``validation/bench_compile.py``): a topology's
pattern costs ~25 ms and its scatter plan ~20 ms once, a scatter then 0.65 ms (the
kernels: 4, 0.45 ms), on the Fig. 1c mesh (1760 elements). Every sum is taken in the
order the kernels' element loops took it: the results are theirs bit for bit.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["csc_pattern", "residual", "scatter"]


def _coupling(m: int, nb: int) -> np.ndarray:
    """(m, m) bool: do local dofs ``a`` and ``b`` couple (u_x-u_x, u_r-u_r, velocity-pressure)?"""
    comp = np.minimum(np.arange(m) // nb, 2)  # 0: u_x, 1: u_r, 2: p
    ca, cb = comp[:, None], comp[None, :]
    return ((ca == 2) ^ (cb == 2)) | ((ca == cb) & (ca < 2))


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
        ``e``, -1 if it is not free-free or not a coupling. Rows sorted in each column.
    """
    ne, m = dofs.shape
    f = free[dofs]  # (ne, m)
    ok = _coupling(m, nb)[None] & (f[:, :, None] >= 0) & (f[:, None, :] >= 0)
    # column-major keys: the sorted unique ones are the CSC order
    key = f[:, None, :] * np.int64(n) + f[:, :, None]
    keys, where = np.unique(key[ok], return_inverse=True)
    indices = keys % n
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(keys // n, minlength=n), out=indptr[1:])
    pos = np.full((ne, m, m), -1, dtype=np.int64)
    pos[ok] = where.ravel()
    return indptr, indices, pos


def _element_blocks(nb: int, nbp: int):
    """The local (a, b) of an element's velocity block entries ``(c, i, j)`` and of its
    velocity-pressure entries ``(k, i, c)`` (the order of ``L``, ``M`` and ``B``)."""
    c, i, j = np.meshgrid(np.arange(2), np.arange(nb), np.arange(nb), indexing="ij")
    va, vb = (c * nb + i).ravel(), (c * nb + j).ravel()
    k, i, c = np.meshgrid(np.arange(nbp), np.arange(nb), np.arange(2), indexing="ij")
    pa, pb = (2 * nb + k).ravel(), (c * nb + i).ravel()
    return va, vb, pa, pb


class _ScatterPlan:
    """Where :func:`scatter`'s values go, found once per pattern (``pos``).

    The values of all elements in one vector, ``[L, L + M, B]`` raveled (element by
    element): the data is ``S @ values`` with ``S`` (nnz, n_values) of entries +-1, whose
    rows hold their terms by increasing value index, i.e. element by element (an entry
    gets one term per element): the sums of an element loop, in its order. The lifting's
    terms (free rows, prescribed columns) are listed in that loop's order too.
    """

    def __init__(self, dofs, free, pos, nnz: int, nb: int, nbp: int) -> None:
        ne = dofs.shape[0]
        va, vb, pa, pb = _element_blocks(nb, nbp)
        nv, npv = va.size, pa.size
        e = np.arange(ne)[:, None]
        # value index of each term, and its place in the matrix (-1: not free-free)
        t, half = np.arange(nv), nv // 2  # L's entries of all elements, then L + M's
        v_index = np.concatenate(
            [e * half + t % half + (t >= half) * (ne * half)]
            + [ne * nv + e * npv + np.arange(npv)] * 2,
            axis=1,
        )
        place = np.concatenate([pos[:, va, vb], pos[:, pa, pb], pos[:, pb, pa]], axis=1)
        sign = np.concatenate([np.ones(nv), -np.ones(2 * npv)])
        inside = place >= 0
        self.S = sp.csr_matrix(
            (np.broadcast_to(sign, place.shape)[inside], (place[inside], v_index[inside])),
            shape=(nnz, ne * (nv + npv)),
        )
        self.S.sort_indices()  # sorted already: the terms came element by element
        # the lifting: the element loop's terms -v x[g_b] of free row a, prescribed column
        # b, in its order (velocity (c, i, j); per velocity-pressure (k, c, i) the
        # pressure row's term, then the velocity row's)
        rank = np.empty(npv, dtype=np.int64)  # the loop's place of each (k, i, c) entry
        rank[np.lexsort((pb % nb, pb // nb, pa))] = np.arange(npv)
        # only elements with a prescribed dof have lifting terms
        fd = free[dofs]
        bnd = np.flatnonzero((fd < 0).any(axis=1))
        fd, gd = fd[bnd], dofs[bnd]
        f_a = np.concatenate([fd[:, va], fd[:, pa], fd[:, pb]], axis=1)
        f_b = np.concatenate([fd[:, vb], fd[:, pb], fd[:, pa]], axis=1)
        g_b = np.concatenate([gd[:, vb], gd[:, pb], gd[:, pa]], axis=1)
        seq = np.argsort(np.concatenate([np.arange(nv), nv + 2 * rank, nv + 2 * rank + 1]))
        term = ((f_a >= 0) & (f_b < 0))[:, seq]
        sgn = np.broadcast_to(-sign[seq], term.shape)
        self.target, self.g_b = f_a[:, seq][term], g_b[:, seq][term]
        self.v_index, self.sign = v_index[bnd][:, seq][term], sgn[term]

    def __call__(self, L, M, B, x, n: int):
        values = np.concatenate([L.ravel(), (L + M).ravel(), B.ravel()])
        data = self.S @ values
        lift = np.bincount(self.target, self.sign * (values[self.v_index] * x[self.g_b]), n)
        return data, lift


#: The plans of the last 4 patterns (a coupled threshold meshes ~4 topologies), by
#: ``id(pos)``, with ``pos`` kept (the id stays its): ~7 MB each on the Fig. 1c mesh.
_PLANS: dict[int, tuple[np.ndarray, _ScatterPlan]] = {}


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
    values in a full vector. Each sum is taken in an element loop's order
    (:class:`_ScatterPlan`).
    """
    got = _PLANS.get(id(pos))
    if got is None or got[0] is not pos:
        if len(_PLANS) >= 4:
            _PLANS.pop(next(iter(_PLANS)), None)
        got = _PLANS[id(pos)] = (pos, _ScatterPlan(dofs, free, pos, nnz, L.shape[1], B.shape[1]))
    return got[1](L, M, B, x, n)


def residual(L: np.ndarray, M: np.ndarray, B: np.ndarray, dofs: np.ndarray, x: np.ndarray, N: int):
    """``K x`` for the full vector ``x`` (N,) from the element matrices (as :func:`scatter`)."""
    ne, nb = L.shape[0], L.shape[1]
    nbp = B.shape[1]
    xl = x[dofs]  # (ne, m)
    vv = np.stack([L, L + M], axis=1)  # (ne, 2, nb, nb): the u_x and u_r blocks
    xv = xl[:, : 2 * nb].reshape(ne, 2, 1, nb)
    acc = vv[..., 0] * xv[..., 0]
    for j in range(1, nb):  # the row sums term by term, as the element loop took them
        acc = acc + vv[..., j] * xv[..., j]
    pv = -np.swapaxes(B, 2, 3).reshape(ne, nbp, 2 * nb)  # at (k, c, i)
    xp, xu = xl[:, 2 * nb :, None], xl[:, None, : 2 * nb]
    # per element: the velocity rows (c, i), then per (k, c, i) the pressure row's term and
    # the velocity row's
    target = np.concatenate(
        [
            dofs[:, : 2 * nb],
            np.stack(
                [
                    np.repeat(dofs[:, 2 * nb :, None], 2 * nb, axis=2),
                    np.broadcast_to(dofs[:, None, : 2 * nb], (ne, nbp, 2 * nb)),
                ],
                axis=3,
            ).reshape(ne, -1),
        ],
        axis=1,
    )
    term = np.concatenate(
        [acc.reshape(ne, -1), np.stack([pv * xu, pv * xp], axis=3).reshape(ne, -1)], axis=1
    )
    return np.bincount(target.ravel(), term.ravel(), N)

r"""Taylor-Hood P_k-P_{k-1} elements on a triangle mesh, assembled from reference tensors.

The forms are those of :mod:`skfsi.flow.forms` (the r-weighted vector Laplacian with its
hoop term, and the r-weighted divergence); the dofs are numbered as scikit-fem numbers
``ElementVector(ElementTriPk())`` and ``ElementTriP(k-1)()`` (so a solution vector is a
scikit-fem field: plots, VTU and the traction integrals use scikit-fem's bases on it).

Why not ``skfem.asm``: on the affine triangles every polynomial part of the forms is a
fixed reference tensor contracted with the element's metric and the nodal values of the
radius (``r`` is linear on a triangle), so an element matrix costs a few hundred flops and
no quadrature; only the hoop term ``u_r v_r / r``, rational, is integrated by quadrature,
with one rule for every degree (:data:`HOOP_ORDER`), so that the matrices of degree
``k + 1`` restricted to the degree-``k`` functions are the degree-``k`` matrices exactly:
what the hierarchical error estimate (:mod:`skfsi.flow.estimate`) relies on.

A :class:`TaylorHood` holds one mesh topology's dof maps; :class:`StokesPattern` the
sparsity of the reduced (free-dof) system for one set of prescribed dofs, computed once and
reused while only the node positions change (a coupling loop moving the obstacle).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from skfem import ElementTriP1, ElementTriP2, ElementTriP3, ElementTriP4, MeshTri

from . import kernels

__all__ = [
    "DEGREES",
    "HOOP_ORDER",
    "StokesPattern",
    "TaylorHood",
    "element_class",
]

#: Velocity degrees of the primal Taylor-Hood pairs (a degree one higher, up to 4, serves
#: the error estimate of each).
DEGREES = (2, 3)
#: Quadrature order of the hoop term ``u_r v_r / r`` for every degree: exact on triangles
#: with an edge on the axis (the free functions vanish there, the integrand is a
#: polynomial of degree 2k - 1 <= 7), accurate to round-off away from it.
HOOP_ORDER = 10

_ELEMENTS = {1: ElementTriP1, 2: ElementTriP2, 3: ElementTriP3, 4: ElementTriP4}


def element_class(degree: int):
    """The scikit-fem Lagrange element class of ``degree`` (1 to 4)."""
    try:
        return _ELEMENTS[int(degree)]
    except KeyError:
        raise ValueError(f"degree = {degree} is not one of {tuple(_ELEMENTS)}") from None


@dataclass(frozen=True, eq=False)
class _Reference:
    """Reference tensors of one velocity degree ``k`` (and pressure degree ``k - 1``)."""

    nb: int  # scalar velocity functions per element
    nbp: int  # pressure functions per element
    S: np.ndarray  # (3, 2, 2, nb, nb): int d_a phi_i d_b phi_j L_m
    T: np.ndarray  # (3, 2, nbp, nb): int psi_k d_a phi_i L_m
    R: np.ndarray  # (nbp, nb): int psi_k phi_i
    V_hoop: np.ndarray  # (nb, nq): phi_i at the hoop rule's points
    W_hoop: np.ndarray  # (nq,)
    L_hoop: np.ndarray  # (3, nq): barycentric coordinates of those points
    doflocs: np.ndarray  # (2, nb): reference positions of the velocity dofs
    doflocs_p: np.ndarray  # (2, nbp)


def basis_tables(element, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values (n, nq) and reference gradients (n, 2, nq) of an element's basis at X."""
    el = element()
    n = el.doflocs.shape[0]
    vals, grads = np.empty((n,) + X.shape[1:]), np.empty((n, 2) + X.shape[1:])
    for i in range(n):
        vals[i], grads[i] = el.lbasis(X, i)  # a constant broadcast over the points
    return vals, grads


@functools.cache
def reference(degree: int) -> _Reference:
    """The reference tensors of the pair P_degree-P_(degree-1), computed once."""
    from skfem.quadrature import get_quadrature
    from skfem.refdom import RefTri

    k = int(degree)
    ev, ep = element_class(k), element_class(k - 1)
    X, W = get_quadrature(RefTri, 2 * k + 1)  # exact for every polynomial part
    L = np.vstack([1.0 - X[0] - X[1], X[0], X[1]])
    V, dV = basis_tables(ev, X)
    Q, _ = basis_tables(ep, X)
    S = np.einsum("iaq,jbq,mq,q->mabij", dV, dV, L, W)
    T = np.einsum("kq,iaq,mq,q->maki", Q, dV, L, W)
    R = np.einsum("kq,iq,q->ki", Q, V, W)
    Xh, Wh = get_quadrature(RefTri, HOOP_ORDER)
    Vh, _ = basis_tables(ev, Xh)
    Lh = np.vstack([1.0 - Xh[0] - Xh[1], Xh[0], Xh[1]])
    return _Reference(
        V.shape[0], Q.shape[0], S, T, R, Vh, Wh, Lh, ev.doflocs.T.copy(), ep.doflocs.T.copy()
    )


def transformed(ref: _Reference, Tu: np.ndarray, Tp: np.ndarray) -> _Reference:
    """The reference tensors of the bases ``phi' = Tu^T phi`` (velocity) and
    ``psi' = Tp^T psi`` (pressure): the element matrices of :meth:`TaylorHood.element_matrices`
    in another basis, from the same contractions."""
    S = np.einsum("xi,mabxy,yj->mabij", Tu, ref.S, Tu)
    T = np.einsum("yk,mayx,xi->maki", Tp, ref.T, Tu)
    R = np.einsum("yk,yx,xi->ki", Tp, ref.R, Tu)
    V = Tu.T @ ref.V_hoop
    return _Reference(
        Tu.shape[1], Tp.shape[1], S, T, R, V, ref.W_hoop, ref.L_hoop, ref.doflocs, ref.doflocs_p
    )


class TaylorHood:
    """Dof maps of Taylor-Hood P_k-P_(k-1) on one triangle mesh (scikit-fem's numbering).

    Velocity dof ``2 s + c`` is component ``c`` (0: x, 1: r) of scalar dof ``s``; scalar
    dofs are the vertices, then ``k - 1`` per facet (ordered from the facet's lower vertex
    index), then the interior ones; the pressure dofs follow the velocity dofs in the
    global system.

    Parameters
    ----------
    mesh : skfem.MeshTri
        Its ``t`` sorted per column (scikit-fem's ``MeshTri`` sorts it): each facet then has
        one orientation in both its triangles.
    degree : int
        The velocity degree k (2 or 3; 4 for the estimate of 3).
    """

    def __init__(self, mesh: MeshTri, degree: int = 2) -> None:
        k = int(degree)
        element_class(k)
        element_class(k - 1)
        self.mesh = mesh
        self.degree = k
        self.ref = reference(k)
        t, t2f = mesh.t, mesh.t2f
        nv, nf, ne = mesh.p.shape[1], mesh.facets.shape[1], t.shape[1]
        self.nv, self.nf, self.ne = nv, nf, ne
        self.scalar_dofs, self.n_scalar = _element_dofs(t, t2f, nv, nf, k)
        self.pressure_dofs, self.n_pressure = _element_dofs(t, t2f, nv, nf, k - 1)
        self.n_u = 2 * self.n_scalar
        self.N = self.n_u + self.n_pressure

    # --- dofs -------------------------------------------------------------------------

    def facet_scalar_dofs(self, facets: np.ndarray, degree: int | None = None) -> np.ndarray:
        """Scalar dofs (velocity degree, or ``degree``) on the given facets, unique."""
        k = self.degree if degree is None else degree
        facets = np.asarray(facets, dtype=np.int64)
        verts = self.mesh.facets[:, facets].ravel()
        edge = self.nv + (k - 1) * facets[:, None] + np.arange(k - 1)[None, :]
        return np.unique(np.concatenate([verts, edge.ravel()]))

    def boundary_dofs(self, name: str, components=(0, 1)) -> np.ndarray:
        """Velocity dofs of the named boundary, the given components (0: x, 1: r)."""
        s = self.facet_scalar_dofs(self.mesh.boundaries[name])
        return np.sort(np.concatenate([2 * s + c for c in components]))

    def scalar_doflocs(
        self, dofs: np.ndarray | None = None, degree: int | None = None, p: np.ndarray | None = None
    ) -> np.ndarray:
        """Positions (2, n) of scalar dofs of the velocity degree (or ``degree``), all or
        ``dofs``, for the mesh's nodes (or the moved nodes ``p``)."""
        k = self.degree if degree is None else degree
        ed = (
            self.scalar_dofs
            if k == self.degree
            else _element_dofs(self.mesh.t, self.mesh.t2f, self.nv, self.nf, k)[0]
        )
        ref = element_class(k).doflocs.T
        p = self.mesh.p if p is None else p
        p0, p1, p2 = (p[:, self.mesh.t[i]] for i in range(3))
        x = p0[:, None, :] + (p1 - p0)[:, None, :] * ref[0][None, :, None]
        x = x + (p2 - p0)[:, None, :] * ref[1][None, :, None]  # (2, nb, ne)
        n = int(ed.max()) + 1
        out = np.zeros((2, n))
        out[:, ed.ravel()] = x.reshape(2, -1)
        return out if dofs is None else out[:, dofs]

    # --- geometry and element matrices -------------------------------------------------

    def geometry(self, p: np.ndarray | None = None):
        """Per element: ``|det J|`` (ne,), the metric-scaled inverse G = J^-T (2, 2, ne) and
        the vertex radii (3, ne)."""
        p = self.mesh.p if p is None else p
        t = self.mesh.t
        a = p[:, t[1]] - p[:, t[0]]
        b = p[:, t[2]] - p[:, t[0]]
        det = a[0] * b[1] - a[1] * b[0]
        # J = [a b] (columns); J^-T maps reference gradients to physical ones
        G = np.array([[b[1], -a[1]], [-b[0], a[0]]]) / det
        return np.abs(det), G, p[1][t]

    def element_matrices(self, p: np.ndarray | None = None, ref: _Reference | None = None):
        """``(L, M, B)``: per element the scalar Laplacian ``int grad phi_i . grad phi_j r``
        (ne, nb, nb), the hoop mass ``int phi_i phi_j / r`` (ne, nb, nb) and the
        divergence ``int psi_k (d_c phi_i r + delta_c1 phi_i)`` (ne, nbp, nb, 2).

        ``ref``: reference tensors in another basis of the same (or another degree's)
        space (:func:`transformed`), e.g. the hierarchical one of the error estimate.
        """
        ref = self.ref if ref is None else ref
        adet, G, rv = self.geometry(p)
        ne, nb, nbp = adet.size, ref.nb, ref.nbp
        # every polynomial part is a reference tensor contracted with the element's
        # metric and vertex radii: one matrix product each
        C = np.einsum("cae,cbe->eab", G, G) * adet[:, None, None]
        W = (C[:, None] * rv.T[:, :, None, None]).reshape(ne, 12)  # (e, m a b)
        L = (W @ ref.S.reshape(12, nb * nb)).reshape(ne, nb, nb)
        rq = ref.L_hoop.T @ rv  # radii at the hoop rule's points (nq, ne)
        VV = (ref.V_hoop[:, None, :] * ref.V_hoop[None, :, :]).reshape(nb * nb, -1)
        M = ((adet[None, :] * ref.W_hoop[:, None] / rq).T @ VV.T).reshape(ne, nb, nb)
        # B[e, k, i, c] = |det| sum_{m, a} G[c, a] r_m T[m, a, k, i] (+ R for c = r)
        W2 = (G.transpose(2, 0, 1)[:, :, None, :] * rv.T[:, None, :, None]).reshape(ne * 2, 6)
        B = (W2 @ ref.T.reshape(6, nbp * nb)).reshape(ne, 2, nbp, nb)
        B[:, 1] += ref.R[None]
        B *= adet[:, None, None, None]
        return L, M, np.ascontiguousarray(B.transpose(0, 2, 3, 1))

    def coo(self):
        """Row and column indices (global) of the system's COO entries, in the order of
        :meth:`values`."""
        s, q = self.scalar_dofs, self.pressure_dofs  # (nb, ne), (nbp, ne)
        nb, nbp, ne = s.shape[0], q.shape[0], self.ne
        rows, cols = [], []
        for c in (0, 1):
            rows.append(np.broadcast_to((2 * s + c).T[:, :, None], (ne, nb, nb)).ravel())
            cols.append(np.broadcast_to((2 * s + c).T[:, None, :], (ne, nb, nb)).ravel())
        pr = np.broadcast_to((self.n_u + q).T[:, :, None, None], (ne, nbp, nb, 2))
        uc = np.broadcast_to((2 * s.T[:, None, :, None] + np.arange(2)), (ne, nbp, nb, 2))
        rows += [pr.ravel(), uc.ravel()]
        cols += [uc.ravel(), pr.ravel()]
        return np.concatenate(rows), np.concatenate(cols)

    def values(self, p: np.ndarray | None = None) -> np.ndarray:
        """The system's COO values ``[[A, -B^T], [-B, 0]]`` in the order of :meth:`coo`."""
        L, M, B = self.element_matrices(p)
        mB = -B.ravel()
        return np.concatenate([L.ravel(), (L + M).ravel(), mB, mB])

    def matrix(self, p: np.ndarray | None = None) -> sp.csr_matrix:
        """The full system matrix (N, N), CSR."""
        r, c = self.coo()
        return sp.csr_matrix((self.values(p), (r, c)), shape=(self.N, self.N))

    # --- between degrees -------------------------------------------------------------

    def prolongation(self, other: TaylorHood) -> sp.csr_matrix:
        """The injection of this space into ``other`` (same mesh, higher degree), (N', N)."""
        if other.mesh is not self.mesh and not np.array_equal(other.mesh.t, self.mesh.t):
            raise ValueError("prolongation needs the same mesh")
        rows, cols, vals = [], [], []
        pairs = (
            (self.scalar_dofs, other.scalar_dofs, self.degree, other.degree, True),
            (self.pressure_dofs, other.pressure_dofs, self.degree - 1, other.degree - 1, False),
        )
        for lo, hi, klo, khi, vector in pairs:
            # the low-degree basis at the high-degree element's nodes: (n_hi, n_lo)
            Mloc = basis_tables(element_class(klo), element_class(khi).doflocs.T)[0].T
            for c in (0, 1) if vector else (None,):
                r = 2 * hi + c if vector else other.n_u + hi
                cc = 2 * lo + c if vector else self.n_u + lo
                R = np.broadcast_to(r.T[:, :, None], (self.ne,) + Mloc.shape)
                rows.append(R.ravel())
                cols.append(np.broadcast_to(cc.T[:, None, :], R.shape).ravel())
                vals.append(np.broadcast_to(Mloc, R.shape).ravel())
        rows, cols, vals = (np.concatenate(a) for a in (rows, cols, vals))
        keep = np.abs(vals) > 1e-14
        rows, cols, vals = rows[keep], cols[keep], vals[keep]
        # a shared dof gets the same value from every element: keep one
        key = rows.astype(np.int64) * self.N + cols
        _, first = np.unique(key, return_index=True)
        return sp.csr_matrix((vals[first], (rows[first], cols[first])), shape=(other.N, self.N))


def _element_dofs(t, t2f, nv: int, nf: int, k: int) -> tuple[np.ndarray, int]:
    """Scalar Lagrange P_k dofs per element (n_local, ne) in scikit-fem's order, and n."""
    ne = t.shape[1]
    if k == 1:
        return np.asarray(t, dtype=np.int64), nv
    edge = [nv + (k - 1) * t2f[e][None, :] + np.arange(k - 1)[:, None] for e in range(3)]
    n_int = (k - 1) * (k - 2) // 2
    inner = nv + (k - 1) * nf + n_int * np.arange(ne)[None, :] + np.arange(n_int)[:, None]
    dofs = np.vstack([np.asarray(t, dtype=np.int64), *edge, inner])
    return dofs, nv + (k - 1) * nf + n_int * ne


class StokesPattern:
    """The reduced system ``K_ff x_f = -K_fD x_D`` of one topology and prescribed dof set.

    The sparsity of ``K_ff`` (CSC, for SuperLU) and where each element entry goes are
    found once (:func:`skfsi.flow.kernels.csc_pattern`); :meth:`assemble` then scatters
    the element matrices of a shape of that topology.
    """

    def __init__(self, th: TaylorHood, prescribed: np.ndarray) -> None:
        self.th = th
        N = th.N
        self.prescribed = np.unique(np.asarray(prescribed, dtype=np.int64))
        is_free = np.ones(N, dtype=bool)
        is_free[self.prescribed] = False
        self.free = np.flatnonzero(is_free)
        self.index = np.full(N, -1, dtype=np.int64)
        self.index[self.free] = np.arange(self.free.size)
        s, q = th.scalar_dofs, th.pressure_dofs
        self.dofs = np.ascontiguousarray(np.vstack([2 * s, 2 * s + 1, th.n_u + q]).T)
        self.n = self.free.size
        self.nb = s.shape[0]
        pattern = kernels.csc_pattern(self.dofs, self.index, self.n, self.nb)
        self.indptr, self.indices, self.pos = pattern

    def assemble(self, L, M, B, x: np.ndarray) -> tuple[sp.csc_matrix, np.ndarray]:
        """``(K_ff, -K_fD x_D)`` from the element matrices and the prescribed values in ``x``."""
        nnz = self.indices.size
        data, lift = kernels.scatter(L, M, B, self.dofs, self.index, self.pos, nnz, self.n, x)
        K = sp.csc_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))
        return K, lift

    def residual(self, L, M, B, x: np.ndarray) -> np.ndarray:
        """``K x`` (full length): minus the reactions on the prescribed dofs."""
        return kernels.residual(L, M, B, self.dofs, x, self.th.N)

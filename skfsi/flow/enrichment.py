r"""The surplus space of the drag's error estimate: degree k + 1 over a degree-k solution.

The estimate (:mod:`skfsi.flow.estimate`) weights the residual of a Taylor-Hood
P_k-P_(k-1) solution in the space of one degree more on the same mesh, in the
hierarchical basis ``P_k + W``: ``W`` one nodal function of degree k + 1 per edge and the
interior ones the degree adds (:data:`SURPLUS`), for the velocity and the pressure alike.
:class:`Enrichment` holds, for one solution's mesh, the surplus block ``K_WW`` (sparse,
on the free surplus dofs) and the element blocks of ``K_Wk`` (surplus rows, degree-k
columns) with their dof maps, and their products.
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.sparse as sp

from .solution import FlowSolution
from .taylor_hood import TaylorHood, basis_tables, element_class, reference, transformed

__all__ = ["Enrichment", "SURPLUS"]

#: Local nodal functions of degree k + 1 spanning, with the degree-k ones, the degree-k + 1
#: space: per edge one (the first, or middle, of its nodes), plus the interior ones the degree
#: adds; for the velocity degree (key) and the pressure degree alike.
SURPLUS = {2: (3, 4, 5), 3: (3, 5, 7, 9), 4: (4, 7, 10, 12, 13)}

@functools.cache
def _hierarchical_reference(k: int):
    """The degree-(k+1) reference tensors in the hierarchical basis ``[P_k | W]``."""
    Tu, Tp = _local_hierarchy(k)
    return transformed(reference(k + 1), Tu, Tp)


def _local_hierarchy(k: int):
    """Per element (the same on all): ``(T_u, T_p)`` with ``T = [P | E]``, the degree-k basis
    and the surplus nodal functions in the degree-(k+1) nodal basis (velocity, pressure)."""
    out = []
    for lo in (k, k - 1):
        hi = lo + 1
        P = basis_tables(element_class(lo), element_class(hi).doflocs.T)[0].T  # (n_hi, n_lo)
        E = np.zeros((P.shape[0], len(SURPLUS[hi])))
        E[list(SURPLUS[hi]), np.arange(E.shape[1])] = 1.0
        T = np.hstack([P, E])
        if np.linalg.matrix_rank(T) != T.shape[0]:  # pragma: no cover - a table error
            raise RuntimeError(f"SURPLUS[{hi}] does not complete the degree-{lo} space")
        out.append(T)
    return out


class Enrichment:
    """The surplus space ``W`` of degree k + 1 over the solution's degree k, on its mesh."""

    def __init__(self, sol: FlowSolution) -> None:
        system = sol.system
        th: TaylorHood = system.th
        k = th.degree
        self.k = k
        mesh = sol.tube.mesh
        hi = TaylorHood(mesh, k + 1)
        L, M, B = hi.element_matrices(mesh.p, _hierarchical_reference(k))
        ne = th.ne
        nlo, nlp = th.scalar_dofs.shape[0], th.pressure_dofs.shape[0]
        nWu, nWp = L.shape[1] - nlo, B.shape[1] - nlp
        # local ordering: coarse [ux (nlo), ur (nlo), p (nlp)], surplus [ux, ur, p]
        nc, nw = 2 * nlo + nlp, 2 * nWu + nWp
        cu, wu = slice(0, nlo), slice(nlo, None)
        cp, wp = slice(0, nlp), slice(nlp, None)
        A = (L, L + M)
        KWc = np.zeros((ne, nw, nc))
        KWW = np.zeros((ne, nw, nw))
        for c in (0, 1):
            rw = slice(c * nWu, (c + 1) * nWu)
            KWc[:, rw, c * nlo : (c + 1) * nlo] = A[c][:, wu, cu]
            KWc[:, rw, 2 * nlo :] = -np.swapaxes(B[:, cp, wu, c], 1, 2)
            KWc[:, 2 * nWu :, c * nlo : (c + 1) * nlo] = -B[:, wp, cu, c]
            KWW[:, rw, rw] = A[c][:, wu, wu]
            KWW[:, 2 * nWu :, rw] = -B[:, wp, wu, c]
            KWW[:, rw, 2 * nWu :] = -np.swapaxes(B[:, wp, wu, c], 1, 2)
        self.KWc = KWc
        # global numbers: coarse = the degree-k system's dofs
        s, q = th.scalar_dofs, th.pressure_dofs
        self.coarse = np.vstack([2 * s, 2 * s + 1, th.n_u + q]).T  # (ne, nc)
        # surplus: the selected degree-(k+1) dofs, renumbered contiguously
        su = hi.scalar_dofs[list(SURPLUS[k + 1])]  # (nWu, ne)
        sq = hi.pressure_dofs[list(SURPLUS[k])]
        us, u_inv = np.unique(su, return_inverse=True)
        ps, p_inv = np.unique(sq, return_inverse=True)
        u_inv, p_inv = u_inv.reshape(su.shape), p_inv.reshape(sq.shape)
        nus = us.size
        self.surplus = np.vstack([2 * u_inv, 2 * u_inv + 1, 2 * nus + p_inv]).T  # (ne, nw)
        self.nW = 2 * nus + ps.size
        self.multiplicity = np.bincount(self.surplus.ravel(), minlength=self.nW).astype(float)
        self.is_pressure = np.arange(self.nW) >= 2 * nus
        # surplus velocity dofs where the velocity is prescribed: edge functions on those
        # boundaries (interior functions never are)
        prescribed = np.zeros(self.nW, dtype=bool)
        facets = _prescribed_facets(sol, system)
        j_edge = SURPLUS[k + 1][0] - 3  # which of an edge's nodes is its surplus function
        for c, fs in enumerate(facets):
            if len(fs):
                edge_dofs = hi.nv + k * np.asarray(fs) + j_edge
                j = np.searchsorted(us, edge_dofs)
                ok = (j < us.size) & (us[np.minimum(j, us.size - 1)] == edge_dofs)
                prescribed[2 * j[ok] + c] = True
        self.free_w = ~prescribed
        # sparse blocks on the free surplus dofs
        fw = np.flatnonzero(self.free_w)
        wmap = np.full(self.nW, -1)
        wmap[fw] = np.arange(fw.size)
        pattern = system.pattern
        cmap = np.full(th.N, -1)
        cmap[pattern.free] = np.arange(pattern.n)
        rw = np.broadcast_to(wmap[self.surplus][:, :, None], KWW.shape)
        cw = np.broadcast_to(wmap[self.surplus][:, None, :], KWW.shape)
        ok = (rw >= 0) & (cw >= 0)
        n = fw.size
        self.KWW = sp.csr_matrix((KWW[ok], (rw[ok], cw[ok])), shape=(n, n))
        # the coupling to the coarse free dofs stays per element (products by a batched
        # matmul and a scatter: its sparse matrix, 10x the entries of KWW, cost more to
        # build than all the products of the GMRES); prescribed dofs point at a zero row
        self.w_index = np.where(wmap[self.surplus] >= 0, wmap[self.surplus], n)
        self.c_index = np.where(cmap[self.coarse] >= 0, cmap[self.coarse], pattern.n)
        self.n_coarse = pattern.n
        self.wmap = wmap
        self.n = n
        self.hi = hi

    def coupling(self, T: np.ndarray) -> np.ndarray:
        """``K_Wk T`` for ``T`` (n_coarse, m) on the coarse free dofs: (n, m)."""
        return _scatter(self.KWc @ _padded(T)[self.c_index], self.w_index, self.n)

    def coupling_T(self, V: np.ndarray) -> np.ndarray:
        """``K_kW V`` for ``V`` (n, m) on the free surplus dofs: (n_coarse, m)."""
        loc = np.swapaxes(self.KWc, 1, 2) @ _padded(V)[self.w_index]
        return _scatter(loc, self.c_index, self.n_coarse)

    def residual(self, x: np.ndarray) -> np.ndarray:
        """``-E^T K_(k+1) x`` on the free surplus dofs, for a degree-k vector ``x``."""
        r = -np.einsum("ewc,ec->ew", self.KWc, x[self.coarse])
        out = np.bincount(self.surplus.ravel(), r.ravel(), minlength=self.nW)
        return out[self.free_w]


def _padded(V: np.ndarray) -> np.ndarray:
    """``V`` (n, m) with a zero row appended (the index of the prescribed dofs)."""
    return np.vstack([V, np.zeros((1, V.shape[1]))])


def _scatter(loc: np.ndarray, index: np.ndarray, n: int) -> np.ndarray:
    """The sum of the element entries ``loc`` (ne, k, m) into the rows ``index`` (ne, k)
    (row ``n``: dropped), (n, m)."""
    flat = index.ravel()
    cols = [
        np.bincount(flat, loc[:, :, c].ravel(), minlength=n + 1)[:n] for c in range(loc.shape[2])
    ]
    return np.column_stack(cols)


def _prescribed_facets(sol: FlowSolution, system) -> list[np.ndarray]:
    """Per velocity component, the facets on which it is prescribed."""
    b = sol.tube.mesh.boundaries
    both = ["inlet", *system.walls] + (["outlet"] if system.translating else [])
    fx = [b[n] for n in both if n in b]
    fr = fx + ([b["axis"]] if "axis" in b else [])
    return [np.unique(np.concatenate(f)) if f else np.zeros(0, dtype=np.int64) for f in (fx, fr)]

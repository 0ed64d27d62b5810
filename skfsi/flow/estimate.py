r"""The error of the drag on one mesh: dual-weighted residuals (Becker & Rannacher).

The drag is the consistent reaction ``D_h = -2 pi z_h^T K x_h``, a linear functional of the
Stokes solution ``x_h``; its adjoint ``z`` is Stokes flow with the obstacle at unit axial
speed (:meth:`~skfsi.flow.FlowSolution.adjoint`). With the exact data (the Poiseuille inflow
and the obstacle's unit speed are polynomials of the elements), the error is the primal
residual weighted by the adjoint's error (and, the operator being symmetric, the other way
round):

.. math::

    D - D_h = 2 \pi\, \rho(x_h)(z - z_h) = 2 \pi\, \rho(z_h)(x - x_h),

where ``rho(x_h)(v) = -v^T K x_h`` for ``v`` vanishing where the velocity is prescribed.
By Galerkin orthogonality ``rho(x_h)`` vanishes on the mesh's own space: the weight needs a
better ``z``. Here it is the adjoint in the space of one degree more on the same mesh,
``P_(k+1)-P_k``, in the hierarchical basis ``P_k + W`` (``W`` one nodal function per edge and
the interior ones a degree adds). The residual of ``x_h`` is zero on ``P_k`` and
``b_U = -E^T K_(k+1) x_h`` on ``W``; eliminating ``P_k`` with the factors of the primal,

.. math::

    \eta = 2 \pi\, b_U^T S^{-1} b_Z, \qquad
    S = K_{WW} - K_{Wk} K_k^{-1} K_{kW},

``S`` the surplus space's Schur complement, well conditioned (the strengthened Cauchy
inequality between ``P_k`` and ``W``): GMRES with its diagonal, to GMRES_RTOL, takes 6-8
back-substitutions (two right-hand sides each) with the primal's factors; exactly solved,
``eta`` is ``D_(k+1) - D_k``, the degree-``(k+1)`` drag's gain on the same mesh. The element
indicators split ``eta`` over the triangles (they sum to it).

Curved faces add a geometric error: the mesh's faces are chords of the obstacle's curve.
Moving a no-slip boundary by ``V_n`` along its outward normal changes the drag by
(Hadamard's formula; the consistent reaction's shape derivative, with the adjoint)

.. math::

    \delta D = 2 \pi \int_\Gamma \partial_n u \cdot \partial_n z\; V_n\, r\, ds,

evaluated from the chords to the curve on both faces (:func:`geometric_error`; checked
against the drag of finer chords, ``tests/test_flow.py``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .enrichment import SURPLUS, Enrichment
from .solution import OBSTACLE_FACES, FlowSolution
from .taylor_hood import TaylorHood, element_class

__all__ = [
    "DragError",
    "drag_error",
    "geometric_error",
    "GMRES_MAXITER",
    "GMRES_RTOL",
    "GEOMETRY_REMAINDER",
    "PART_ERROR",
    "REMAINDER",
    "SAFETY",
    "SURPLUS",
]

#: GMRES on the surplus Schur complement, for the primal's and the adjoint's residuals in
#: lockstep: relative residual and iteration cap. The adjoint-corrected bilinear form's error
#: is the product of the two residuals: at 0.15 (6-8 iterations) it is 0.965-0.993 of the
#: exactly solved one on the 11 validation cases, P2 and P3 (0.05: 10-14 iterations,
#: 0.994-1.001), always from below.
GMRES_RTOL = 0.15
GMRES_MAXITER = 40
#: The reported bound is SAFETY times the estimated error (plus PART_ERROR of the smaller
#: of its discretisation and geometric parts, :attr:`DragError.bound`): the estimate by the
#: degree one higher is within a few per cent of the error, and reports an effectivity index
#: in [1, 3] with this margin. PART_ERROR: the parts' own error, a few per cent (the P2
#: curled cap below needs >= 0.006; the P3 90 deg cap at delta 0.3, rtol 1e-4, parts
#: -1.04e-5 and +1.09e-5, total 5.7e-7, true error 5.9e-7, reports 4.1x with 0.1).
SAFETY = 1.5
PART_ERROR = 0.03
#: The error of the corrected drag ``D_h + eta + eta_geometry`` (the remainder of the
#: dual-weighted residual, ``D - D_(k+1)`` and the inexact GMRES) is REMAINDER x ``|eta|``:
#: measured on the P3 meshes of ``validation/flow_convergence.py`` (grading 0.85) it is
#: 0.07-0.18 ``|eta|``, on those of :func:`~skfsi.flow.drag_to_tolerance` (graded 0.9 for
#: the degree k + 1, :data:`~skfsi.flow.accuracy.GRADING`) 0.05-0.21 at f = 2.5 and 1.8 on
#: its 11 cases, always of the same sign (the degree-k+1 drag's error at the rim's
#: singularity falls nearly in proportion to the degree-k one's on the graded rosette,
#: ``D - D_(k+1) ~ 0.1 (D - D_k)``, the faster the finer, and GMRES at GMRES_RTOL stops
#: 1-3.5 % short of the exact eta); the geometric
#: part's Hadamard estimate leaves < 0.4 % of itself (the 90 deg caps), which
#: GEOMETRY_REMAINDER covers.
REMAINDER = 0.2
GEOMETRY_REMAINDER = 0.004


@dataclass
class DragError:
    """The estimated error of a drag (dimensionless, force / (mu Umax Rc)).

    Attributes
    ----------
    eta : float
        Estimate of ``D - D_h`` from the enriched adjoint (discretisation on the mesh's
        geometry): ``D_h + eta`` is the corrected drag.
    eta_geometry : float
        Estimate of the drag's change from the mesh's chords to the obstacle's curve.
    indicators : (ne,) array
        ``eta`` split over the triangles (signed; they sum to ``eta``).
    iterations : int
        GMRES iterations (back-substitutions with the primal's factors).
    seconds : float
    """

    eta: float
    eta_geometry: float
    indicators: np.ndarray = field(repr=False)
    facet_indicators: dict = field(repr=False, default_factory=dict)
    iterations: int = 0
    seconds: float = 0.0

    @property
    def total(self) -> float:
        """The estimate of ``D - D_h``: discretisation and geometry."""
        return self.eta + self.eta_geometry

    @property
    def bound(self) -> float:
        """The error bound reported: :data:`SAFETY` x (``|total|`` plus
        :data:`PART_ERROR` of the smaller part), >= 0.

        Where the two parts have opposite signs they cancel in ``total``, and the error of
        each part's estimate (a few per cent) is then no longer small against it (the P2
        110 deg curled cap at f = 0.71: parts -2.0e-5 and +1.8e-5, total -1.9e-6, the true
        error 3.0e-6): the margin for it keeps the effectivity above 1.
        """
        small = min(abs(self.eta), abs(self.eta_geometry))
        return SAFETY * (abs(self.total) + PART_ERROR * small)

    @property
    def corrected_bound(self) -> float:
        """The error bound of the corrected drag ``D_h + total``: :data:`REMAINDER` x
        ``|eta|`` plus :data:`GEOMETRY_REMAINDER` x ``|eta_geometry|``, >= 0."""
        return REMAINDER * abs(self.eta) + GEOMETRY_REMAINDER * abs(self.eta_geometry)


def drag_error(
    sol: FlowSolution, rtol: float = GMRES_RTOL, maxiter: int = GMRES_MAXITER
) -> DragError:
    """Dual-weighted residual estimate of the error of ``sol.drag`` (see the module).

    ``sol`` must come from :func:`~skfsi.flow.solve_stokes` (its factors and dof maps are
    used); the drag's error from discretisation on the mesh, by the enriched adjoint, and
    from the chords of curved faces (:func:`geometric_error`).
    """
    t0 = time.perf_counter()
    if sol.system is None or sol.lu_factors is None:
        raise ValueError("drag_error needs a solution of solve_stokes with its factors")
    inner = getattr(sol.tube, "inner", None)
    if inner is not None and inner.beyond > 0.0:
        # the enriched residual would leave out the outlet's resistances (1000x off)
        raise ValueError(
            "drag_error on a cut valve domain is not available: mesh the whole inner tube "
            "(FlowDomain.valve(..., cut=None))"
        )
    en = Enrichment(sol)
    x = np.concatenate([sol.u, sol.p])
    z = sol.adjoint()
    bU, bZ = en.residual(x), en.residual(z)
    lu, KWW = sol.lu_factors, en.KWW

    def schur(V):
        return KWW @ V - en.coupling(lu.solve(en.coupling_T(V)))

    # diagonal preconditioner: the velocity's stiffness; for the pressure the Schur
    # complement's diagonal with the velocity's diagonal
    d = KWW.diagonal().copy()
    isp = en.is_pressure[en.free_w]
    Kup = KWW[~isp][:, isp]
    dp = np.asarray(Kup.multiply(Kup).T @ (1.0 / d[~isp])).ravel()
    dinv = np.empty(en.n)
    dinv[~isp] = 1.0 / d[~isp]
    dinv[isp] = -1.0 / np.maximum(dp, np.finfo(float).tiny)
    y, yU, rZ, iterations = _gmres_pair(schur, dinv, bZ, bU, rtol, maxiter)
    # the adjoint-corrected bilinear form 2 pi [b_U^T y + y_U^T (b_Z - S y)]: its error is
    # the product of the two residuals, not linear in one
    eta = 2.0 * math.pi * float(bU @ y + yU @ rZ)
    # element indicators: eta = 2 pi sum_w y_w b_U,w over the surplus functions (one per
    # edge, the interior ones per element), each shared by the triangles it lives on
    share = np.zeros(en.nW)
    share[en.free_w] = y * bU
    per = share[en.surplus] / en.multiplicity[en.surplus]  # (ne, nw)
    ind = 2.0 * math.pi * per.sum(axis=1)
    total = ind.sum()
    if total != 0.0:
        ind *= eta / total  # the corrected bilinear form's total
    geo, facet_ind = geometric_error(sol, z)
    return DragError(eta, geo, ind, facet_ind, iterations, time.perf_counter() - t0)


def _gmres_pair(S, dinv: np.ndarray, b1: np.ndarray, b2: np.ndarray, rtol: float, maxiter: int):
    """Right-preconditioned GMRES for ``S y = b1`` and ``S y = b2`` in lockstep (each step one
    application of ``S`` to both: one back-substitution with two right-hand sides), until
    both relative residuals are below ``rtol``. Returns ``(y1, y2, b1 - S y1, iterations)``.

    Classical Gram-Schmidt, twice (two matrix products per step), and Givens rotations
    of each column's Hessenberg matrix (the residual norm without a least-squares solve).
    """
    n = b1.size
    B = np.column_stack([b1, b2])
    beta = np.linalg.norm(B, axis=0)
    if not np.all(beta > 0):
        return np.zeros(n), np.zeros(n), 0
    V = np.zeros((maxiter + 1, n, 2))
    Z = np.zeros((maxiter, n, 2))
    H = np.zeros((2, maxiter + 1, maxiter))
    H_arnoldi = np.zeros_like(H)  # before the rotations: S Z_m = V_(m+1) H_arnoldi
    cs, sn = np.zeros((2, maxiter)), np.zeros((2, maxiter))
    g = np.zeros((2, maxiter + 1))
    g[:, 0] = beta
    V[0] = B / beta
    j = 0
    for j in range(maxiter):
        Z[j] = dinv[:, None] * V[j]
        W = S(Z[j])
        for _ in range(2):
            h = np.einsum("knc,nc->ck", V[: j + 1], W)
            H[:, : j + 1, j] += h
            W -= np.einsum("knc,ck->nc", V[: j + 1], h)
        norm = np.linalg.norm(W, axis=0)
        H[:, j + 1, j] = norm
        V[j + 1] = W / np.where(norm > 0, norm, 1.0)
        H_arnoldi[:, : j + 2, j] = H[:, : j + 2, j]
        for c in (0, 1):  # apply the previous rotations, make the new one
            col = H[c, : j + 2, j]
            for i in range(j):
                a, b = col[i], col[i + 1]
                col[i], col[i + 1] = cs[c, i] * a + sn[c, i] * b, -sn[c, i] * a + cs[c, i] * b
            r = math.hypot(col[j], col[j + 1])
            cs[c, j], sn[c, j] = (col[j] / r, col[j + 1] / r) if r > 0 else (1.0, 0.0)
            col[j], col[j + 1] = r, 0.0
            g[c, j + 1] = -sn[c, j] * g[c, j]
            g[c, j] = cs[c, j] * g[c, j]
        if np.all(np.abs(g[:, j + 1]) < rtol * beta):
            break
    m = j + 1
    y, res = [], []
    for c in (0, 1):
        coef = np.linalg.solve(np.triu(H[c, :m, :m]), g[c, :m]) if m else np.zeros(0)
        y.append(np.einsum("kn,k->n", Z[:m, :, c], coef))
        # the residual b - S y from the Arnoldi relation (no product with S)
        res.append(
            B[:, c] - np.einsum("kn,k->n", V[: m + 1, :, c], H_arnoldi[c, : m + 1, :m] @ coef)
        )
    return y[0], y[1], res[0], m


def geometric_error(sol: FlowSolution, z: np.ndarray | None = None):
    """The drag's change from the mesh's straight faces to the obstacle's curve.

    ``2 pi sum_faces int d_n u . d_n z V_n r ds`` over the obstacle's facets, ``V_n`` the
    distance from the facet (a chord) to the curve along the facet's outward normal (out of
    the fluid), ``u`` and ``z`` the primal and adjoint velocities. Zero for a straight
    obstacle. Returns ``(estimate, {face: per-facet terms})``.
    """
    tube = sol.tube
    curve = tube.curve
    out, per = 0.0, {}
    if curve is None:
        return 0.0, per
    th = sol.system.th
    z = sol.adjoint() if z is None else z
    straight = _straight(curve.points)
    for face in OBSTACLE_FACES:
        facets = tube.mesh.boundaries.get(face)
        if facets is None or not len(facets):
            continue
        if straight:  # the chords are the curve: V_n = 0 (a tenth of a disk's estimate)
            per[face] = np.zeros(len(facets))
            continue
        terms = _face_terms(th, tube, facets, sol.u, z[: th.n_u], curve)
        per[face] = terms
        out += float(terms.sum())
    return out, per


def _straight(points: np.ndarray) -> bool:
    """Do the curve's points (m, 2) lie on one line (to round-off)?"""
    d = points - points[0]
    chord = d[-1]
    length = float(np.hypot(*chord))
    if length == 0.0:
        return False
    off = np.abs(d[:, 0] * chord[1] - d[:, 1] * chord[0]) / length
    return bool(off.max() <= 1e-12 * length)


#: Gauss points on a facet for the geometric term.
_GAUSS = np.polynomial.legendre.leggauss(6)


def _face_terms(th: TaylorHood, tube, facets, u, z, curve) -> np.ndarray:
    mesh = tube.mesh
    p = mesh.p
    f2t = mesh.f2t[:, facets]
    elem = np.where(f2t[0] >= 0, f2t[0], f2t[1])
    a, b = p[:, mesh.facets[0, facets]], p[:, mesh.facets[1, facets]]
    # the third vertex tells the side of the fluid: the outward normal points away from it
    tri = mesh.t[:, elem]
    third = p[:, tri].sum(axis=1) - a - b
    d = b - a
    length = np.hypot(*d)
    n = np.vstack([d[1], -d[0]]) / length
    flip = np.sum(n * (third - a), axis=0) > 0
    n[:, flip] *= -1.0
    xg, wg = _GAUSS
    tq = 0.5 * (xg + 1.0)
    q = a[:, :, None] + d[:, :, None] * tq[None, None, :]  # (2, nf, ng)
    # reference coordinates of the Gauss points in each element
    p0 = p[:, tri[0]]
    J = np.stack([p[:, tri[1]] - p0, p[:, tri[2]] - p0], axis=-1)  # (2, nf, 2)
    det = J[0, :, 0] * J[1, :, 1] - J[0, :, 1] * J[1, :, 0]
    Jinv = np.array([[J[1, :, 1], -J[0, :, 1]], [-J[1, :, 0], J[0, :, 0]]]) / det
    rel = q - p0[:, :, None]
    X = np.einsum("ijf,jfg->ifg", Jinv, rel)  # (2, nf, ng)
    el = element_class(th.degree)()
    nb = th.scalar_dofs.shape[0]
    grads = np.zeros((nb, 2, X.shape[1], X.shape[2]))
    for i in range(nb):
        grads[i] = el.lbasis(X.reshape(2, -1), i)[1].reshape(2, *X.shape[1:])
    # physical gradients: J^-T grad_ref
    G = np.einsum("jif,bjfg->bifg", Jinv, grads)  # (nb, 2, nf, ng)
    dofs = th.scalar_dofs[:, elem]  # (nb, nf)
    dn = np.einsum("bifg,if->bfg", G, n)  # normal derivative of each basis function
    du = [np.einsum("bfg,bf->fg", dn, v[2 * dofs + c]) for c, v in ((0, u), (1, u))]
    dz = [np.einsum("bfg,bf->fg", dn, v[2 * dofs + c]) for c, v in ((0, z), (1, z))]
    prod = du[0] * dz[0] + du[1] * dz[1]
    # V_n: from the Gauss point to the curve along n (the curve's nearest point)
    qq = q.reshape(2, -1).T
    s = curve.locate(qq)
    foot = curve.at(s).T.reshape(2, *q.shape[1:])
    Vn = np.sum((foot - q) * n[:, :, None], axis=0)
    r = q[1]
    w = 0.5 * wg[None, :] * length[:, None]
    return 2.0 * math.pi * np.sum(prod * Vn * r * w, axis=1)

"""Numba kernels of the shell's harmonic (Fourier-mode) tangent about an axisymmetric state.

The formulation (the local variables ``Y`` of a mode, ``Y = (D_0 + n D_1 + n^2 D_2) z``,
the 3-D Koiter energy, its Hessian and the follower load's stiffness) is that of
:mod:`.harmonic_local`. This module holds the mode matrices of a wave number ``n``:
:func:`state_forms` (the state's z-space matrices per Gauss point, polynomial in ``n``),
:func:`assemble_mode` (the banded tangent of ``n``) and :func:`assemble_mass`; and re-exports
the kernels of the modules it was split into: :mod:`.harmonic_local` (the local forms),
:mod:`.harmonic_jets` (Koiter's terms), :mod:`.fourier_dense` and :mod:`.fourier_kernels`
(the multi-harmonic shell).
"""

from __future__ import annotations

import numpy as np

from .._numba import njit
from .element import GAUSS_W, GAUSS_X
from .fourier_dense import (
    fourier_system,
)
from .fourier_kernels import (
    COS,
    SIN,
    fourier_forms,
)
from .harmonic_jets import (
    imperfection_form,
    jet_energy_force,
    jet_table,
    koiter_rhs,
    koiter_terms,
)
from .harmonic_local import (
    D_ROWS,  # noqa: F401 (re-exported, documented in harmonic_local: not in __all__)
    D_SPARSE,
    NODE_DOFS,
    NY,
    NZ,
    ODD,  # noqa: F401
    ODD_MASK,  # noqa: F401
    PV,  # noqa: F401
    PV_SPARSE,
    _base_Y,
    _basis,
    base_variables,
    local_forms,
    local_forms_from,
    local_strains,
)

__all__ = [
    "BWH",
    "COS",
    "D_SPARSE",
    "NODE_DOFS",
    "NY",
    "NZ",
    "PV_SPARSE",
    "SIN",
    "assemble_mass",
    "assemble_mode",
    "band_matvec",
    "base_variables",
    "fourier_forms",
    "fourier_system",
    "imperfection_form",
    "jet_energy_force",
    "jet_table",
    "koiter_rhs",
    "koiter_terms",
    "local_forms",
    "local_forms_from",
    "local_strains",
    "state_forms",
]

#: Half bandwidth of the harmonic matrices: 12 local dofs on two consecutive nodes.
BWH = 11


@njit(cache=True)
def state_forms(s_nodes, u, nu, beta, tn_gp, tt_gp, Dr, Dc, Dv, Dn, Pr, Pc, Pv, Pn):
    """Per Gauss point, the z-space matrices of a state: ``(HZ, GZ)``.

    ``HZ[e, g, p]`` (9 x 9) is the coefficient of ``n^p`` (p = 0..4) in ``D_n^T H D_n``,
    ``GZ[e, g, p]`` that of ``n^p`` (p = 0..2) in ``P_v^T L D_n``, each times its
    quadrature weight (``sin s`` for the energy, not for the load, whose force per ``ds
    dvarphi`` carries its own radius). ``u`` holds the axisymmetric dofs ``(u_x, u_x', u_r,
    u_r')`` per node, ``tn_gp``, ``tt_gp`` the traction at the Gauss points (elements, 4);
    ``Dr, Dc, Dv, Dn`` is :data:`D_SPARSE`, ``Pr, Pc, Pv, Pn`` :data:`PV_SPARSE`.
    """
    ne = s_nodes.shape[0] - 1
    ng = GAUSS_X.shape[0]
    HZ = np.zeros((ne, ng, 5, NZ, NZ))
    GZ = np.zeros((ne, ng, 3, NZ, NZ))
    Y = np.empty(NY)
    H = np.empty((NY, NY))
    Lm = np.empty((3, NY))
    Fv = np.empty(3)
    Gs = np.empty((6, NY))
    gW = np.empty(NY)
    for e in range(ne):
        Le = s_nodes[e + 1] - s_nodes[e]
        for gp in range(ng):
            s = _base_Y(s_nodes, u, e, gp, Y)
            S = np.sin(s)
            w = GAUSS_W[gp] * Le
            local_forms(S, Y, nu, beta, tn_gp[e, gp], tt_gp[e, gp], H, Lm, Fv, Gs, gW)
            ws = w * S
            for p in range(3):
                for q in range(3):
                    out = HZ[e, gp, p + q]
                    for k1 in range(Dn[p]):
                        i, a, c1 = Dr[p, k1], Dc[p, k1], Dv[p, k1] * ws
                        for k2 in range(Dn[q]):
                            out[a, Dc[q, k2]] += c1 * Dv[q, k2] * H[i, Dr[q, k2]]
                out = GZ[e, gp, p]
                for k1 in range(Pn[0]):
                    r, a, c1 = Pr[0, k1], Pc[0, k1], Pv[0, k1] * w
                    for k2 in range(Dn[p]):
                        out[a, Dc[p, k2]] += c1 * Dv[p, k2] * Lm[r, Dr[p, k2]]
    return HZ, GZ


@njit(cache=True)
def _element_product(X, vals, fld, out):
    """``out = B^T X B`` for the sparse B of the 12 local dofs (3 nonzeros per column)."""
    for k in range(12):
        fk = 3 * fld[k]
        for j in range(12):
            fj = 3 * fld[j]
            acc = 0.0
            for a in range(3):
                va = vals[k, a]
                for b in range(3):
                    acc += va * X[fk + a, fj + b] * vals[j, b]
            out[k, j] += acc


@njit(cache=True)
def assemble_mode(s_nodes, HZ, GZ, n, lam_cp, separate):
    """Banded tangent of wave number ``n`` from :func:`state_forms`.

    Layout of :mod:`~skfsi.shell.banded` with half bandwidth :data:`BWH`; 6 dofs per node
    ``(U_x, U_x', U_r, U_r', V, V')``. Returns ``(K, K_g)``: with ``separate``, ``K`` is
    ``K_int`` (elastic and prestress) and ``K_g`` the derivative of the load vector per
    unit ``c_p``; without, ``K = K_int - lam_cp K_g`` and ``K_g`` is empty.
    """
    ne = s_nodes.shape[0] - 1
    ng = GAUSS_X.shape[0]
    ndof = NODE_DOFS * (ne + 1)
    nb = 2 * BWH + 1
    K = np.zeros((nb, ndof))
    Kg = np.zeros((nb, ndof if separate else 0))
    pw = np.empty(5)
    for p in range(5):
        pw[p] = float(n) ** p
    Hz = np.empty((NZ, NZ))
    Gz = np.empty((NZ, NZ))
    fld = np.array([0, 0, 1, 1, 2, 2, 0, 0, 1, 1, 2, 2])
    bas = np.array([0, 1, 0, 1, 0, 1, 2, 3, 2, 3, 2, 3])
    vals = np.empty((12, 3))
    ke = np.empty((12, 12))
    kg = np.empty((12, 12))
    for e in range(ne):
        Le = s_nodes[e + 1] - s_nodes[e]
        d0 = NODE_DOFS * e
        ke[:, :] = 0.0
        kg[:, :] = 0.0
        for gp in range(ng):
            N, Dd, D2 = _basis(Le, gp)
            for k in range(12):
                i = bas[k]
                vals[k, 0], vals[k, 1], vals[k, 2] = N[i], Dd[i], D2[i]
            # (loops, not array expressions: those allocate in the innermost loop)
            for a in range(NZ):
                for b in range(NZ):
                    h = 0.0
                    for p in range(5):
                        h += pw[p] * HZ[e, gp, p, a, b]
                    g = 0.0
                    for p in range(3):
                        g += pw[p] * GZ[e, gp, p, a, b]
                    Hz[a, b] = h if separate else h - lam_cp * g
                    Gz[a, b] = g
            _element_product(Hz, vals, fld, ke)
            if separate:
                _element_product(Gz, vals, fld, kg)
        for k in range(12):
            for j in range(12):
                K[BWH + k - j, d0 + j] += ke[k, j]
                if separate:
                    Kg[BWH + k - j, d0 + j] += kg[k, j]
    return K, Kg


@njit(cache=True)
def band_matvec(band, x):
    """``A x`` for a banded ``A`` in the layout of :func:`assemble_mode`."""
    n = band.shape[1]
    y = np.zeros(n)
    for j in range(n):
        for i in range(max(0, j - BWH), min(n, j + BWH + 1)):
            y[i] += band[BWH + i - j, j] * x[j]
    return y


@njit(cache=True)
def assemble_mass(s_nodes):
    """The banded L2 matrix ``int (U_x^2 + U_r^2 + V^2) sin s ds`` (the same for every n)."""
    ne = s_nodes.shape[0] - 1
    ng = GAUSS_X.shape[0]
    ndof = NODE_DOFS * (ne + 1)
    M = np.zeros((2 * BWH + 1, ndof))
    fld = np.array([0, 0, 1, 1, 2, 2, 0, 0, 1, 1, 2, 2])
    bas = np.array([0, 1, 0, 1, 0, 1, 2, 3, 2, 3, 2, 3])
    for e in range(ne):
        Le = s_nodes[e + 1] - s_nodes[e]
        d0 = NODE_DOFS * e
        for gp in range(ng):
            N, _, _ = _basis(Le, gp)
            ws = GAUSS_W[gp] * Le * np.sin(s_nodes[e] + GAUSS_X[gp] * Le)
            for k in range(12):
                for j in range(12):
                    if fld[k] == fld[j]:
                        M[BWH + k - j, d0 + j] += N[bas[k]] * N[bas[j]] * ws
    return M

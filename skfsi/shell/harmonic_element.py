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

import math

import numpy as np
import scipy.sparse as sp

from .._numba import njit
from .element import GAUSS_W, GAUSS_X, hermite, hermite_values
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
    eps0 = np.zeros(6)  # (local_forms_from directly: local_forms would be one more kernel)
    for e in range(ne):
        Le = s_nodes[e + 1] - s_nodes[e]
        for gp in range(ng):
            s = _base_Y(s_nodes, u, e, gp, Y)
            S = math.sin(s)
            w = GAUSS_W[gp] * Le
            local_forms_from(S, Y, eps0, nu, beta, tn_gp[e, gp], tt_gp[e, gp], H, Lm, Fv, Gs, gW)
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


#: The 12 local dofs of an element (6 per node): the field (U_x, U_r, V) each drives and
#: the Hermite function it multiplies (value, slope at the first node, then the second).
_FIELD = np.array([0, 0, 1, 1, 2, 2, 0, 0, 1, 1, 2, 2])
_HERMITE = np.array([0, 1, 0, 1, 0, 1, 2, 3, 2, 3, 2, 3])


def _to_band(ke: np.ndarray) -> np.ndarray:
    """The banded matrix (half bandwidth :data:`BWH`) of the element matrices ``ke``
    (elements, 12, 12), consecutive elements sharing a node's 6 dofs."""
    ne = ke.shape[0]
    K = np.zeros((2 * BWH + 1, NODE_DOFS * (ne + 1)))
    k, j = np.meshgrid(np.arange(12), np.arange(12), indexing="ij")
    rows = BWH + k - j
    for first in (0, 1):  # even, then odd elements: no dof twice in one scatter
        es = np.arange(first, ne, 2)
        cols = NODE_DOFS * es[:, None, None] + j
        K[rows, cols] += ke[es]
    return K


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
    X = np.empty((2, NZ, NZ))  # the z-space matrices of K and K_g at one Gauss point
    vals = np.empty((12, 3))
    ke = np.empty((2, 12, 12))
    nk = 2 if separate else 1
    for e in range(ne):
        Le = s_nodes[e + 1] - s_nodes[e]
        d0 = NODE_DOFS * e
        ke[:, :, :] = 0.0
        for gp in range(ng):
            N, Dd, D2 = hermite(GAUSS_X[gp], Le)
            for k in range(12):
                i = _HERMITE[k]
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
                    X[0, a, b] = h if separate else h - lam_cp * g
                    X[1, a, b] = g
            # ke += B^T X B, B sparse: 3 nonzeros (value, d/ds, d2/ds2) per column
            for m in range(nk):
                for k in range(12):
                    fk = 3 * _FIELD[k]
                    for j in range(12):
                        fj = 3 * _FIELD[j]
                        acc = 0.0
                        for a in range(3):
                            va = vals[k, a]
                            for b in range(3):
                                acc += va * X[m, fk + a, fj + b] * vals[j, b]
                        ke[m, k, j] += acc
        for k in range(12):
            for j in range(12):
                K[BWH + k - j, d0 + j] += ke[0, k, j]
                if separate:
                    Kg[BWH + k - j, d0 + j] += ke[1, k, j]
    return K, Kg


#: The diagonal of each row of a band: ``A[i, j] = band[BWH + i - j, j]`` lies on the
#: diagonal ``j - i = BWH - row`` (scipy's DIA offsets, whose ``data[row, j] = A[j -
#: offset, j]`` is the same layout).
_OFFSETS = BWH - np.arange(2 * BWH + 1)


def band_matvec(band, x):
    """``A x`` for a banded ``A`` in the layout of :func:`assemble_mode` (scipy's DIA
    product: compiled, nothing to compile on the first run)."""
    n = band.shape[1]
    return sp.dia_array((band, _OFFSETS), shape=(n, n)) @ x


def assemble_mass(s_nodes):
    """The banded L2 matrix ``int (U_x^2 + U_r^2 + V^2) sin s ds`` (the same for every n).

    numpy, not a kernel: once per mesh, and nothing to compile on the first run."""
    L = np.diff(s_nodes)
    N, _, _ = hermite_values(*np.broadcast_arrays(GAUSS_X[None, :], L[:, None]))
    ws = GAUSS_W * L[:, None] * np.sin(s_nodes[:-1, None] + GAUSS_X * L[:, None])
    Nl = N[:, :, _HERMITE]  # (e, g, 12)
    same = _FIELD[:, None] == _FIELD[None, :]
    me = np.einsum("egk,egj,eg->ekj", Nl, Nl, ws) * same
    return _to_band(me)

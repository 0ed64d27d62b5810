"""The multi-harmonic shell's residual and dense tangent by the trapezoidal rule in varphi.

:func:`fourier_system`: the shell truncated to the wave numbers ``ms`` (cos family), its
residual and tangent assembled densely from ``nphi`` points of the circle: the check of
:func:`~skfsi.shell.fourier_kernels.fourier_forms` (the same numbers from Fourier
coefficients of half a period) and of the harmonic analysis (:mod:`skfsi.shell.koiter`'s
``fourier_branch``).
"""

from __future__ import annotations

import numpy as np

from .._numba import njit
from .element import GAUSS_W, GAUSS_X, hermite
from .harmonic_local import (
    NODE_DOFS,
    NY,
    NZ,
    _base_Y,
    _local_field,
    _mode_z,
    _unit_field,
    local_forms_from,
)


@njit(cache=True)
def fourier_system(s_nodes, nu, beta, tn_gp, tt_gp, A, ms, nphi, D, PVm, odd):
    """Residual and tangent of the shell truncated to the wave numbers ``ms`` (cos family).

    ``A[h]`` (6 dofs per node) is the field of wave number ``ms[h]`` (``ms[0] = 0``: the
    axisymmetric displacement from the undeformed cap); the 3D state is their sum. The
    residual ``R[h, j]`` is the varphi-average of the first variation of the energy minus
    ``lam c_p`` times the follower load's virtual work, tested with the basis function ``j``
    of wave number ``ms[h]`` times its cos/sin; ``T`` its derivative (dense, flattened in
    ``(h, j)``). The varphi-average is the trapezoidal rule on ``nphi`` points. Returns
    ``(R_int, G, T_int, T_g)``: the residual is ``R_int - lam c_p G``, its tangent ``T_int -
    lam c_p T_g`` (per unit ``c_p``, as :func:`assemble_mode`). A check of the harmonic
    analysis that solves the non-axisymmetric problem itself.
    """
    ne = s_nodes.shape[0] - 1
    ng = GAUSS_X.shape[0]
    nh = ms.shape[0]
    nd = NODE_DOFS * (ne + 1)
    R = np.zeros(nh * nd)
    Gl = np.zeros(nh * nd)
    T = np.zeros((nh * nd, nh * nd))
    Tg = np.zeros((nh * nd, nh * nd))
    Yr = np.empty(NY)
    Y = np.empty(NY)
    z = np.empty(NZ)
    y = np.empty(NY)
    d = np.empty(3)
    H = np.empty((NY, NY))
    Lm = np.empty((3, NY))
    Fv = np.empty(3)
    G = np.empty((6, NY))
    gW = np.empty(NY)
    zero = np.zeros(4 * (ne + 1))
    eps0 = np.zeros(6)  # a perfect cap (local_forms_from: local_forms is one more kernel)
    nl = 12 * nh
    yb = np.empty((nl, NY))
    db = np.empty((nl, 3))
    Hy = np.empty((nl, NY))
    Ly = np.empty((nl, 3))
    idx = np.empty(nl, dtype=np.int64)
    ze = np.zeros(NZ)
    for e in range(ne):
        Le = s_nodes[e + 1] - s_nodes[e]
        for h in range(nh):
            for kk in range(12):
                idx[12 * h + kk] = h * nd + NODE_DOFS * e + (0 if kk < 6 else NODE_DOFS) + kk % 6
        for gp in range(ng):
            s = _base_Y(s_nodes, zero, e, gp, Yr)
            S = np.sin(s)
            w = GAUSS_W[gp] * Le / nphi
            Nb, Db, D2b = hermite(GAUSS_X[gp], Le)
            for k in range(nphi):
                phi = 2.0 * np.pi * k / nphi
                for i in range(NY):
                    Y[i] = Yr[i]
                for h in range(nh):
                    _mode_z(s_nodes, A[h], e, gp, z)
                    _local_field(z, ms[h], phi, D, PVm, odd, y, d)
                    for i in range(NY):
                        Y[i] += y[i]
                local_forms_from(S, Y, eps0, nu, beta, tn_gp[e, gp], tt_gp[e, gp], H, Lm, Fv, G, gW)
                for h in range(nh):
                    for kk in range(12):
                        r = 12 * h + kk
                        _unit_field(Nb, Db, D2b, kk, ms[h], phi, D, PVm, odd, ze, yb[r], db[r])
                for r in range(nl):
                    acc = 0.0
                    for i in range(NY):
                        acc += gW[i] * yb[r, i]
                    R[idx[r]] += acc * S * w
                    acc = 0.0
                    for i in range(3):
                        acc += Fv[i] * db[r, i]
                    Gl[idx[r]] += acc * w
                    for i in range(NY):
                        a = 0.0
                        for j in range(NY):
                            a += H[i, j] * yb[r, j]
                        Hy[r, i] = a
                    for i in range(3):
                        a = 0.0
                        for j in range(NY):
                            a += Lm[i, j] * yb[r, j]
                        Ly[r, i] = a
                for r in range(nl):
                    for c in range(nl):
                        acc = 0.0
                        for i in range(NY):
                            acc += yb[r, i] * Hy[c, i]
                        T[idx[r], idx[c]] += acc * S * w
                        acc = 0.0
                        for i in range(3):
                            acc += db[r, i] * Ly[c, i]
                        Tg[idx[r], idx[c]] += acc * w
    return R, Gl, T, Tg

"""Numba kernels of Koiter's post-buckling terms of a harmonic bifurcation.

Truncated Taylor series ("jets") of the energy density of :mod:`.harmonic_local` give its
third and fourth directional derivatives exactly: the second-order field's right-hand side
(:func:`koiter_rhs`), the terms of Koiter's ``b`` (:func:`koiter_terms`) and the stress an
imperfection of the mode's shape locks in (:func:`imperfection_form`), each averaged over
varphi by the trapezoidal rule. Used by :func:`skfsi.shell.koiter.koiter`.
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
    _mode_w,
    _mode_z,
    _unit_field,
    local_forms_from,
)

# --- Koiter's post-buckling terms: truncated Taylor series ("jets") of the energy ----------
#
# A jet is the Taylor polynomial of a quantity in up to three perturbation parameters
# (t, tau, sig), truncated at degrees (d1, d2, d3): coefficient c[i, j, k] of t^i tau^j
# sig^k, stored flat. Evaluating the energy density on Y0 + t a + tau b + sig c gives its
# directional derivatives exactly: c[1, 1, 1] = W'''[a, b, c], c[2, 1, 0] = W'''[a, a, b]/2,
# c[3, 1, 0] = W''''[a, a, a, b]/6.


@njit(cache=True)
def jet_table(d1, d2, d3):
    """``(out, a, b)`` index triples of the truncated product of two jets of degrees d1-3."""
    n2, n3 = d2 + 1, d3 + 1
    count = 0
    for _pass in range(2):
        if _pass == 1:
            tab = np.empty((count, 3), dtype=np.int64)
            count = 0
        for i in range(d1 + 1):
            for j in range(d2 + 1):
                for k in range(d3 + 1):
                    for i1 in range(i + 1):
                        for j1 in range(j + 1):
                            for k1 in range(k + 1):
                                if _pass == 1:
                                    tab[count, 0] = (i * n2 + j) * n3 + k
                                    tab[count, 1] = (i1 * n2 + j1) * n3 + k1
                                    tab[count, 2] = ((i - i1) * n2 + (j - j1)) * n3 + (k - k1)
                                count += 1
    return tab


@njit(cache=True)
def _jmul(a, b, out, tab):
    out[:] = 0.0
    for t in range(tab.shape[0]):
        out[tab[t, 0]] += a[tab[t, 1]] * b[tab[t, 2]]


@njit(cache=True)
def _jdot(A, B, out, tmp, tab):
    """``out = A . B`` for jet 3-vectors (3, ncoef)."""
    out[:] = 0.0
    for i in range(3):
        _jmul(A[i], B[i], tmp, tab)
        for k in range(out.shape[0]):
            out[k] += tmp[k]


@njit(cache=True)
def _jcross(A, B, out, tmp, tab):
    """``out = A x B`` for jet 3-vectors."""
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        _jmul(A[j], B[k], out[i], tab)
        _jmul(A[k], B[j], tmp, tab)
        for c in range(tmp.shape[0]):
            out[i, c] -= tmp[c]


@njit(cache=True)
def _jrsqrt(a, out, tmp, pw, tab, order):
    """``out = a^(-1/2)`` (the series in the nilpotent part, up to the total degree)."""
    x0 = a[0]
    for k in range(a.shape[0]):  # loops, not slice copies (tests/test_kernel_compile.py)
        pw[k] = a[k]
    pw[0] = 0.0  # eta
    out[:] = 0.0
    out[0] = 1.0 / np.sqrt(x0)
    c = 1.0 / np.sqrt(x0)
    eta = np.empty(a.shape[0])
    for k in range(a.shape[0]):
        eta[k] = pw[k]
    for k in range(1, order + 1):
        c *= (-0.5 - (k - 1)) / (k * x0)
        for i in range(pw.shape[0]):
            out[i] += c * pw[i]
        _jmul(pw, eta, tmp, tab)
        for i in range(pw.shape[0]):
            pw[i] = tmp[i]


@njit(cache=True)
def jet_energy_force(S, Yj, nu, beta, tn, tt, tab, order, W, F):
    """Jets of the energy density ``W`` and of the follower force ``F`` (3, ncoef) at ``Yj``.

    ``Yj`` (15, ncoef): the jets of the 15 local variables; ``order`` the total degree.
    The same strains and force as :func:`local_forms`.
    """
    nc = Yj.shape[1]
    tmp = np.empty(nc)
    tmp2 = np.empty(nc)
    pw = np.empty(nc)
    X1 = Yj[0:3]
    X2 = Yj[3:6]
    N = np.empty((3, nc))
    _jcross(X2, X1, N, tmp, tab)
    NN = np.empty(nc)
    _jdot(N, N, NN, tmp, tab)
    rs = np.empty(nc)
    _jrsqrt(NN, rs, tmp, pw, tab, order)
    eps = np.empty((6, nc))
    _jdot(X1, X1, eps[0], tmp, tab)
    eps[0, 0] -= 1.0
    _jdot(X2, X2, eps[1], tmp, tab)
    for k in range(nc):
        eps[1, k] /= S * S
    eps[1, 0] -= 1.0
    _jdot(X1, X2, eps[2], tmp, tab)
    for k in range(nc):
        eps[2, k] /= S
    scale = (1.0, 1.0 / (S * S), 1.0 / S)
    refs = (1.0, 1.0, 0.0)
    offs = (6, 12, 9)
    for c in range(3):
        o = offs[c]
        _jdot(Yj[o : o + 3], N, tmp2, tmp, tab)
        _jmul(tmp2, rs, eps[3 + c], tab)
        for k in range(nc):
            eps[3 + c, k] *= scale[c]
        eps[3 + c, 0] -= refs[c]
    W[:] = 0.0
    for blk in range(2):
        f = 1.0 if blk == 0 else beta
        a, b, c2 = eps[3 * blk], eps[3 * blk + 1], eps[3 * blk + 2]
        _jmul(a, a, tmp, tab)
        _jmul(b, b, tmp2, tab)
        for k in range(nc):
            W[k] += f * (tmp[k] + tmp2[k])
        _jmul(c2, c2, tmp, tab)
        _jmul(a, b, tmp2, tab)
        for k in range(nc):
            W[k] += f * (2.0 * (1.0 - nu) * tmp[k] + 2.0 * nu * tmp2[k])
    # follower force tn N + tt (|N| / |X1|) X1
    J2 = np.empty(nc)
    _jdot(X1, X1, J2, tmp, tab)
    rJ = np.empty(nc)
    _jrsqrt(J2, rJ, tmp, pw, tab, order)
    nn = np.empty(nc)
    _jmul(NN, rs, nn, tab)
    rho = np.empty(nc)
    _jmul(nn, rJ, rho, tab)
    for i in range(3):
        _jmul(rho, X1[i], tmp, tab)
        for k in range(nc):
            F[i, k] = tn * N[i, k] + tt * tmp[k]


@njit(cache=True)
def koiter_rhs(s_nodes, u, nu, beta, tn_gp, tt_gp, lam_cp, a1, n, m, nphi, D, PVm, odd):
    """Koiter's right-hand side ``F_j = (1/2) R_UU[phi_1, phi_1] e_j`` for the basis ``e_j`` of m.

    ``R = E' - lam c_p G'``: the varphi-average of the second derivative of the residual in
    the mode ``a1`` (wave number ``n``, cos family), tested with wave number ``m``'s
    functions (6 dofs per node). ``nphi`` points of the trapezoidal rule in varphi (exact
    for trigonometric polynomials below that degree).
    """
    ne = s_nodes.shape[0] - 1
    ng = GAUSS_X.shape[0]
    out = np.zeros(NODE_DOFS * (ne + 1))
    # np.int64: an int literal would compile the callee once per value (Literal[int])
    three = np.int64(3)
    tab = jet_table(np.int64(2), np.int64(1), np.int64(0))
    nc = 6
    Y0 = np.empty(NY)
    z1 = np.empty(NZ)
    y1 = np.empty(NY)
    d1 = np.empty(3)
    Yj = np.empty((NY, nc))
    Wj = np.empty(nc)
    Fj = np.empty((3, nc))
    g3 = np.empty(NY)
    f2 = np.empty(3)
    ze = np.zeros(NZ)
    ye = np.empty(NY)
    de = np.empty(3)
    for e in range(ne):
        L = s_nodes[e + 1] - s_nodes[e]
        for gp in range(ng):
            s = _base_Y(s_nodes, u, e, gp, Y0)
            S = np.sin(s)
            _mode_z(s_nodes, a1, e, gp, z1)
            Nb, Db, D2b = hermite(GAUSS_X[gp], L)
            w = GAUSS_W[gp] * L
            for k in range(nphi):
                phi = 2.0 * np.pi * k / nphi
                _local_field(z1, n, phi, D, PVm, odd, y1, d1)
                # (1/2) W'''[y1, y1, e_i] for the 15 directions, (1/2) f''[y1, y1]
                for i in range(NY):
                    Yj[:, :] = 0.0
                    for r in range(NY):
                        Yj[r, 0] = Y0[r]
                        Yj[r, 2] = y1[r]  # t^1 tau^0: index (1*2 + 0)
                    Yj[i, 1] += 1.0  # tau
                    jet_energy_force(
                        S, Yj, nu, beta, tn_gp[e, gp], tt_gp[e, gp], tab, three, Wj, Fj
                    )
                    g3[i] = Wj[5]  # t^2 tau
                    if i == 0:
                        for r in range(3):
                            f2[r] = Fj[r, 4]  # t^2
                for kk in range(12):
                    _unit_field(Nb, Db, D2b, kk, m, phi, D, PVm, odd, ze, ye, de)
                    acc = 0.0
                    for i in range(NY):
                        acc += g3[i] * ye[i] * S
                    for r in range(3):
                        acc -= lam_cp * f2[r] * de[r]
                    out[NODE_DOFS * e + (0 if kk < 6 else NODE_DOFS) + (kk % 6)] += acc * w / nphi
    return out


@njit(cache=True)
def koiter_terms(
    s_nodes, u, nu, beta, tn_gp, tt_gp, lam_cp, a1, apsi, v0, v2n, n, nphi, D, PVm, odd
):
    """The varphi-averaged terms of Koiter's ``b``: ``(A, B, C)``.

    ``A = psi . R_UU[phi_1, v_2]`` (``v_2 = v0`` (wave number 0) + ``v2n`` (2n)),
    ``B = psi . R_UUU[phi_1, phi_1, phi_1] / 6`` and ``C = psi . R_UU[phi_1, phi_1]``, which
    vanishes for n >= 1 (no quadratic term: the bifurcation is symmetric).
    """
    ne = s_nodes.shape[0] - 1
    ng = GAUSS_X.shape[0]
    # np.int64: an int literal would compile the callee once per value (Literal[int])
    one, zero_, three, four = np.int64(1), np.int64(0), np.int64(3), np.int64(4)
    tabA = jet_table(one, one, one)
    tabB = jet_table(three, one, zero_)
    Y0 = np.empty(NY)
    z = np.empty(NZ)
    y1 = np.empty(NY)
    yp = np.empty(NY)
    y2 = np.empty(NY)
    ya = np.empty(NY)
    d1 = np.empty(3)
    dp = np.empty(3)
    d2 = np.empty(3)
    da = np.empty(3)
    YA = np.empty((NY, 8))
    WA = np.empty(8)
    FA = np.empty((3, 8))
    YB = np.empty((NY, 8))
    WB = np.empty(8)
    FB = np.empty((3, 8))
    A = 0.0
    B = 0.0
    C = 0.0
    for e in range(ne):
        L = s_nodes[e + 1] - s_nodes[e]
        for gp in range(ng):
            s = _base_Y(s_nodes, u, e, gp, Y0)
            S = np.sin(s)
            w = GAUSS_W[gp] * L / nphi
            tn, tt = tn_gp[e, gp], tt_gp[e, gp]
            for k in range(nphi):
                phi = 2.0 * np.pi * k / nphi
                _mode_z(s_nodes, a1, e, gp, z)
                _local_field(z, n, phi, D, PVm, odd, y1, d1)
                _mode_z(s_nodes, apsi, e, gp, z)
                _local_field(z, n, phi, D, PVm, odd, yp, dp)
                _mode_z(s_nodes, v0, e, gp, z)
                _local_field(z, zero_, phi, D, PVm, odd, y2, d2)
                _mode_z(s_nodes, v2n, e, gp, z)
                _local_field(z, 2 * n, phi, D, PVm, odd, ya, da)
                for r in range(NY):
                    y2[r] += ya[r]
                # A: t -> y1, tau -> y2, sig -> ypsi (degrees 1, 1, 1: index i*4 + j*2 + k)
                YA[:, :] = 0.0
                YB[:, :] = 0.0
                for r in range(NY):
                    YA[r, 0] = Y0[r]
                    YA[r, 4] = y1[r]
                    YA[r, 2] = y2[r]
                    YA[r, 1] = yp[r]
                    # B: t -> y1 (degree 3), tau -> ypsi: index i*2 + j
                    YB[r, 0] = Y0[r]
                    YB[r, 2] = y1[r]
                    YB[r, 1] = yp[r]
                jet_energy_force(S, YA, nu, beta, tn, tt, tabA, three, WA, FA)
                jet_energy_force(S, YB, nu, beta, tn, tt, tabB, four, WB, FB)
                a_ = WA[7] * S  # t tau sig: W'''[y1, y2, ypsi]
                b_ = WB[7] * S  # t^3 tau: W''''[y1^3, ypsi] / 6
                c_ = 2.0 * WB[5] * S  # t^2 tau: W'''[y1, y1, ypsi] / 2
                for r in range(3):
                    a_ -= lam_cp * FA[r, 6] * dp[r]  # t tau: f''[y1, y2]
                    b_ -= lam_cp * FB[r, 6] * dp[r]  # t^3: f'''[y1^3] / 6
                    c_ -= lam_cp * 2.0 * FB[r, 4] * dp[r]  # t^2: f''[y1, y1] / 2
                A += a_ * w
                B += b_ * w
                C += c_ * w
    return A, B, C


@njit(cache=True)
def imperfection_form(s_nodes, u, nu, beta, a1, apsi, n, D):
    """The imperfection's form ``int (C e'(Y_ref) y_1) (e'(Y) y_psi) sin s ds``, two modes of ``n``.

    ``Y_ref`` the undeformed cap, ``Y`` the state ``u``: the stress an imperfection of the
    shape ``a1`` locks into the shell, tested with ``apsi`` (without the factor 1/2 of the
    varphi-average, as the mode matrices).
    """
    ne = s_nodes.shape[0] - 1
    ng = GAUSS_X.shape[0]
    Y0 = np.empty(NY)
    Yr = np.empty(NY)
    G0 = np.empty((6, NY))
    Gr = np.empty((6, NY))
    z = np.empty(NZ)
    y1 = np.empty(NY)
    yp = np.empty(NY)
    zero = np.zeros(u.shape[0])
    e0 = np.empty(6)
    er = np.empty(6)
    # the strains' gradients G0, Gr from local_forms_from (called here, not through a
    # helper kernel: that would compile and link it once more); the rest is work space
    eps0 = np.zeros(6)
    H = np.empty((NY, NY))
    Lw = np.empty((3, NY))
    Fw = np.empty(3)
    gW = np.empty(NY)
    out = 0.0
    for e in range(ne):
        L = s_nodes[e + 1] - s_nodes[e]
        for gp in range(ng):
            s = _base_Y(s_nodes, u, e, gp, Y0)
            _base_Y(s_nodes, zero, e, gp, Yr)
            S = np.sin(s)
            local_forms_from(S, Y0, eps0, 0.0, 1.0, 0.0, 0.0, H, Lw, Fw, G0, gW)
            local_forms_from(S, Yr, eps0, 0.0, 1.0, 0.0, 0.0, H, Lw, Fw, Gr, gW)
            _mode_z(s_nodes, a1, e, gp, z)
            _mode_w(z, n, D, y1)
            _mode_z(s_nodes, apsi, e, gp, z)
            _mode_w(z, n, D, yp)
            for k in range(6):
                a = 0.0
                b = 0.0
                for i in range(NY):
                    a += Gr[k, i] * y1[i]
                    b += G0[k, i] * yp[i]
                er[k] = a
                e0[k] = b
            acc = 0.0
            for blk in range(2):
                f = 1.0 if blk == 0 else beta
                i, j, c = 3 * blk, 3 * blk + 1, 3 * blk + 2
                acc += f * (
                    2.0 * (er[i] * e0[i] + er[j] * e0[j])
                    + 2.0 * nu * (er[i] * e0[j] + er[j] * e0[i])
                    + 4.0 * (1.0 - nu) * er[c] * e0[c]
                )
            out += acc * S * GAUSS_W[gp] * L
    return out

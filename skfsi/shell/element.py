r"""Numba kernels of the axisymmetric Koiter shell on cubic Hermite elements.

Dimensionless variables: lengths in ``R``, energy in ``pi E h R^2 / (4 (1 - nu^2))``.
The meridian of the undeformed cap is ``x0(s) = cos(s) - 1``, ``r0(s) = sin(s)``,
``s`` in ``[0, theta]`` the colatitude: the pole sits at ``x = 0`` and the rim lies
upstream (``x < 0``), so the concave side faces the flow. The unknowns are the axial
and radial displacements ``u_x(s)``, ``u_r(s)``, each a C1 cubic Hermite field with
nodal values and s-derivatives; a node carries ``(u_x, u_x', u_r, u_r')``.

With ``psi = x0 + u_x`` and ``phi = r0 + u_r`` (the paper's placement), the fundamental
forms of the deformed mid-surface are, using the unit normal ``n = (-phi', psi') / J``
with ``J = |X'|`` (it points to the centre of the undeformed sphere),

.. math::

    a_{11} = \psi'^2 + \phi'^2,\quad a_{22} = \phi^2,\quad
    b_{11} = (\psi'\phi'' - \phi'\psi'') / J,\quad b_{22} = -\phi\psi' / J,

and the reference values are ``1, sin^2 s, 1, sin^2 s``. The strains, traced with the
reference metric, are ``e1 = a11 - 1``, ``e2 = a22 / sin^2 s - 1``, ``k1 = b11 - 1``,
``k2 = b22 / sin^2 s - 1`` and the energy (the SI's eq. for U_e, with the area element
``sin s ds`` that the print leaves out) is

.. math::

    U_e = \int_0^\theta \left[g(e_1, e_2) + \frac{(h/R)^2}{3} g(k_1, k_2)\right] \sin s\, ds,
    \quad g(a, b) = (1 - \nu)(a^2 + b^2) + \nu (a + b)^2 .

The pressure is a follower load. Its virtual work, in the same units and per unit
``c_p = 8 (1 - nu^2) (dp / E) / (h / R)``, is ``int phi (phi' dpsi - psi' dphi) ds``: the
pressure acts on the concave side and pushes along ``-n``, i.e. downstream.
"""

from __future__ import annotations

import numpy as np

from .._numba import njit  # cache outside the package: see skfsi._numba

__all__ = [
    "BW",
    "NV",
    "GAUSS_X",
    "GAUSS_W",
    "FOLLOWER",
    "VOLUME",
    "TRACTION",
    "hermite",
    "hermite_values",
    "strains",
    "energy_density",
    "assemble",
]

#: Half bandwidth of the assembled matrices: 8 local dofs on two consecutive nodes.
BW = 7
#: Local variables of the energy density: (phi, psi', phi', psi'', phi'').
NV = 5

#: The 4-point Gauss-Legendre rule on an element's unit interval [0, 1]: its points
#: (the shell's Gauss points, where tractions are sampled) and weights (sum 1).
GAUSS_X, GAUSS_W = np.polynomial.legendre.leggauss(4)
GAUSS_X = 0.5 * (GAUSS_X + 1.0)
GAUSS_W = 0.5 * GAUSS_W

#: The kinds of load :func:`assemble` integrates (its ``load_kind``): a uniform follower
#: pressure, the gradient of the SI's enclosed-volume potential, a traction field.
FOLLOWER = 0
VOLUME = 1
TRACTION = 2


@njit(cache=True)
def hermite(xi, L):
    """Cubic Hermite basis on ``[0, L]`` at ``xi`` in [0, 1]: values, d/ds, d2/ds2.

    Order: value at a, slope at a, value at b, slope at b.
    """
    N = np.empty(4)
    D = np.empty(4)
    D2 = np.empty(4)
    x2 = xi * xi
    x3 = x2 * xi
    N[0] = 1.0 - 3.0 * x2 + 2.0 * x3
    N[1] = L * (xi - 2.0 * x2 + x3)
    N[2] = 3.0 * x2 - 2.0 * x3
    N[3] = L * (-x2 + x3)
    D[0] = (-6.0 * xi + 6.0 * x2) / L
    D[1] = 1.0 - 4.0 * xi + 3.0 * x2
    D[2] = (6.0 * xi - 6.0 * x2) / L
    D[3] = -2.0 * xi + 3.0 * x2
    D2[0] = (-6.0 + 12.0 * xi) / (L * L)
    D2[1] = (-4.0 + 6.0 * xi) / L
    D2[2] = (6.0 - 12.0 * xi) / (L * L)
    D2[3] = (-2.0 + 6.0 * xi) / L
    return N, D, D2


def hermite_values(xi, L):
    """:func:`hermite` at many points, in numpy: ``xi``, ``L`` arrays of one shape (or
    scalars); values, d/ds, d2/ds2 of shape ``(*shape, 4)``. The same expressions, so the
    same values bit for bit, without a kernel call per point."""
    xi = np.asarray(xi, dtype=float)
    L = np.broadcast_to(np.asarray(L, dtype=float), xi.shape)
    x2 = xi * xi
    x3 = x2 * xi
    LL = L * L
    N = np.stack([1.0 - 3.0 * x2 + 2.0 * x3, L * (xi - 2.0 * x2 + x3), 3.0 * x2 - 2.0 * x3], -1)
    N = np.concatenate([N, (L * (-x2 + x3))[..., None]], -1)
    D = np.stack(
        [
            (-6.0 * xi + 6.0 * x2) / L,
            1.0 - 4.0 * xi + 3.0 * x2,
            (6.0 * xi - 6.0 * x2) / L,
            -2.0 * xi + 3.0 * x2,
        ],
        -1,
    )
    D2 = np.stack(
        [
            (-6.0 + 12.0 * xi) / LL,
            (-4.0 + 6.0 * xi) / L,
            (6.0 - 12.0 * xi) / LL,
            (-2.0 + 6.0 * xi) / L,
        ],
        -1,
    )
    return N, D, D2


@njit(cache=True)
def strains(S2, v, G, Hs):
    """Strains (e1, e2, k1, k2) at ``v`` with gradients ``G[4, NV]`` and Hessians ``Hs[4]``.

    ``v = (phi, psi', phi', psi'', phi'')`` and ``S2 = sin(s)^2``. ``G`` and ``Hs`` are
    overwritten (preallocated to keep the kernel free of allocations).
    """
    f, p, q, P, Q = v[0], v[1], v[2], v[3], v[4]
    G[:, :] = 0.0
    Hs[:, :, :] = 0.0
    e1 = p * p + q * q - 1.0
    G[0, 1] = 2.0 * p
    G[0, 2] = 2.0 * q
    Hs[0, 1, 1] = 2.0
    Hs[0, 2, 2] = 2.0
    e2 = f * f / S2 - 1.0
    G[1, 0] = 2.0 * f / S2
    Hs[1, 0, 0] = 2.0 / S2
    # K = 1 / J with J = sqrt(p^2 + q^2); it depends on (p, q) only.
    K = 1.0 / np.sqrt(p * p + q * q)
    K3 = K * K * K
    K5 = K3 * K * K
    Kp, Kq = -p * K3, -q * K3
    Kpp, Kqq, Kpq = -K3 + 3.0 * p * p * K5, -K3 + 3.0 * q * q * K5, 3.0 * p * q * K5
    # k1 = N K - 1 with N = p Q - q P: product rule, N bilinear in (p, q) x (P, Q).
    N = p * Q - q * P
    k1 = N * K - 1.0
    G[2, 1] = Q * K + N * Kp
    G[2, 2] = -P * K + N * Kq
    G[2, 3] = -q * K
    G[2, 4] = p * K
    H = Hs[2]
    H[1, 1] = 2.0 * Q * Kp + N * Kpp
    H[2, 2] = -2.0 * P * Kq + N * Kqq
    H[1, 2] = Q * Kq - P * Kp + N * Kpq
    H[1, 3] = -q * Kp
    H[1, 4] = K + p * Kp
    H[2, 3] = -K - q * Kq
    H[2, 4] = p * Kq
    # k2 = -M K / S2 - 1 with M = f p.
    M = f * p
    k2 = -M * K / S2 - 1.0
    G[3, 0] = -p * K / S2
    G[3, 1] = -(f * K + M * Kp) / S2
    G[3, 2] = -(M * Kq) / S2
    H = Hs[3]
    H[0, 1] = -(K + p * Kp) / S2
    H[0, 2] = -(p * Kq) / S2
    H[1, 1] = -(2.0 * f * Kp + M * Kpp) / S2
    H[1, 2] = -(f * Kq + M * Kpq) / S2
    H[2, 2] = -(M * Kqq) / S2
    for a in range(2, 4):
        for i in range(NV):
            for j in range(i + 1, NV):
                Hs[a, j, i] = Hs[a, i, j]
    return e1, e2, k1, k2


@njit(cache=True)
def energy_density(S2, v, nu, beta, G, Hs, g, H):
    """Energy density ``g(e) + beta g(k)``; its gradient and Hessian in ``v`` go to ``g``, ``H``.

    ``beta = (h/R)^2 / 3``; ``G``, ``Hs`` are scratch arrays for :func:`strains`.
    """
    e1, e2, k1, k2 = strains(S2, v, G, Hs)
    W = (1.0 - nu) * (e1 * e1 + e2 * e2) + nu * (e1 + e2) ** 2
    W += beta * ((1.0 - nu) * (k1 * k1 + k2 * k2) + nu * (k1 + k2) ** 2)
    # dW/d(e1, e2, k1, k2) and the constant second derivatives of the quadratic form
    d0 = 2.0 * (e1 + nu * e2)
    d1 = 2.0 * (e2 + nu * e1)
    d2 = 2.0 * beta * (k1 + nu * k2)
    d3 = 2.0 * beta * (k2 + nu * k1)
    for i in range(NV):
        g[i] = d0 * G[0, i] + d1 * G[1, i] + d2 * G[2, i] + d3 * G[3, i]
        for j in range(i, NV):  # symmetric: the lower triangle is mirrored below
            H[i, j] = (
                d0 * Hs[0, i, j]
                + d1 * Hs[1, i, j]
                + d2 * Hs[2, i, j]
                + d3 * Hs[3, i, j]
                + 2.0 * (G[0, i] * G[0, j] + G[1, i] * G[1, j])
                + 2.0 * nu * (G[0, i] * G[1, j] + G[1, i] * G[0, j])
                + 2.0 * beta * (G[2, i] * G[2, j] + G[3, i] * G[3, j])
                + 2.0 * beta * nu * (G[2, i] * G[3, j] + G[3, i] * G[2, j])
            )
            H[j, i] = H[i, j]
    return W


@njit(cache=True)
def assemble(s_nodes, u, nu, beta, load_kind, want_tangent, tn_gp, tt_gp):
    """Energy, internal force, load vector and their tangents of the whole meridian.

    Parameters
    ----------
    s_nodes : (n_nodes,) array
        Node colatitudes, increasing from the pole (or the rod's edge) to the rim.
    u : (4 n_nodes,) array
        Nodal dofs ``(u_x, u_x', u_r, u_r')`` per node.
    nu, beta : float
        Poisson ratio and ``(h/R)^2 / 3``.
    load_kind : int
        ``FOLLOWER`` (a uniform pressure on the concave side), ``TRACTION`` (a traction
        field ``tn_gp``, ``tt_gp``) or ``VOLUME`` (the gradient of the SI's enclosed-volume
        potential, kept to quantify its spurious rim force).
    want_tangent : bool
        Assemble the banded tangents too.
    tn_gp, tt_gp : (n_elements, n_gauss) arrays
        For ``TRACTION``: the normal (along ``n``) and tangential (along the meridian's
        unit tangent, towards the rim) traction on the shell per unit deformed area, at
        the Gauss points, as functions of the material coordinate; a uniform pressure
        on the concave side is ``tn = -1, tt = 0``. Ignored otherwise (pass (0, 0) arrays).

    Returns
    -------
    energy : float
        Elastic energy U_e.
    f_int : (ndof,) array
        dU_e/du.
    g : (ndof,) array
        Load vector per unit ``c_p``.
    K_int, K_g : (2 BW + 1, ndof) arrays
        Banded ``d f_int / du`` and ``d g / du`` in LAPACK ``gbsv`` layout
        (``ab[BW + i - j, j] = A[i, j]``); zero-size when ``want_tangent`` is false.
    """
    n_nodes = s_nodes.shape[0]
    ndof = 4 * n_nodes
    f_int = np.zeros(ndof)
    gl = np.zeros(ndof)
    nb = 2 * BW + 1 if want_tangent else 0
    K_int = np.zeros((nb, ndof if want_tangent else 0))
    K_g = np.zeros((nb, ndof if want_tangent else 0))
    energy = 0.0
    # Scratch, allocated once: the kernel runs inside every Newton iteration.
    G = np.empty((4, NV))
    Hs = np.empty((4, NV, NV))
    gW = np.empty(NV)
    HW = np.empty((NV, NV))
    v = np.empty(NV)
    fe = np.empty(8)
    ge = np.empty(8)
    ke = np.empty((8, 8))
    kg = np.empty((8, 8))
    # Per local dof k: which field it interpolates (0: u_x, 1: u_r) and its basis index.
    fld = np.array([0, 0, 1, 1, 0, 0, 1, 1])
    bas = np.array([0, 1, 0, 1, 2, 3, 2, 3])
    Nk = np.empty(8)
    Dk = np.empty(8)
    D2k = np.empty(8)
    B = np.zeros((NV, 8))
    HB = np.empty((NV, 8))
    ng = GAUSS_X.shape[0]
    # Hermite basis on the unit element at the Gauss points; scaled by L below.
    N1 = np.empty((ng, 4))
    D1 = np.empty((ng, 4))
    D21 = np.empty((ng, 4))
    for gp in range(ng):
        a, b, c = hermite(GAUSS_X[gp], 1.0)
        # element-wise: an array-to-slice assignment compiles numba's shape-mismatch
        # error message (its unicode formatting): ~4 s of the first run's compile
        for i in range(4):
            N1[gp, i] = a[i]
            D1[gp, i] = b[i]
            D21[gp, i] = c[i]
    sc = np.empty(4)
    for e in range(n_nodes - 1):
        sa = s_nodes[e]
        L = s_nodes[e + 1] - sa
        d0 = 4 * e
        fe[:] = 0.0
        ge[:] = 0.0
        if want_tangent:
            ke[:, :] = 0.0
            kg[:, :] = 0.0
        for gp in range(GAUSS_X.shape[0]):
            xi = GAUSS_X[gp]
            s = sa + xi * L
            w = GAUSS_W[gp] * L
            # value basis ~ (1, L), slope ~ (1/L, 1), curvature ~ (1/L^2, 1/L)
            sc[0] = 1.0
            sc[1] = L
            sc[2] = 1.0
            sc[3] = L
            for k in range(8):
                i = bas[k]
                Nk[k] = N1[gp, i] * sc[i]
                Dk[k] = D1[gp, i] * sc[i] / L
                D2k[k] = D21[gp, i] * sc[i] / (L * L)
            sn = np.sin(s)
            cs = np.cos(s)
            psi = cs - 1.0
            phi = sn
            v[0] = sn
            v[1] = -sn
            v[2] = cs
            v[3] = -cs
            v[4] = -sn
            for k in range(8):
                uk = u[d0 + k]
                if fld[k] == 0:
                    psi += Nk[k] * uk
                    v[1] += Dk[k] * uk
                    v[3] += D2k[k] * uk
                else:
                    phi += Nk[k] * uk
                    v[0] += Nk[k] * uk
                    v[2] += Dk[k] * uk
                    v[4] += D2k[k] * uk
            ws = sn * w
            energy += energy_density(sn * sn, v, nu, beta, G, Hs, gW, HW) * ws
            # B^T gW with B sparse: u_x dofs feed (psi', psi''), u_r dofs (phi, phi', phi'')
            for k in range(8):
                if fld[k] == 0:
                    fe[k] += (Dk[k] * gW[1] + D2k[k] * gW[3]) * ws
                else:
                    fe[k] += (Nk[k] * gW[0] + Dk[k] * gW[2] + D2k[k] * gW[4]) * ws
            if want_tangent:
                for k in range(8):
                    B[:, k] = 0.0
                    if fld[k] == 0:
                        B[1, k] = Dk[k]
                        B[3, k] = D2k[k]
                    else:
                        B[0, k] = Nk[k]
                        B[2, k] = Dk[k]
                        B[4, k] = D2k[k]
                for m in range(NV):
                    for j in range(8):
                        acc = 0.0
                        for i in range(NV):
                            acc += HW[m, i] * B[i, j]
                        HB[m, j] = acc * ws
                for k in range(8):
                    for j in range(k, 8):  # B^T H B is symmetric
                        acc = 0.0
                        for m in range(NV):
                            acc += B[m, k] * HB[m, j]
                        ke[k, j] += acc
                        if j != k:
                            ke[j, k] += acc
            dpsi = v[1]
            dphi = v[2]
            tn, tt = -1.0, 0.0  # FOLLOWER: unit pressure on the concave side
            if load_kind == TRACTION:
                tn = tn_gp[e, gp]
                tt = tt_gp[e, gp]
            for k in range(8):
                # test functions of the psi (u_x) and phi (u_r) fields
                tx = Nk[k] if fld[k] == 0 else 0.0
                tr = Nk[k] if fld[k] == 1 else 0.0
                if load_kind != VOLUME:
                    # int phi [tn (-phi' dpsi + psi' dphi) + tt (psi' dpsi + phi' dphi)] ds:
                    # J n = (-phi', psi') and J t = (psi', phi') with J ds the deformed length
                    ge[k] += (
                        phi * ((-tn * dphi + tt * dpsi) * tx + (tn * dpsi + tt * dphi) * tr) * w
                    )
                else:
                    # gradient of V = 1/3 int phi (psi phi' - psi' phi) ds
                    dtx = Dk[k] if fld[k] == 0 else 0.0
                    dtr = Dk[k] if fld[k] == 1 else 0.0
                    ge[k] += (
                        (
                            phi * dphi * tx
                            + (psi * dphi - 2.0 * dpsi * phi) * tr
                            - phi * phi * dtx
                            + phi * psi * dtr
                        )
                        * w
                        / 3.0
                    )
            if want_tangent:
                for k in range(8):
                    xk = Nk[k] if fld[k] == 0 else 0.0
                    rk = Nk[k] if fld[k] == 1 else 0.0
                    dxk = Dk[k] if fld[k] == 0 else 0.0
                    drk = Dk[k] if fld[k] == 1 else 0.0
                    for j in range(8):
                        xj = Nk[j] if fld[j] == 0 else 0.0
                        rj = Nk[j] if fld[j] == 1 else 0.0
                        dxj = Dk[j] if fld[j] == 0 else 0.0
                        drj = Dk[j] if fld[j] == 1 else 0.0
                        if load_kind != VOLUME:
                            d_gx = -tn * (rj * dphi + phi * drj) + tt * (rj * dpsi + phi * dxj)
                            d_gr = tn * (rj * dpsi + phi * dxj) + tt * (rj * dphi + phi * drj)
                            kg[k, j] += (xk * d_gx + rk * d_gr) * w
                        else:
                            kg[k, j] += (
                                (
                                    dphi * (xk * rj + rk * xj)
                                    + phi * (xk * drj + drk * xj)
                                    - 2.0 * dpsi * rk * rj
                                    - 2.0 * phi * (rk * dxj + dxk * rj)
                                    + psi * (rk * drj + drk * rj)
                                )
                                * w
                                / 3.0
                            )
        for k in range(8):
            f_int[d0 + k] += fe[k]
            gl[d0 + k] += ge[k]
        if want_tangent:
            for k in range(8):
                for j in range(8):
                    K_int[BW + k - j, d0 + j] += ke[k, j]
                    K_g[BW + k - j, d0 + j] += kg[k, j]
    return energy, f_int, gl, K_int, K_g

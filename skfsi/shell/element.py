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

import math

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


#: Variables at a Gauss point in :func:`assemble`: (psi, phi, psi', phi', psi'', phi'').
NY = 6
#: The unit element's cubic Hermite basis at the Gauss points (values, d/dxi, d2/dxi2),
#: :func:`hermite`'s bit for bit: :func:`assemble` scales them to each element (numba
#: freezes global arrays into the kernel as constants).
_N1, _D1, _D21 = hermite_values(GAUSS_X, 1.0)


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
    # One flat kernel, its scratch allocated once (it runs inside every Newton iteration)
    # and of two array kinds only: numba's compile grows with the operations it types
    # and lowers, each call of a kernel and each array signature costs more (see
    # validation/bench_compile.py). At a Gauss point y = y0 + B u_e holds
    # (psi, phi, psi', phi', psi'', phi'') from the element's 8 dofs; B's zeros never change.
    B = np.zeros((NY, 8))
    y = np.zeros(NY)
    # The strains' gradients G[a] in y and their Hessians' upper triangles Hs[a NY + i, j]
    # (e1's constant); the energy density's gradient gW and Hessian HW; the load's
    # integrand c[t] per test variable t in (psi, phi, psi', phi') and its gradients
    # Cg[t]; H B; the element's vectors and matrices.
    G = np.zeros((4, NY))
    Hs = np.zeros((4 * NY, NY))
    Hs[2, 2] = 2.0
    Hs[3, 3] = 2.0
    gW = np.zeros(NY)
    HW = np.zeros((NY, NY))
    c = np.zeros(NY)
    Cg = np.zeros((NY, NY))
    HB = np.zeros((NY, 8))
    fe = np.zeros(8)
    ge = np.zeros(8)
    ke = np.zeros((8, 8))
    kg = np.zeros((8, 8))
    for e in range(n_nodes - 1):
        sa = s_nodes[e]
        L = s_nodes[e + 1] - sa
        d0 = 4 * e
        for k in range(8):
            fe[k] = 0.0
            ge[k] = 0.0
            for j in range(8):
                ke[k, j] = 0.0
                kg[k, j] = 0.0
        for gp in range(GAUSS_X.shape[0]):
            s = sa + GAUSS_X[gp] * L
            w = GAUSS_W[gp] * L
            # basis i (node i >> 1) scaled to the element: value ~ (1, L), slope ~
            # (1/L, 1), curvature ~ (1/L^2, 1/L); u_x's dof 4 (i >> 1) + (i & 1), u_r's + 2
            for i in range(4):
                sc = L if i & 1 else 1.0
                kx = 4 * (i >> 1) + (i & 1)
                B[0, kx] = _N1[gp, i] * sc
                B[2, kx] = _D1[gp, i] * sc / L
                B[4, kx] = _D21[gp, i] * sc / (L * L)
                B[1, kx + 2] = B[0, kx]
                B[3, kx + 2] = B[2, kx]
                B[5, kx + 2] = B[4, kx]
            sn = math.sin(s)
            cs = math.cos(s)
            y[0] = cs - 1.0
            y[1] = sn
            y[2] = -sn
            y[3] = cs
            y[4] = -cs
            y[5] = -sn
            for m in range(NY):
                for k in range(8):
                    y[m] += B[m, k] * u[d0 + k]
            psi = y[0]
            phi = y[1]
            p = y[2]
            q = y[3]
            P = y[4]
            Q = y[5]
            # The strains of :func:`strains` (the same expressions): e1 = p^2 + q^2 - 1,
            # e2 = phi^2 / S2 - 1, k1 = N K - 1 with N = p Q - q P (bilinear in (p, q) x
            # (P, Q)) and K = 1 / J = 1 / sqrt(p^2 + q^2), k2 = -M K / S2 - 1 with M = phi p.
            S2 = sn * sn
            e1 = p * p + q * q - 1.0
            G[0, 2] = 2.0 * p
            G[0, 3] = 2.0 * q
            e2 = phi * phi / S2 - 1.0
            G[1, 1] = 2.0 * phi / S2
            Hs[NY + 1, 1] = 2.0 / S2
            K = 1.0 / math.sqrt(p * p + q * q)
            K3 = K * K * K
            K5 = K3 * K * K
            Kp = -p * K3
            Kq = -q * K3
            Kpp = -K3 + 3.0 * p * p * K5
            Kqq = -K3 + 3.0 * q * q * K5
            Kpq = 3.0 * p * q * K5
            N = p * Q - q * P
            k1 = N * K - 1.0
            G[2, 2] = Q * K + N * Kp
            G[2, 3] = -P * K + N * Kq
            G[2, 4] = -q * K
            G[2, 5] = p * K
            Hs[2 * NY + 2, 2] = 2.0 * Q * Kp + N * Kpp
            Hs[2 * NY + 3, 3] = -2.0 * P * Kq + N * Kqq
            Hs[2 * NY + 2, 3] = Q * Kq - P * Kp + N * Kpq
            Hs[2 * NY + 2, 4] = -q * Kp
            Hs[2 * NY + 2, 5] = K + p * Kp
            Hs[2 * NY + 3, 4] = -K - q * Kq
            Hs[2 * NY + 3, 5] = p * Kq
            M = phi * p
            k2 = -M * K / S2 - 1.0
            G[3, 1] = -p * K / S2
            G[3, 2] = -(phi * K + M * Kp) / S2
            G[3, 3] = -(M * Kq) / S2
            Hs[3 * NY + 1, 2] = -(K + p * Kp) / S2
            Hs[3 * NY + 1, 3] = -(p * Kq) / S2
            Hs[3 * NY + 2, 2] = -(2.0 * phi * Kp + M * Kpp) / S2
            Hs[3 * NY + 2, 3] = -(phi * Kq + M * Kpq) / S2
            Hs[3 * NY + 3, 3] = -(M * Kqq) / S2
            # :func:`energy_density`: g(e) + beta g(k), its gradient and Hessian in y;
            # d_a = dW/d(e1, e2, k1, k2), the quadratic form's second derivatives constant
            # (a product, not ** 2: numba compiles an integer power for it)
            W = (1.0 - nu) * (e1 * e1 + e2 * e2) + nu * ((e1 + e2) * (e1 + e2))
            W += beta * ((1.0 - nu) * (k1 * k1 + k2 * k2) + nu * ((k1 + k2) * (k1 + k2)))
            d_0 = 2.0 * (e1 + nu * e2)
            d_1 = 2.0 * (e2 + nu * e1)
            d_2 = 2.0 * beta * (k1 + nu * k2)
            d_3 = 2.0 * beta * (k2 + nu * k1)
            for i in range(NY):
                gW[i] = d_0 * G[0, i] + d_1 * G[1, i] + d_2 * G[2, i] + d_3 * G[3, i]
                for j in range(i, NY):  # symmetric: the lower triangle is mirrored
                    HW[i, j] = (
                        d_0 * Hs[i, j]
                        + d_1 * Hs[NY + i, j]
                        + d_2 * Hs[2 * NY + i, j]
                        + d_3 * Hs[3 * NY + i, j]
                        + 2.0 * (G[0, i] * G[0, j] + G[1, i] * G[1, j])
                        + 2.0 * nu * (G[0, i] * G[1, j] + G[1, i] * G[0, j])
                        + 2.0 * beta * (G[2, i] * G[2, j] + G[3, i] * G[3, j])
                        + 2.0 * beta * nu * (G[2, i] * G[3, j] + G[3, i] * G[2, j])
                    )
                    HW[j, i] = HW[i, j]
            ws = sn * w
            energy += W * ws
            if load_kind == VOLUME:
                # gradient of V = 1/3 int phi (psi phi' - psi' phi) ds
                c[0] = phi * q / 3.0
                c[1] = (psi * q - 2.0 * p * phi) / 3.0
                c[2] = -phi * phi / 3.0
                c[3] = phi * psi / 3.0
                Cg[0, 1] = q / 3.0
                Cg[0, 3] = phi / 3.0
                Cg[1, 0] = q / 3.0
                Cg[1, 1] = -2.0 * p / 3.0
                Cg[1, 2] = -2.0 * phi / 3.0
                Cg[1, 3] = psi / 3.0
                Cg[2, 1] = -2.0 * phi / 3.0
                Cg[3, 0] = phi / 3.0
                Cg[3, 1] = psi / 3.0
            else:
                # int phi [tn (-phi' dpsi + psi' dphi) + tt (psi' dpsi + phi' dphi)] ds:
                # J n = (-phi', psi') and J t = (psi', phi') with J ds the deformed
                # length; FOLLOWER: a unit pressure on the concave side, tn = -1, tt = 0
                tn, tt = -1.0, 0.0
                if load_kind == TRACTION:
                    tn = tn_gp[e, gp]
                    tt = tt_gp[e, gp]
                A = -tn * q + tt * p
                C = tn * p + tt * q
                c[0] = phi * A
                c[1] = phi * C
                Cg[0, 1] = A
                Cg[0, 2] = phi * tt
                Cg[0, 3] = -tn * phi
                Cg[1, 1] = C
                Cg[1, 2] = phi * tn
                Cg[1, 3] = phi * tt
            # B^T gW and B^T c; B^T HW B (symmetric) and B^T Cg B
            for k in range(8):
                acc = 0.0
                acl = 0.0
                for m in range(NY):
                    acc += B[m, k] * gW[m]
                    acl += B[m, k] * c[m]
                fe[k] += acc * ws
                ge[k] += acl * w
            if not want_tangent:
                continue
            for m in range(NY):
                for j in range(8):
                    acc = 0.0
                    acl = 0.0
                    for i in range(NY):
                        acc += HW[m, i] * B[i, j]
                        acl += Cg[m, i] * B[i, j]
                    HB[m, j] = acc * ws
                    acl *= w
                    for k in range(8):
                        kg[k, j] += B[m, k] * acl
            for k in range(8):
                for j in range(k, 8):
                    acc = 0.0
                    for m in range(NY):
                        acc += B[m, k] * HB[m, j]
                    ke[k, j] += acc
                    if j != k:
                        ke[j, k] += acc
        for k in range(8):
            f_int[d0 + k] += fe[k]
            gl[d0 + k] += ge[k]
            if want_tangent:
                for j in range(8):
                    K_int[BW + k - j, d0 + j] += ke[k, j]
                    K_g[BW + k - j, d0 + j] += kg[k, j]
    return energy, f_int, gl, K_int, K_g

r"""Numba kernels of the shell's harmonic (Fourier-mode) tangent about an axisymmetric state.

The axisymmetric state of :mod:`~skfsi.shell.element` is ``X(s) = psi(s) e_x + phi(s)
e_r(varphi)``. A perturbation of circumferential wave number ``n``,

.. math::

    \delta X = U_x(s) \cos n\varphi\, e_x + U_r(s) \cos n\varphi\, e_r
        + V(s) \sin n\varphi\, e_\varphi,

changes the 15 local variables ``Y = (X_1, X_2, X_11, X_12, X_22)`` (the derivatives of the
position in ``s`` = 1 and ``varphi`` = 2, each a 3-vector in the frame ``(e_x, e_r,
e_varphi)`` at ``varphi``) linearly. The energy of the 3D Koiter shell is that of
:mod:`~skfsi.shell.element` written for a general surface,

.. math::

    e_{11} = X_1\cdot X_1 - 1,\ e_{22} = \frac{X_2\cdot X_2}{\sin^2 s} - 1,\
    e_{12} = \frac{X_1\cdot X_2}{\sin s},\
    b_{\alpha\beta} = X_{\alpha\beta}\cdot \frac{N}{|N|},\ N = X_2\times X_1,

``k_11 = b_11 - 1``, ``k_22 = b_22 / sin^2 s - 1``, ``k_12 = b_12 / sin s`` and the density
``g(e) + beta g(k)``, ``g = (1 - nu)(e11^2 + e22^2 + 2 e12^2) + nu (e11 + e22)^2`` (physical
components of twice the Green strain and of the curvature change): for an axisymmetric
state these are the strains of :func:`~skfsi.shell.element.strains`, so the tangent of wave
number 0 is the axisymmetric tangent. Its second variation about the state is ``y^T H y``
with ``H = J^T C J + sum_i sigma_i d^2 e_i / dY^2``: elastic and prestress (geometric)
stiffness from the same energy.

Averaged over ``varphi``, the mode's components of ``Y`` are, up to the factor ``i`` of
the components odd under the reflection ``varphi -> -varphi``, real linear functions of
``z = (U_x, U_x', U_x'', U_r, U_r', U_r'', V, V', V'')`` with coefficients polynomial in n:
``Y = (D_0 + n D_1 + n^2 D_2) z`` (see :data:`D_ROWS`). The reflection symmetry of the
state makes the mixed (even-odd) entries of ``H`` vanish, so the varphi-average of the
second variation is ``(1/2) z^T D_n^T H D_n z`` for ``n >= 1`` (``z^T D_0^T H D_0 z`` for
``n = 0``): the matrices here omit that factor 1/2 for every n, the eigenvalues of
``K_n x = mu M_n x`` do not depend on it.

``V`` enters through ``V''`` in the prestress of the moments (``sigma_k11 2 dX_11 . dn``),
so it is interpolated like ``U_x`` and ``U_r``: C1 cubic Hermite, a node carrying ``(U_x,
U_x', U_r, U_r', V, V')``.

The follower load is the traction of :mod:`~skfsi.shell.element`, ``t_n n + t_t t`` per unit
deformed area (``n = N / |N|``, ``t = X_1 / |X_1|``), i.e. the force ``t_n N + t_t (|N| /
|X_1|) X_1`` per unit ``ds dvarphi``; its linearisation is the (non-symmetric) load
stiffness. The traction field itself is that of the axisymmetric state; the flow's own
response to the mode's shape is :mod:`skfsi.coupling.flow_stiffness` (added in
:mod:`.harmonic`).
"""

from __future__ import annotations

import numpy as np

from .._numba import njit
from .element import GAUSS_W, GAUSS_X, hermite

#: Half bandwidth of the harmonic matrices: 12 local dofs on two consecutive nodes.
BWH = 11
#: Dofs per node: (U_x, U_x', U_r, U_r', V, V').
NODE_DOFS = 6
NY = 15
NZ = 9
#: The local variables the normal depends on: ``X_1, X_2`` (the first 6 of ``Y``).
NA = 6

# D_n = D0 + n D1 + n^2 D2 as (row of Y, column of z, coefficient) triples per power of n.
# z = (Ux, Ux', Ux'', Ur, Ur', Ur'', V, V', V''); Y = X1 (0-2), X2 (3-5), X11 (6-8),
# X12 (9-11), X22 (12-14), each (x, r, varphi). The odd components (X1_phi, X2_x, X2_r,
# X11_phi, X12_x, X12_r, X22_phi) carry the factor i of the mode, dropped.
_D0 = (
    (0, 1, 1.0), (1, 4, 1.0), (2, 7, -1.0), (4, 6, 1.0), (5, 3, 1.0), (6, 2, 1.0),
    (7, 5, 1.0), (8, 8, -1.0), (10, 7, 1.0), (11, 4, 1.0), (13, 3, -1.0), (14, 6, 1.0),
)  # fmt: skip
_D1 = (
    (3, 0, 1.0), (4, 3, 1.0), (5, 6, 1.0), (9, 1, 1.0), (10, 4, 1.0), (11, 7, 1.0),
    (13, 6, -2.0), (14, 3, 2.0),
)  # fmt: skip
_D2 = ((12, 0, -1.0), (13, 3, -1.0), (14, 6, 1.0))


def _dense(rows) -> np.ndarray:
    D = np.zeros((NY, NZ))
    for i, j, c in rows:
        D[i, j] = c
    return D


#: ``D_ROWS[p]``: the coefficient of ``n^p`` in the map from z to Y (15 x 9).
D_ROWS = np.stack([_dense(_D0), _dense(_D1), _dense(_D2)])
#: The displacement ``(U_x, U_r, -V)`` (its varphi component with the factor i dropped).
PV = np.zeros((3, NZ))
PV[0, 0] = 1.0
PV[1, 3] = 1.0
PV[2, 6] = -1.0
#: Which of the 15 local variables are odd under varphi -> -varphi (their H entries with
#: the even ones vanish for an axisymmetric state).
ODD = np.array([2, 3, 4, 8, 9, 10, 14])
#: ``ODD`` as a mask over the 15 local variables.
ODD_MASK = np.zeros(NY, dtype=np.bool_)
ODD_MASK[ODD] = True


@njit(cache=True)
def _ab(A, B, out):
    """``out = A B`` (loops: one compiled matrix product for every shape)."""
    for i in range(A.shape[0]):
        for j in range(B.shape[1]):
            acc = 0.0
            for k in range(A.shape[1]):
                acc += A[i, k] * B[k, j]
            out[i, j] = acc


@njit(cache=True)
def _atb(A, B, out):
    """``out = A^T B``."""
    for i in range(A.shape[1]):
        for j in range(B.shape[1]):
            acc = 0.0
            for k in range(A.shape[0]):
                acc += A[k, i] * B[k, j]
            out[i, j] = acc


@njit(cache=True)
def _atv(A, v, out):
    """``out = A^T v``."""
    for i in range(A.shape[1]):
        acc = 0.0
        for k in range(A.shape[0]):
            acc += A[k, i] * v[k]
        out[i] = acc


@njit(cache=True)
def _cross(a, out):
    """``out = [a]_x``, the matrix of ``b -> a x b``."""
    out[0, 0] = 0.0
    out[0, 1] = -a[2]
    out[0, 2] = a[1]
    out[1, 0] = a[2]
    out[1, 1] = 0.0
    out[1, 2] = -a[0]
    out[2, 0] = -a[1]
    out[2, 1] = a[0]
    out[2, 2] = 0.0


@njit(cache=True)
def local_forms(S, Y, nu, beta, tn, tt, H, L, F, G, gW):
    """Hessian ``H`` (15 x 15) of the energy density and load derivative ``L`` (3 x 15) at ``Y``.

    ``S = sin s``; ``Y = (X_1, X_2, X_11, X_12, X_22)`` in a local orthonormal frame;
    ``tn``, ``tt`` the follower traction (per unit ``c_p``). ``H``, ``L``, the force
    ``F`` (3, per unit ``ds dvarphi``), the strain gradients ``G`` (6 x 15, strains in
    the order e11, e22, e12, k11, k22, k12) and the energy's gradient ``gW`` (15) are
    overwritten. Returns the energy density ``g(e) + beta g(k)``.
    """
    # a fresh (writable) array, not a module-level one: numba types a global array as
    # read-only, and local_forms_from would compile a second time for that signature
    eps0 = np.zeros(6)
    return local_forms_from(S, Y, eps0, nu, beta, tn, tt, H, L, F, G, gW)


@njit(cache=True)
def local_strains(S, Y, eps):
    """The strains ``eps`` (6: e11, e22, e12, k11, k22, k12) of the surface ``Y``.

    The same expressions as :func:`local_forms`; for the imperfect cap, the strains of its
    stress-free shape (:func:`local_forms_from`).
    """
    X1 = Y[0:3]
    X2 = Y[3:6]
    N = np.empty(3)
    N[0] = X2[1] * X1[2] - X2[2] * X1[1]
    N[1] = X2[2] * X1[0] - X2[0] * X1[2]
    N[2] = X2[0] * X1[1] - X2[1] * X1[0]
    nn = np.sqrt(N[0] ** 2 + N[1] ** 2 + N[2] ** 2)
    eps[0] = X1[0] ** 2 + X1[1] ** 2 + X1[2] ** 2 - 1.0
    eps[1] = (X2[0] ** 2 + X2[1] ** 2 + X2[2] ** 2) / (S * S) - 1.0
    eps[2] = (X1[0] * X2[0] + X1[1] * X2[1] + X1[2] * X2[2]) / S
    offs = (6, 12, 9)
    scale = (1.0, 1.0 / (S * S), 1.0 / S)
    refs = (1.0, 1.0, 0.0)
    for c in range(3):
        o = offs[c]
        b = (Y[o] * N[0] + Y[o + 1] * N[1] + Y[o + 2] * N[2]) / nn
        eps[3 + c] = b * scale[c] - refs[c]


@njit(cache=True)
def local_forms_from(S, Y, eps0, nu, beta, tn, tt, H, L, F, G, gW):
    """:func:`local_forms` of a shell whose stress-free state has the strains ``eps0``.

    The energy density is ``g(e - e0) + beta g(k - k0)``: a stress-free imperfection of
    the shape whose local variables give ``eps0`` (:func:`local_strains`); the gradients
    and the prestress use ``Y``, the stresses ``C (eps(Y) - eps0)``.

    The normal's derivative ``dN = A dY`` involves ``X_1, X_2`` only (the first 6 of the
    15 local variables, :data:`NA`): the loops below run over the nonzero blocks (the
    membrane strains' gradients, ``A`` and the curvature prestress's ``A^T P A`` terms),
    a third of the work of the full 15 x 15 loops.
    """
    X1 = Y[0:3]
    X2 = Y[3:6]
    S2 = S * S
    N = np.empty(3)
    N[0] = X2[1] * X1[2] - X2[2] * X1[1]
    N[1] = X2[2] * X1[0] - X2[0] * X1[2]
    N[2] = X2[0] * X1[1] - X2[1] * X1[0]
    nn = np.sqrt(N[0] ** 2 + N[1] ** 2 + N[2] ** 2)
    n = np.empty(3)
    for i in range(3):
        n[i] = N[i] / nn
    P = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            P[i, j] = (1.0 if i == j else 0.0) - n[i] * n[j]
    # dN = A dY: dN = X2 x dX1 + dX2 x X1 (columns NA.. of A are zero: not stored)
    A = np.empty((3, NA))
    C3 = np.empty((3, 3))
    # element loops, not slice assignments: numba compiles a shape-mismatch message
    # for each of those (seconds of the first run; tests/test_kernel_compile.py)
    _cross(X2, C3)
    for i in range(3):
        for j in range(3):
            A[i, j] = C3[i, j]
    _cross(X1, C3)
    for i in range(3):
        for j in range(3):
            A[i, 3 + j] = -C3[i, j]
    PA = np.empty((3, NA))
    _ab(P, A, PA)
    AtPA = np.empty((NA, NA))
    _atb(A, PA, AtPA)
    An = np.empty(NA)
    _atv(A, n, An)
    Am = np.empty(NA)
    # strains and their gradients, order (e11, e22, e12, k11, k22, k12)
    eps = np.empty(6)
    G[:, :] = 0.0
    eps[0] = X1[0] ** 2 + X1[1] ** 2 + X1[2] ** 2 - 1.0
    eps[1] = (X2[0] ** 2 + X2[1] ** 2 + X2[2] ** 2) / S2 - 1.0
    eps[2] = (X1[0] * X2[0] + X1[1] * X2[1] + X1[2] * X2[2]) / S
    for i in range(3):
        G[0, i] = 2.0 * X1[i]
        G[1, 3 + i] = 2.0 * X2[i] / S2
        G[2, i] = X2[i] / S
        G[2, 3 + i] = X1[i] / S
    # curvatures: (strain index, block offset of X_ab, scale c_ab, reference)
    offs = (6, 12, 9)
    scale = (1.0, 1.0 / S2, 1.0 / S)
    refs = (1.0, 1.0, 0.0)
    ms = np.empty((3, 3))
    for c in range(3):
        o = offs[c]
        b = Y[o] * n[0] + Y[o + 1] * n[1] + Y[o + 2] * n[2]
        for i in range(3):
            ms[c, i] = (P[i, 0] * Y[o] + P[i, 1] * Y[o + 1] + P[i, 2] * Y[o + 2]) / nn
        eps[3 + c] = b * scale[c] - refs[c]
        for k in range(NA):
            G[3 + c, k] = (A[0, k] * ms[c, 0] + A[1, k] * ms[c, 1] + A[2, k] * ms[c, 2]) * scale[c]
        for i in range(3):
            G[3 + c, o + i] += n[i] * scale[c]
    for k in range(6):
        eps[k] -= eps0[k]
    e11, e22, e12, k11, k22, k12 = eps[0], eps[1], eps[2], eps[3], eps[4], eps[5]
    W = (1.0 - nu) * (e11 * e11 + e22 * e22 + 2.0 * e12 * e12) + nu * (e11 + e22) ** 2
    W += beta * ((1.0 - nu) * (k11 * k11 + k22 * k22 + 2.0 * k12 * k12) + nu * (k11 + k22) ** 2)
    sig = np.empty(6)
    sig[0] = 2.0 * (e11 + nu * e22)
    sig[1] = 2.0 * (e22 + nu * e11)
    sig[2] = 4.0 * (1.0 - nu) * e12
    sig[3] = 2.0 * beta * (k11 + nu * k22)
    sig[4] = 2.0 * beta * (k22 + nu * k11)
    sig[5] = 4.0 * beta * (1.0 - nu) * k12
    for i in range(NY):
        acc = 0.0
        for k in range(6):
            acc += sig[k] * G[k, i]
        gW[i] = acc
    # elastic part J^T C J: C G first (C is block diagonal: membrane, bending), then G^T
    # (C G), the membrane rows over the first NA columns only, symmetric: the upper half
    CG = np.empty((6, NY))
    for blk in range(2):
        f = 1.0 if blk == 0 else beta
        a, b, c = 3 * blk, 3 * blk + 1, 3 * blk + 2
        for j in range(NY):
            CG[a, j] = f * 2.0 * (G[a, j] + nu * G[b, j])
            CG[b, j] = f * 2.0 * (G[b, j] + nu * G[a, j])
            CG[c, j] = f * 4.0 * (1.0 - nu) * G[c, j]
    for i in range(NY):
        for j in range(i, NY):
            acc = 0.0
            if i < NA and j < NA:
                acc = G[0, i] * CG[0, j] + G[1, i] * CG[1, j] + G[2, i] * CG[2, j]
            H[i, j] = acc + G[3, i] * CG[3, j] + G[4, i] * CG[4, j] + G[5, i] * CG[5, j]
    for i in range(NY):
        for j in range(i):
            H[i, j] = H[j, i]
    # prestress: membrane strains are quadratic in Y
    for i in range(3):
        H[i, i] += 2.0 * sig[0]
        H[3 + i, 3 + i] += 2.0 * sig[1] / S2
        H[i, 3 + i] += sig[2] / S
        H[3 + i, i] += sig[2] / S
    # prestress of the curvatures: the second variation of b = X_ab . N / |N|
    for c in range(3):
        w = sig[3 + c] * scale[c]
        if w == 0.0:
            continue
        o = offs[c]
        nX = Y[o] * n[0] + Y[o + 1] * n[1] + Y[o + 2] * n[2]
        _atv(A, ms[c], Am)
        for i in range(NA):
            for j in range(NA):
                H[i, j] -= w * ((An[i] * Am[j] + Am[i] * An[j]) / nn + nX * AtPA[i, j] / nn**2)
        for i in range(3):
            for j in range(NA):
                H[o + i, j] += w * PA[i, j] / nn
                H[j, o + i] += w * PA[i, j] / nn
        _cross(ms[c], C3)
        for i in range(3):
            for j in range(3):
                H[i, 3 + j] += w * C3[i, j]
                H[3 + j, i] += w * C3[i, j]
    # follower load: t_n N + t_t (|N| / |X1|) X1, and its derivative
    J = np.sqrt(X1[0] ** 2 + X1[1] ** 2 + X1[2] ** 2)
    rho = nn / J
    for i in range(3):
        F[i] = tn * N[i] + tt * rho * X1[i]
        for j in range(NA):
            L[i, j] = tn * A[i, j] + tt * X1[i] * An[j] / J
        for j in range(NA, NY):
            L[i, j] = 0.0
        for j in range(3):
            L[i, j] -= tt * rho * X1[i] * X1[j] / (J * J)
        L[i, i] += tt * rho
    return W


@njit(cache=True)
def base_variables(s, ux, dux, d2ux, ur, dur, d2ur, Y):
    """``Y`` of the axisymmetric state at colatitude ``s`` from the displacement fields."""
    sn, cs = np.sin(s), np.cos(s)
    dpsi = -sn + dux
    d2psi = -cs + d2ux
    phi = sn + ur
    dphi = cs + dur
    d2phi = -sn + d2ur
    Y[:] = 0.0
    Y[0] = dpsi
    Y[1] = dphi
    Y[5] = phi
    Y[6] = d2psi
    Y[7] = d2phi
    Y[11] = dphi
    Y[13] = -phi


@njit(cache=True)
def _basis(L, gp):
    """Hermite values, d/ds, d2/ds2 on an element of length ``L`` at Gauss point ``gp``."""
    N, D, D2 = hermite(GAUSS_X[gp], L)
    return N, D, D2


def _sparse(D: np.ndarray):
    """``(rows, cols, vals, counts)`` of the nonzeros of each of the matrices ``D[p]``."""
    nnz = max(int(np.count_nonzero(Dp)) for Dp in D)
    rows = np.zeros((len(D), nnz), dtype=np.int64)
    cols = np.zeros((len(D), nnz), dtype=np.int64)
    vals = np.zeros((len(D), nnz))
    counts = np.zeros(len(D), dtype=np.int64)
    for p, Dp in enumerate(D):
        i, j = np.nonzero(Dp)
        counts[p] = i.size
        rows[p, : i.size], cols[p, : i.size], vals[p, : i.size] = i, j, Dp[i, j]
    return rows, cols, vals, counts


#: :data:`D_ROWS` and :data:`PV` as sparse triplets (the kernels loop over their nonzeros).
D_SPARSE = _sparse(D_ROWS)
PV_SPARSE = _sparse(PV[None])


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
def _mode_z(s_nodes, a, e, gp, z):
    """``z`` (9) of the 6-dof-per-node field ``a`` at Gauss point ``gp`` of element ``e``."""
    L = s_nodes[e + 1] - s_nodes[e]
    N, Dd, D2 = hermite(GAUSS_X[gp], L)
    z[:] = 0.0
    d0 = NODE_DOFS * e
    for k in range(4):
        node = d0 + (0 if k < 2 else NODE_DOFS) + (k % 2)
        for f in range(3):
            v = a[node + 2 * f]
            z[3 * f] += N[k] * v
            z[3 * f + 1] += Dd[k] * v
            z[3 * f + 2] += D2[k] * v


@njit(cache=True)
def _mode_w(z, m, D, w):
    """``w = D_m z``: the amplitudes of the 15 local variables of a mode of wave number m."""
    for i in range(NY):
        acc = 0.0
        for p in range(3):
            mp = float(m) ** p
            for j in range(NZ):
                acc += mp * D[p, i, j] * z[j]
        w[i] = acc


@njit(cache=True)
def _local_field(z, m, phi, D, PVm, odd, y, d):
    """The mode ``z`` of wave number ``m`` at angle ``phi``: local variables and displacement."""
    c, s = np.cos(m * phi), np.sin(m * phi)
    _mode_w(z, m, D, y)
    for i in range(NY):
        y[i] *= -s if odd[i] else c
    for i in range(3):
        acc = 0.0
        for j in range(NZ):
            acc += PVm[i, j] * z[j]
        d[i] = acc * (-s if i == 2 else c)


@njit(cache=True)
def _base_Y(s_nodes, u, e, gp, Y):
    """``Y`` of the axisymmetric state ``u`` (4 dofs per node) at a Gauss point; returns s."""
    L = s_nodes[e + 1] - s_nodes[e]
    N, Dd, D2 = hermite(GAUSS_X[gp], L)
    d0 = 4 * e
    ux = dux = d2ux = ur = dur = d2ur = 0.0
    for k in range(4):
        ix = d0 + (0 if k < 2 else 4) + (k % 2)
        ux += N[k] * u[ix]
        dux += Dd[k] * u[ix]
        d2ux += D2[k] * u[ix]
        ur += N[k] * u[ix + 2]
        dur += Dd[k] * u[ix + 2]
        d2ur += D2[k] * u[ix + 2]
    s = s_nodes[e] + GAUSS_X[gp] * L
    base_variables(s, ux, dux, d2ux, ur, dur, d2ur, Y)
    return s


@njit(cache=True)
def koiter_rhs(s_nodes, u, nu, beta, tn_gp, tt_gp, lam_cp, a1, n, m, nphi, D, PVm, odd):
    """``F_j = (1/2) R_UU[phi_1, phi_1] . e_j`` for the basis functions ``e_j`` of wave number m.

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
    fld = np.array([0, 0, 1, 1, 2, 2, 0, 0, 1, 1, 2, 2])
    bas = np.array([0, 1, 0, 1, 0, 1, 2, 3, 2, 3, 2, 3])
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
                    ze[:] = 0.0
                    f = fld[kk]
                    b = bas[kk]
                    ze[3 * f] = Nb[b]
                    ze[3 * f + 1] = Db[b]
                    ze[3 * f + 2] = D2b[b]
                    _local_field(ze, m, phi, D, PVm, odd, ye, de)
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
def _strain_gradients(S, Y, G):
    """Gradients ``G`` (6 x 15) of the strains (e11, e22, e12, k11, k22, k12) at ``Y``."""
    H = np.empty((NY, NY))
    L = np.empty((3, NY))
    F = np.empty(3)
    gW = np.empty(NY)
    local_forms(S, Y, 0.0, 1.0, 0.0, 0.0, H, L, F, G, gW)


@njit(cache=True)
def imperfection_form(s_nodes, u, nu, beta, a1, apsi, n, D):
    """``int (C e'(Y_ref) y_1) . (e'(Y) y_psi) sin s ds`` for two modes of wave number ``n``.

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
    out = 0.0
    for e in range(ne):
        L = s_nodes[e + 1] - s_nodes[e]
        for gp in range(ng):
            s = _base_Y(s_nodes, u, e, gp, Y0)
            _base_Y(s_nodes, zero, e, gp, Yr)
            S = np.sin(s)
            _strain_gradients(S, Y0, G0)
            _strain_gradients(S, Yr, Gr)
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
    nl = 12 * nh
    yb = np.empty((nl, NY))
    db = np.empty((nl, 3))
    Hy = np.empty((nl, NY))
    Ly = np.empty((nl, 3))
    idx = np.empty(nl, dtype=np.int64)
    fld = np.array([0, 0, 1, 1, 2, 2, 0, 0, 1, 1, 2, 2])
    bas = np.array([0, 1, 0, 1, 0, 1, 2, 3, 2, 3, 2, 3])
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
                local_forms(S, Y, nu, beta, tn_gp[e, gp], tt_gp[e, gp], H, Lm, Fv, G, gW)
                for h in range(nh):
                    for kk in range(12):
                        ze[:] = 0.0
                        f = fld[kk]
                        b = bas[kk]
                        ze[3 * f] = Nb[b]
                        ze[3 * f + 1] = Db[b]
                        ze[3 * f + 2] = D2b[b]
                        r = 12 * h + kk
                        _local_field(ze, ms[h], phi, D, PVm, odd, yb[r], db[r])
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


# --- the multi-harmonic shell, sparse: Fourier coefficients in varphi ----------------------
#
# The state is the cos family of the wave numbers ``ms`` (all multiples of ``g``): its
# local variables, and so H, L, F and the energy's gradient, are 2 pi / g periodic in
# varphi. Their discrete Fourier coefficients from ``nq`` points of one period give the
# varphi-averages of every product with two trigonometric factors (the trapezoidal rule on
# ``nq g`` points of the full circle, exactly), for test and trial functions of any wave
# numbers ``ps`` in either family.

#: Family of a perturbation: ``COS`` (``U_x, U_r ~ cos p varphi``, ``V ~ sin``: the state's
#: own) or ``SIN`` (``U_x, U_r ~ sin``, ``V ~ cos``; for p = 0 the torsion).
COS = 0
SIN = 1


@njit(cache=True)
def _trig_kind(fam, odd_i):
    """``(kind, sign)`` of a component's factor: kind 0 ``cos p varphi``, 1 ``sin p varphi``."""
    if fam == 0:
        return (1, -1.0) if odd_i else (0, 1.0)
    return (0, 1.0) if odd_i else (1, 1.0)


@njit(cache=True)
def _pair_weights(g, p, q, wt):
    """Coefficients of ``X f_a(p varphi) f_b(q varphi)``'s mean in X's coefficients.

    ``wt[ka, kb] = (t1, c1, t2, c2)``: the mean is ``c1 X_kind[t1] + c2 X_kind[t2]`` with
    kind ``cos`` where ``ka == kb``, ``sin`` else (index -1: no such coefficient).
    """
    for ka in range(2):
        for kb in range(2):
            dk = p - q
            sk = p + q
            a = dk if dk >= 0 else -dk
            t1 = a // g if a % g == 0 else -1
            t2 = sk // g if sk % g == 0 else -1
            if ka == 0 and kb == 0:
                c1, c2 = 0.5, 0.5
            elif ka == 1 and kb == 1:
                c1, c2 = 0.5, -0.5
            elif ka == 1:  # sin(p) cos(q): (sin(p+q) + sin(p-q)) / 2
                c1, c2 = (0.5 if dk >= 0 else -0.5), 0.5
            else:  # cos(p) sin(q): (sin(p+q) - sin(p-q)) / 2
                c1, c2 = (-0.5 if dk >= 0 else 0.5), 0.5
            if t1 < 0:
                c1 = 0.0
                t1 = 0
            if t2 < 0:
                c2 = 0.0
                t2 = 0
            wt[ka, kb, 0] = t1
            wt[ka, kb, 1] = c1
            wt[ka, kb, 2] = t2
            wt[ka, kb, 3] = c2


@njit(cache=True)
def _basis_product(X, vals, out):
    """``out += B^T X B`` for the 12 local dofs (field f = k // 2 of the node pair)."""
    Y1 = np.empty((12, NZ))
    for k in range(12):
        f = (k % 6) // 2
        for c in range(NZ):
            acc = 0.0
            for a in range(3):
                acc += vals[k, a] * X[3 * f + a, c]
            Y1[k, c] = acc
    for k in range(12):
        for j in range(12):
            f = (j % 6) // 2
            acc = 0.0
            for a in range(3):
                acc += Y1[k, 3 * f + a] * vals[j, a]
            out[k, j] += acc


@njit(cache=True)
def fourier_forms(
    s_nodes, nu, beta, tn_gp, tt_gp, A, ms, g, nq, ps, fam, lam_cp, residual, tangent, D, PVm, odd,
    A0,
):  # fmt: skip
    """The multi-harmonic shell in sparse form: energy, residual and tangent triplets.

    The state is the cos family of the wave numbers ``ms`` (``A[h]``: the field of
    ``ms[h]``, 6 dofs per node; ``ms[0] = 0`` the axisymmetric displacement from the
    undeformed cap), every ``ms`` a multiple of ``g``. Test and trial functions are those
    of the wave numbers ``ps`` in family ``fam`` (:data:`COS` or :data:`SIN`), numbered
    ``h * nd + j`` (``nd`` dofs per wave number). The varphi-average is the trapezoidal
    rule on ``nq g`` points of the circle (``nq`` per period of the state, even),
    evaluated from the discrete Fourier coefficients of one period, of which the state's
    reflection symmetry leaves half (``nq / 2 + 1`` evaluations of the energy's forms per
    Gauss point): the same numbers as :func:`fourier_system` with ``nphi = nq g`` (a
    test), at a cost linear in the number of wave-number pairs instead of in ``nphi``
    times it.

    Returns ``(E, R, G, rows, cols, vals)``: ``E`` the varphi-mean energy (the units of
    :func:`assemble_mode`'s energy: per unit ``int ... sin s ds``), ``R`` (with
    ``residual``) the internal force and ``G`` the follower load per unit ``c_p`` tested
    with the functions ``ps`` (residual ``R - lam c_p G``), and (with ``tangent``) the
    triplets of the tangent ``T_int - lam_cp T_g``.

    ``A0`` (the shape of ``A``, or no rows: a perfect cap) is a stress-free imperfection in
    the same wave numbers: the surface is that of ``A0 + A``, its strains are measured from
    those of ``A0`` (:func:`local_forms_from`), and the follower load acts on it.
    """
    ne = s_nodes.shape[0] - 1
    ng = GAUSS_X.shape[0]
    npp = ps.shape[0]
    nd = NODE_DOFS * (ne + 1)
    pmax = 0
    for h in range(npp):
        pmax = max(pmax, ps[h])
    nk = (2 * pmax) // g + 1
    R = np.zeros(npp * nd if residual else 0)
    Gl = np.zeros(npp * nd if residual else 0)
    nl = 12 * npp
    nt = ne * nl * nl if tangent else 0
    rows = np.empty(nt, dtype=np.int64)
    cols = np.empty(nt, dtype=np.int64)
    vals_out = np.zeros(nt)
    Dp, dn, dr, dc, dv = _mode_maps(ps, D)
    ky = np.empty(NY, dtype=np.int64)
    sy = np.empty(NY)
    kd = np.empty(3, dtype=np.int64)
    sd = np.empty(3)
    _factor_kinds(fam, odd, ky, sy, kd, sd)
    wt1 = np.empty((npp, npp, 2, 2), dtype=np.int64)
    wt2 = np.empty((npp, npp, 2, 2), dtype=np.int64)
    wc1 = np.empty((npp, npp, 2, 2))
    wc2 = np.empty((npp, npp, 2, 2))
    _all_pair_weights(g, ps, wt1, wc1, wt2, wc2)
    # cos coefficients of the even entries, sin of the odd (coefficient index last: the
    # accumulation over the quadrature runs along contiguous memory)
    HC = np.empty((NY, NY, nk))
    LC = np.empty((3, NY, nk))
    gc = np.empty((nk, NY))
    Fc = np.empty((nk, 3))
    vals = np.empty((12, 3))
    ke = np.empty((npp, npp, 12, 12))
    E = 0.0
    for e in range(ne):
        Le = s_nodes[e + 1] - s_nodes[e]
        ke[:] = 0.0
        for gp in range(ng):
            w = GAUSS_W[gp] * Le
            Nb, Db, D2b = hermite(GAUSS_X[gp], Le)
            for k in range(12):
                b = k // 6 * 2 + k % 2
                vals[k, 0], vals[k, 1], vals[k, 2] = Nb[b], Db[b], D2b[b]
            S, Ew = _state_coefficients(
                s_nodes, nu, beta, tn_gp[e, gp], tt_gp[e, gp], A, A0, ms, g, nq, D, odd, e,
                gp, residual, tangent, HC, LC, gc, Fc,
            )  # fmt: skip
            E += Ew * w
            if residual:
                _residual_of(gc, Fc, Dp, PVm, ky, sy, kd, sd, odd, ps, g, vals, S * w, w,
                             e, nd, R, Gl)  # fmt: skip
            if tangent:
                _tangent_of(HC, LC, ky, sy, kd, sd, wt1, wc1, wt2, wc2, dn, dr, dc, dv,
                            vals, S * w, lam_cp * w, ke)  # fmt: skip
        if tangent:
            _element_triplets(ke, e, nd, rows, cols, vals_out)
    return E, R, Gl, rows, cols, vals_out


@njit(cache=True)
def _mode_maps(ps, D):
    """``D_p`` of every wave number ``ps`` (npp, 15, 9) and its nonzeros as triplets
    ``(dn, dr, dc, dv)``: count, row, column, value per wave number."""
    npp = ps.shape[0]
    Dp = np.zeros((npp, NY, NZ))
    for h in range(npp):
        for p in range(3):
            pp = float(ps[h]) ** p
            for i in range(NY):
                for j in range(NZ):
                    Dp[h, i, j] += pp * D[p, i, j]
    dn = np.zeros(npp, dtype=np.int64)
    dr = np.zeros((npp, NY * NZ), dtype=np.int64)
    dc = np.zeros((npp, NY * NZ), dtype=np.int64)
    dv = np.zeros((npp, NY * NZ))
    for h in range(npp):
        for i in range(NY):
            for j in range(NZ):
                if Dp[h, i, j] != 0.0:
                    c = dn[h]
                    dr[h, c], dc[h, c], dv[h, c] = i, j, Dp[h, i, j]
                    dn[h] = c + 1
    return Dp, dn, dr, dc, dv


@njit(cache=True)
def _factor_kinds(fam, odd, ky, sy, kd, sd):
    """The factor kinds and signs (:func:`_trig_kind`) of the 15 local variables and of the
    3 displacement components of a perturbation of family ``fam``."""
    for i in range(NY):
        ky[i], sy[i] = _trig_kind(fam, odd[i])
    for i in range(3):
        kd[i], sd[i] = _trig_kind(fam, i == 2)


@njit(cache=True)
def _all_pair_weights(g, ps, wt1, wc1, wt2, wc2):
    """:func:`_pair_weights` of every pair of the wave numbers ``ps``, split into the
    coefficient indices ``wt1, wt2`` and their weights ``wc1, wc2``."""
    npp = ps.shape[0]
    wt = np.empty((2, 2, 4))
    for h in range(npp):
        for h2 in range(npp):
            _pair_weights(g, ps[h], ps[h2], wt)
            for ka in range(2):
                for kb in range(2):
                    wt1[h, h2, ka, kb] = int(wt[ka, kb, 0])
                    wc1[h, h2, ka, kb] = wt[ka, kb, 1]
                    wt2[h, h2, ka, kb] = int(wt[ka, kb, 2])
                    wc2[h, h2, ka, kb] = wt[ka, kb, 3]


@njit(cache=True)
def _state_coefficients(
    s_nodes, nu, beta, tn, tt, A, A0, ms, g, nq, D, odd, e, gp, residual, tangent, HC, LC,
    gc, Fc,
):  # fmt: skip
    """The state's forms at one Gauss point as Fourier coefficients in varphi.

    Half a period of the trapezoidal rule (``nq / 2 + 1`` points, the reflection
    symmetry): the cos coefficients of the even entries of ``H`` and ``L`` and the sin
    coefficients of the odd ones into ``HC``, ``LC`` (with ``tangent``), those of the
    energy's gradient and of the force into ``gc``, ``Fc`` (with ``residual``); all
    overwritten. Returns ``(sin s, the varphi-mean energy density times sin s)``.
    """
    ne = s_nodes.shape[0] - 1
    nh = ms.shape[0]
    nk = HC.shape[2]
    half = nq // 2
    Yr = np.empty(NY)
    Y = np.empty(NY)
    Y0 = np.empty(NY)
    z = np.empty(NZ)
    yw = np.empty((nh, NY))
    imperfect = A0.shape[0] > 0
    yw0 = np.zeros((nh, NY))
    eps0 = np.zeros(6)
    H = np.empty((NY, NY))
    Lm = np.empty((3, NY))
    Fv = np.empty(3)
    Gs = np.empty((6, NY))
    gW = np.empty(NY)
    trig = np.empty((2, nk))
    zero = np.zeros(4 * (ne + 1))
    s = _base_Y(s_nodes, zero, e, gp, Yr)
    S = np.sin(s)
    HC[:] = 0.0
    LC[:] = 0.0
    gc[:] = 0.0
    Fc[:] = 0.0
    # the state's local variables per wave number (their varphi factors below)
    for h in range(nh):
        _mode_z(s_nodes, A[h], e, gp, z)
        _mode_w(z, ms[h], D, yw[h])
        if imperfect:
            _mode_z(s_nodes, A0[h], e, gp, z)
            _mode_w(z, ms[h], D, yw0[h])
    E = 0.0
    for j in range(half + 1):
        phi = 2.0 * np.pi * j / (nq * g)
        wj = (1.0 if (j == 0 or j == half) else 2.0) / nq
        for i in range(NY):
            Y[i] = Yr[i]
            Y0[i] = Yr[i]
        for h in range(nh):
            c_, s_ = np.cos(ms[h] * phi), np.sin(ms[h] * phi)
            for i in range(NY):
                f_ = -s_ if odd[i] else c_
                Y[i] += (yw[h, i] + yw0[h, i]) * f_
                Y0[i] += yw0[h, i] * f_
        if imperfect:
            local_strains(S, Y0, eps0)
        W = local_forms_from(S, Y, eps0, nu, beta, tn, tt, H, Lm, Fv, Gs, gW)
        E += W * S * wj
        for t in range(nk):
            trig[0, t] = np.cos(t * g * phi) * wj
            trig[1, t] = np.sin(t * g * phi) * wj
        if residual:
            for t in range(nk):
                for i in range(NY):
                    gc[t, i] += gW[i] * trig[1 if odd[i] else 0, t]
                for i in range(3):
                    Fc[t, i] += Fv[i] * trig[1 if i == 2 else 0, t]
        if tangent:
            for i in range(NY):
                for jj in range(NY):
                    hv = H[i, jj]
                    tr = trig[1 if odd[i] != odd[jj] else 0]
                    for t in range(nk):
                        HC[i, jj, t] += hv * tr[t]
            for i in range(3):
                for jj in range(NY):
                    lv = Lm[i, jj]
                    tr = trig[1 if (i == 2) != odd[jj] else 0]
                    for t in range(nk):
                        LC[i, jj, t] += lv * tr[t]
    return S, E


@njit(cache=True)
def _residual_of(gc, Fc, Dp, PVm, ky, sy, kd, sd, odd, ps, g, vals, sw, w, e, nd, R, Gl):
    """The Gauss point's part of the residual: ``R`` (internal, weight ``sw = sin s w``)
    and ``Gl`` (the follower load, weight ``w``) tested with the functions ``ps``."""
    gb = np.empty(NY)
    fb = np.empty(3)
    wz = np.empty(NZ)
    fz = np.empty(NZ)
    for h in range(ps.shape[0]):
        p = ps[h]
        t = p // g
        ok = p % g == 0
        for i in range(NY):
            # <gW_i f_i(p varphi)>: the coefficient of the matching parity
            gb[i] = sy[i] * gc[t, i] if ok and ky[i] == (1 if odd[i] else 0) else 0.0
        for i in range(3):
            fb[i] = sd[i] * Fc[t, i] if ok and kd[i] == (1 if i == 2 else 0) else 0.0
        _atv(Dp[h], gb, wz)
        _atv(PVm, fb, fz)
        for kk in range(12):
            f = (kk % 6) // 2
            ra = 0.0
            rg = 0.0
            for a in range(3):
                ra += vals[kk, a] * wz[3 * f + a]
                rg += vals[kk, a] * fz[3 * f + a]
            ix = h * nd + NODE_DOFS * e + (0 if kk < 6 else NODE_DOFS) + kk % 6
            R[ix] += ra * sw
            Gl[ix] += rg * w


@njit(cache=True)
def _tangent_of(HC, LC, ky, sy, kd, sd, wt1, wc1, wt2, wc2, dn, dr, dc, dv, vals, sw, lw, ke):
    """The Gauss point's part of the element tangent ``ke`` (npp, npp, 12, 12) from the
    coefficients ``HC``, ``LC`` (weights ``sw = sin s w`` and ``lw = lam c_p w``)."""
    npp = ke.shape[0]
    Hb = np.empty((NY, NY))
    HD = np.empty((NY, NZ))
    XI = np.empty((NZ, NZ))
    Xz = np.empty((NZ, NZ))
    for h in range(npp):
        for h2 in range(h, npp):
            # the elastic and prestress part of the pair (symmetric: once)
            for i in range(NY):
                ka = ky[i]
                for jj in range(NY):
                    kb = ky[jj]
                    Hb[i, jj] = (
                        sy[i]
                        * sy[jj]
                        * (
                            wc1[h, h2, ka, kb] * HC[i, jj, wt1[h, h2, ka, kb]]
                            + wc2[h, h2, ka, kb] * HC[i, jj, wt2[h, h2, ka, kb]]
                        )
                    )
            HD[:] = 0.0
            for t2 in range(dn[h2]):
                j, b, v = dr[h2, t2], dc[h2, t2], dv[h2, t2]
                for i in range(NY):
                    HD[i, b] += Hb[i, j] * v
            XI[:] = 0.0
            for t1 in range(dn[h]):
                i, a, v = dr[h, t1], dc[h, t1], dv[h, t1] * sw
                for b in range(NZ):
                    XI[a, b] += v * HD[i, b]
            for side in range(2 if h2 > h else 1):
                ha, hb = (h, h2) if side == 0 else (h2, h)
                for a in range(NZ):
                    for b in range(NZ):
                        Xz[a, b] = XI[a, b] if side == 0 else XI[b, a]
                _load_part(LC, ky, kd, sd, sy, wt1, wc1, wt2, wc2, dn, dr, dc, dv, ha, hb, lw, Xz)
                _basis_product(Xz, vals, ke[ha, hb])


@njit(cache=True)
def _load_part(LC, ky, kd, sd, sy, wt1, wc1, wt2, wc2, dn, dr, dc, dv, ha, hb, lw, Xz):
    """``Xz -= lw P_v^T L D_hb`` of the ordered pair ``(ha, hb)``: the follower load's part,
    not symmetric."""
    Lb = np.empty((3, NY))
    LD = np.zeros((3, NZ))
    for i in range(3):
        ka = kd[i]
        for jj in range(NY):
            kb = ky[jj]
            Lb[i, jj] = (
                sd[i]
                * sy[jj]
                * (
                    wc1[ha, hb, ka, kb] * LC[i, jj, wt1[ha, hb, ka, kb]]
                    + wc2[ha, hb, ka, kb] * LC[i, jj, wt2[ha, hb, ka, kb]]
                )
            )
    for t2 in range(dn[hb]):
        j, b, v = dr[hb, t2], dc[hb, t2], dv[hb, t2]
        for i in range(3):
            LD[i, b] += Lb[i, j] * v
    for b in range(NZ):  # PV: (U_x, U_r, -V) = z[0], z[3], -z[6]
        Xz[0, b] -= lw * LD[0, b]
        Xz[3, b] -= lw * LD[1, b]
        Xz[6, b] += lw * LD[2, b]


@njit(cache=True)
def _element_triplets(ke, e, nd, rows, cols, vals_out):
    """Element ``e``'s tangent ``ke`` as triplets, in the order of
    :class:`~skfsi.shell.fourier_algebra.Assembly`."""
    npp = ke.shape[0]
    nl = 12 * npp
    base = e * nl * nl
    c = 0
    for h in range(npp):
        for k in range(12):
            r = h * nd + NODE_DOFS * e + (0 if k < 6 else NODE_DOFS) + k % 6
            for h2 in range(npp):
                for k2 in range(12):
                    cc = h2 * nd + NODE_DOFS * e + (0 if k2 < 6 else NODE_DOFS) + k2 % 6
                    rows[base + c] = r
                    cols[base + c] = cc
                    vals_out[base + c] = ke[h, h2, k, k2]
                    c += 1

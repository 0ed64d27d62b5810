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

import math

import numpy as np

from .._numba import njit
from .element import GAUSS_X, hermite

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
def _atv(A, v, out):
    """``out = A^T v``."""
    for i in range(A.shape[1]):
        acc = 0.0
        for k in range(A.shape[0]):
            acc += A[k, i] * v[k]
        out[i] = acc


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
    nn = math.sqrt(N[0] * N[0] + N[1] * N[1] + N[2] * N[2])
    n = np.empty(3)
    for i in range(3):
        n[i] = N[i] / nn
    P = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            P[i, j] = (1.0 if i == j else 0.0) - n[i] * n[j]
    # dN = A dY: dN = X2 x dX1 + dX2 x X1 (columns NA.. of A are zero: not stored)
    # ([a]_x)_ij = a_(i+1) delta_(j, i+2) - a_(i+2) delta_(j, i+1), indices mod 3. Element
    # loops, not helper calls or slice assignments: each helper is a kernel of its own to
    # compile (and to link into every caller), each slice assignment a shape-mismatch
    # message (seconds of the first run; tests/test_kernel_compile.py)
    A = np.zeros((3, NA))
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        A[i, i2] = X2[i1]
        A[i, i1] = -X2[i2]
        A[i, 3 + i2] = -X1[i1]
        A[i, 3 + i1] = X1[i2]
    PA = np.empty((3, NA))
    for i in range(3):
        for j in range(NA):
            PA[i, j] = P[i, 0] * A[0, j] + P[i, 1] * A[1, j] + P[i, 2] * A[2, j]
    AtPA = np.empty((NA, NA))
    An = np.empty(NA)
    for i in range(NA):
        An[i] = A[0, i] * n[0] + A[1, i] * n[1] + A[2, i] * n[2]
        for j in range(NA):
            AtPA[i, j] = A[0, i] * PA[0, j] + A[1, i] * PA[1, j] + A[2, i] * PA[2, j]
    Am = np.empty(NA)
    # strains and their gradients, order (e11, e22, e12, k11, k22, k12)
    eps = np.empty(6)
    G[:, :] = 0.0
    eps[0] = X1[0] * X1[0] + X1[1] * X1[1] + X1[2] * X1[2] - 1.0
    eps[1] = (X2[0] * X2[0] + X2[1] * X2[1] + X2[2] * X2[2]) / S2 - 1.0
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
    tr_e, tr_k = e11 + e22, k11 + k22
    W = (1.0 - nu) * (e11 * e11 + e22 * e22 + 2.0 * e12 * e12) + nu * (tr_e * tr_e)
    W += beta * ((1.0 - nu) * (k11 * k11 + k22 * k22 + 2.0 * k12 * k12) + nu * (tr_k * tr_k))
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
        for i in range(NA):
            Am[i] = A[0, i] * ms[c, 0] + A[1, i] * ms[c, 1] + A[2, i] * ms[c, 2]
        for i in range(NA):
            for j in range(NA):
                H[i, j] -= w * ((An[i] * Am[j] + Am[i] * An[j]) / nn + nX * AtPA[i, j] / (nn * nn))
        for i in range(3):
            for j in range(NA):
                H[o + i, j] += w * PA[i, j] / nn
                H[j, o + i] += w * PA[i, j] / nn
        for i in range(3):  # w [ms_c]_x into the (X_1, X_2) block and its transpose
            i1, i2 = (i + 1) % 3, (i + 2) % 3
            H[i, 3 + i2] += w * ms[c, i1]
            H[3 + i2, i] += w * ms[c, i1]
            H[i, 3 + i1] -= w * ms[c, i2]
            H[3 + i1, i] -= w * ms[c, i2]
    # follower load: t_n N + t_t (|N| / |X1|) X1, and its derivative
    J = math.sqrt(X1[0] * X1[0] + X1[1] * X1[1] + X1[2] * X1[2])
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
def _unit_field(Nb, Db, D2b, kk, m, phi, D, PVm, odd, ze, y, d):
    """:func:`_local_field` of the basis function of local dof ``kk`` (of an element's 12)
    at a Gauss point with the Hermite values ``Nb, Db, D2b``; ``ze`` (9) a work array."""
    f = (kk % 6) // 2  # the field: U_x, U_r, V
    b = kk // 6 * 2 + kk % 2  # its Hermite function
    ze[:] = 0.0
    ze[3 * f] = Nb[b]
    ze[3 * f + 1] = Db[b]
    ze[3 * f + 2] = D2b[b]
    _local_field(ze, m, phi, D, PVm, odd, y, d)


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
    # base_variables, written out: a call would be one more kernel to compile
    sn, cs = math.sin(s), math.cos(s)
    Y[:] = 0.0
    Y[0] = -sn + dux
    Y[1] = cs + dur
    Y[5] = sn + ur
    Y[6] = -cs + d2ux
    Y[7] = -sn + d2ur
    Y[11] = cs + dur
    Y[13] = -(sn + ur)
    return s

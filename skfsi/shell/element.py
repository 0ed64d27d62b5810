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


#: The Hermite basis on the unit element at the Gauss points, (n_gauss, 4) each.
_N1, _D1, _D21 = hermite_values(GAUSS_X, 1.0)
#: Per local dof k of an element (node a's ``u_x, u_x', u_r, u_r'``, then node b's): its
#: field (0: u_x, 1: u_r) and its Hermite basis function.
_FLD = np.array([0, 0, 1, 1, 0, 0, 1, 1])
_BAS = np.array([0, 1, 0, 1, 2, 3, 2, 3])


class _Mesh:
    """What :func:`assemble` needs of a meridian's nodes alone, at its P = 4 n_el Gauss
    points: the basis of each element's 8 dofs, weights, the undeformed shape, and
    ``B (P, NV, 8)`` = d v / d (local dofs)."""

    def __init__(self, s_nodes: np.ndarray) -> None:
        ne = s_nodes.shape[0] - 1
        ng = GAUSS_X.shape[0]
        self.ne, self.ng, self.ndof = ne, ng, 4 * (ne + 1)
        L = (s_nodes[1:] - s_nodes[:-1])[:, None]
        s = (s_nodes[:-1, None] + GAUSS_X * L).ravel()
        self.w = (GAUSS_W * L).ravel()
        # value ~ (1, L), slope ~ (1/L, 1), curvature ~ (1/L^2, 1/L)
        sc = np.concatenate([np.ones_like(L), L, np.ones_like(L), L], axis=1)[:, None, _BAS]
        Lb = L[:, :, None]
        self.N = (_N1[:, _BAS] * sc).reshape(-1, 8)  # (P, 8)
        self.D = (_D1[:, _BAS] * sc / Lb).reshape(-1, 8)
        D2 = (_D21[:, _BAS] * sc / (Lb * Lb)).reshape(-1, 8)
        x, r = (_FLD == 0).astype(float), (_FLD == 1).astype(float)
        self.tx, self.tr = self.N * x, self.N * r  # the test functions of u_x, u_r
        self.dtx, self.dtr = self.D * x, self.D * r
        # u_x dofs feed (psi', psi''), u_r dofs (phi, phi', phi'')
        self.B = np.stack([self.tr, self.dtx, self.dtr, D2 * x, D2 * r], axis=1)
        self.gather = np.repeat(4 * np.arange(ne)[:, None] + np.arange(8), ng, axis=0)
        self.sn, cs = np.sin(s), np.cos(s)
        self.S2 = self.sn * self.sn
        self.ws = self.sn * self.w
        self.psi0 = cs - 1.0
        self.v0 = np.stack([self.sn, -self.sn, cs, -cs, -self.sn], axis=1)
        k = np.arange(8)
        rows = BW + k[:, None] - k[None, :]
        cols = 4 * np.arange(ne)[:, None, None] + k[None, None, :]
        self.band = (rows[None] * self.ndof + cols).ravel()

    def banded(self, ke: np.ndarray) -> np.ndarray:
        """Element matrices ``ke (ne, 8, 8)`` into the band: ``ab[BW + k - j, 4 e + j]``.
        A band entry gets at most two terms (the node two elements share), so the sum
        does not depend on their order."""
        n = (2 * BW + 1) * self.ndof
        return np.bincount(self.band, ke.ravel(), n).reshape(2 * BW + 1, self.ndof)

    def nodal(self, fe: np.ndarray) -> np.ndarray:
        """Element vectors ``fe (ne, 8)`` into the global vector."""
        out = np.zeros(self.ndof)
        out[: self.ndof - 4] += fe[:, :4].ravel()
        out[4:] += fe[:, 4:].ravel()
        return out


#: The last meridians' :class:`_Mesh`, by their nodes (a path keeps its mesh).
_MESHES: dict[bytes, _Mesh] = {}


def _mesh(s_nodes: np.ndarray) -> _Mesh:
    key = s_nodes.tobytes()
    m = _MESHES.get(key)
    if m is None:
        if len(_MESHES) >= 16:
            _MESHES.pop(next(iter(_MESHES)))
        m = _MESHES[key] = _Mesh(s_nodes)
    return m


def strains(S2, v, hessian=True):
    """Strains ``(e1, e2, k1, k2)`` at P points, their gradients ``G (P, 4, NV)`` in
    ``v = (phi, psi', phi', psi'', phi'')`` (``v[:, i]``, ``S2 = sin(s)^2``) and (with
    ``hessian``, else None) the nonzero entries of their Hessians,
    ``{(a, i, j): (P,) or float}`` for ``i <= j``."""
    f, p, q, P, Q = v.T
    z = np.zeros_like(f)
    e1 = p * p + q * q - 1.0
    e2 = f * f / S2 - 1.0
    # K = 1 / J with J = sqrt(p^2 + q^2); it depends on (p, q) only.
    K = 1.0 / np.sqrt(p * p + q * q)
    K3 = K * K * K
    K5 = K3 * K * K
    Kp, Kq = -p * K3, -q * K3
    Kpp, Kqq, Kpq = -K3 + 3.0 * p * p * K5, -K3 + 3.0 * q * q * K5, 3.0 * p * q * K5
    # k1 = N K - 1 with N = p Q - q P: product rule, N bilinear in (p, q) x (P, Q).
    N = p * Q - q * P
    k1 = N * K - 1.0
    # k2 = -M K / S2 - 1 with M = f p.
    M = f * p
    k2 = -M * K / S2 - 1.0
    G = np.stack(
        [z, 2.0 * p, 2.0 * q, z, z]
        + [2.0 * f / S2, z, z, z, z]
        + [z, Q * K + N * Kp, -P * K + N * Kq, -q * K, p * K]
        + [-p * K / S2, -(f * K + M * Kp) / S2, -(M * Kq) / S2, z, z],
        axis=1,
    ).reshape(-1, 4, NV)
    if not hessian:
        return (e1, e2, k1, k2), G, None
    Hs = {
        (0, 1, 1): 2.0,
        (0, 2, 2): 2.0,
        (1, 0, 0): 2.0 / S2,
        (2, 1, 1): 2.0 * Q * Kp + N * Kpp,
        (2, 2, 2): -2.0 * P * Kq + N * Kqq,
        (2, 1, 2): Q * Kq - P * Kp + N * Kpq,
        (2, 1, 3): -q * Kp,
        (2, 1, 4): K + p * Kp,
        (2, 2, 3): -K - q * Kq,
        (2, 2, 4): p * Kq,
        (3, 0, 1): -(K + p * Kp) / S2,
        (3, 0, 2): -(p * Kq) / S2,
        (3, 1, 1): -(2.0 * f * Kp + M * Kpp) / S2,
        (3, 1, 2): -(f * Kq + M * Kpq) / S2,
        (3, 2, 2): -(M * Kqq) / S2,
    }
    return (e1, e2, k1, k2), G, Hs


def energy_density(S2, v, nu, beta, hessian=True):
    """Energy density ``W = g(e) + beta g(k)`` (P,), its gradient ``(P, NV)`` and (with
    ``hessian``, else None) Hessian ``(P, NV, NV)`` in ``v`` (:func:`strains`);
    ``beta = (h/R)^2 / 3``."""
    (e1, e2, k1, k2), G, Hs = strains(S2, v, hessian)
    W = (1.0 - nu) * (e1 * e1 + e2 * e2) + nu * (e1 + e2) ** 2
    W += beta * ((1.0 - nu) * (k1 * k1 + k2 * k2) + nu * (k1 + k2) ** 2)
    # dW/d(e1, e2, k1, k2) and the constant second derivatives of the quadratic form
    d = [2.0 * (e1 + nu * e2), 2.0 * (e2 + nu * e1)]
    d += [2.0 * beta * (k1 + nu * k2), 2.0 * beta * (k2 + nu * k1)]
    g = (np.stack(d, axis=1)[:, None, :] @ G)[:, 0, :]
    if not hessian:
        return W, g, None
    # sum_ab C_ab G_a G_b^T with C = 2 [[1, nu], [nu, 1]] (membrane), times beta (bending)
    Cm = np.array([[1.0, nu], [nu, 1.0]]) * 2.0
    C = np.zeros((4, 4))
    C[:2, :2] = Cm
    C[2:, 2:] = beta * Cm
    H = np.swapaxes(G, 1, 2) @ (C @ G)
    # plus sum_a d_a Hs_a, entry by entry
    Hd = [[0.0] * NV for _ in range(NV)]
    for (a, i, j), hs in Hs.items():
        Hd[i][j] = Hd[i][j] + d[a] * hs
    Hd = [[Hd[min(i, j)][max(i, j)] for j in range(NV)] for i in range(NV)]
    zero = np.zeros_like(W)
    H += np.stack([x if np.ndim(x) else zero + x for r in Hd for x in r], 1).reshape(H.shape)
    return W, g, H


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

    Notes
    -----
    numpy over all elements and Gauss points at once, not a numba kernel: the meridian has
    a few dozen elements and a path a few hundred calls, so compiling a kernel (7 s of the
    first run, ``validation/bench_compile.py``) cost more than it ever saved.
    """
    m = _mesh(np.ascontiguousarray(s_nodes, dtype=float))
    ne, ng = m.ne, m.ng
    ul = np.asarray(u, dtype=float)[m.gather]  # (P, 8): each point's element dofs
    v = m.v0 + (m.B @ ul[:, :, None])[:, :, 0]  # (phi, psi', phi', psi'', phi'')
    phi, dpsi, dphi = v[:, 0], v[:, 1], v[:, 2]
    W, gW, HW = energy_density(m.S2, v, nu, beta, want_tangent)
    ws, w = m.ws, m.w
    energy = float(W @ ws)
    Be = m.B.reshape(ne, ng * NV, 8)  # each element's B, its Gauss points one above the other
    f_int = m.nodal(((gW * ws[:, None]).reshape(ne, 1, ng * NV) @ Be)[:, 0, :])
    if load_kind == TRACTION:
        tn, tt = np.ravel(tn_gp).astype(float), np.ravel(tt_gp).astype(float)
    else:
        tn, tt = -1.0, 0.0  # FOLLOWER: unit pressure on the concave side
    tx, tr, dtx, dtr = m.tx, m.tr, m.dtx, m.dtr
    if load_kind != VOLUME:
        # int phi [tn (-phi' dpsi + psi' dphi) + tt (psi' dpsi + phi' dphi)] ds:
        # J n = (-phi', psi') and J t = (psi', phi') with J ds the deformed length
        ax = phi * (-tn * dphi + tt * dpsi) * w
        ar = phi * (tn * dpsi + tt * dphi) * w
        ge = ax[:, None] * tx + ar[:, None] * tr
    else:
        # gradient of V = 1/3 int phi (psi phi' - psi' phi) ds
        psi = m.psi0 + np.sum(tx * ul, axis=1)
        c = [phi * dphi, psi * dphi - 2.0 * dpsi * phi, -phi * phi, phi * psi]
        ge = (w / 3.0)[:, None] * (
            c[0][:, None] * tx + c[1][:, None] * tr + c[2][:, None] * dtx + c[3][:, None] * dtr
        )
    gl = m.nodal(ge.reshape(ne, ng, 8).sum(1))
    if not want_tangent:
        return energy, f_int, gl, np.zeros((0, 0)), np.zeros((0, 0))
    # B^T H B ws, summed over each element's Gauss points
    HB = ((HW * ws[:, None, None]) @ m.B).reshape(ne, ng * NV, 8)
    ke = np.swapaxes(Be, 1, 2) @ HB
    # d g / du per (test k, trial j)
    if load_kind != VOLUME:
        tn_, tt_ = np.reshape(tn, (-1, 1)), np.reshape(tt, (-1, 1))
        phi_, dpsi_, dphi_ = phi[:, None], dpsi[:, None], dphi[:, None]
        d_gx = -tn_ * (tr * dphi_ + phi_ * dtr) + tt_ * (tr * dpsi_ + phi_ * dtx)
        d_gr = tn_ * (tr * dpsi_ + phi_ * dtx) + tt_ * (tr * dphi_ + phi_ * dtr)
        wx, wr = (tx * w[:, None]).reshape(ne, ng, 8), (tr * w[:, None]).reshape(ne, ng, 8)
        kg = np.swapaxes(wx, 1, 2) @ d_gx.reshape(ne, ng, 8)
        kg += np.swapaxes(wr, 1, 2) @ d_gr.reshape(ne, ng, 8)
    else:
        psi = m.psi0 + np.sum(tx * ul, axis=1)
        kg = _volume_tangent(m, phi, psi, dpsi, dphi).reshape(ne, ng, 8, 8).sum(1)
    return energy, f_int, gl, m.banded(ke), m.banded(kg)


def _volume_tangent(m: _Mesh, phi, psi, dpsi, dphi):
    """d g / du (P, 8, 8) of the enclosed-volume load."""
    xk, rk, dxk, drk = (a[:, :, None] for a in (m.tx, m.tr, m.dtx, m.dtr))
    xj, rj, dxj, drj = (a[:, None, :] for a in (m.tx, m.tr, m.dtx, m.dtr))
    phi, psi, dpsi, dphi, w = (a[:, None, None] for a in (phi, psi, dpsi, dphi, m.w))
    return (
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

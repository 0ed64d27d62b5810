"""Numba kernels of the multi-harmonic shell in sparse form: :func:`fourier_forms`.

The nonlinear shell truncated to wave numbers ``ms`` of the cos family, its energy,
residual and exact tangent tested with the functions of the wave numbers ``ps`` of either
family, from the discrete Fourier coefficients in varphi of the local forms of
:mod:`.harmonic_local` over half a period of the state. :class:`~skfsi.shell.fourier_shell.
FourierShell` is its continuation problem.
"""

from __future__ import annotations

import numpy as np

from .._numba import njit
from .element import GAUSS_W, GAUSS_X, hermite
from .harmonic_local import (
    NODE_DOFS,
    NY,
    NZ,
    _atv,
    _base_Y,
    _mode_w,
    _mode_z,
    local_forms_from,
    local_strains,
)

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


def _trig_kind(fam: int, odd_i: bool) -> tuple[int, float]:
    """``(kind, sign)`` of a component's factor: kind 0 ``cos p varphi``, 1 ``sin p varphi``."""
    if fam == 0:
        return (1, -1.0) if odd_i else (0, 1.0)
    return (0, 1.0) if odd_i else (1, 1.0)


def _pair_weights(g: int, p: int, q: int) -> list:
    """Coefficients of ``X f_a(p varphi) f_b(q varphi)``'s mean in X's coefficients.

    ``wt[ka][kb] = (t1, c1, t2, c2)``: the mean is ``c1 X_kind[t1] + c2 X_kind[t2]`` with
    kind ``cos`` where ``ka == kb``, ``sin`` else (index 0 with weight 0: no such
    coefficient).
    """
    dk, sk = p - q, p + q
    a = abs(dk)
    wt = [[None, None], [None, None]]
    for ka in range(2):
        for kb in range(2):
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
                c1, t1 = 0.0, 0
            if t2 < 0:
                c2, t2 = 0.0, 0
            wt[ka][kb] = (t1, c1, t2, c2)
    return wt


@njit(cache=True)
def _basis_product(X, vals, out, Y1):
    """``out += B^T X B`` for the 12 local dofs (field f = k // 2 of the node pair);
    ``Y1`` (12, NZ) is scratch (the caller's: an allocation per call cost more than the
    product at K = 8)."""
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


#: The tables of :func:`fourier_forms` per wave numbers, family and maps: the same few on
#: every call along a branch (their set-up in Python was 1 ms a call at K = 8, a fifth of a
#: residual's kernel).
_TABLES: dict = {}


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

    The tables of the wave numbers ``ps`` (their maps ``D_p``, factor kinds and pair
    weights: a few hundred numbers) are set up here in numpy, not in the kernel: as
    kernels they were 2.5 s of the first run's compile.
    """
    ps = np.asarray(ps, dtype=np.int64)
    key = (ps.tobytes(), int(g), int(fam), D.tobytes(), np.asarray(odd).tobytes())
    tables = _TABLES.get(key)
    if tables is None:
        tables = (
            *_mode_maps(ps, D), *_factor_kinds(int(fam), odd), *_all_pair_weights(int(g), ps)
        )
        if len(_TABLES) > 64:  # a handful of (ps, family) per problem: a bound, not a policy
            _TABLES.clear()
        _TABLES[key] = tables
    Dp, dn, dr, dc, dv, ky, sy, kd, sd, wt1, wc1, wt2, wc2 = tables
    return _fourier_forms(
        s_nodes, nu, beta, tn_gp, tt_gp, A, ms, g, nq, ps, lam_cp, residual, tangent, D, PVm,
        odd, A0, Dp, dn, dr, dc, dv, ky, sy, kd, sd, wt1, wc1, wt2, wc2,
    )  # fmt: skip


@njit(cache=True)
def _fourier_forms(
    s_nodes, nu, beta, tn_gp, tt_gp, A, ms, g, nq, ps, lam_cp, residual, tangent, D, PVm, odd,
    A0, Dp, dn, dr, dc, dv, ky, sy, kd, sd, wt1, wc1, wt2, wc2,
):  # fmt: skip
    """:func:`fourier_forms` with the tables of ``ps`` set up."""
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
    # cos coefficients of the even entries, sin of the odd (coefficient index last: the
    # accumulation over the quadrature runs along contiguous memory)
    HC = np.empty((NY, NY, nk))
    LC = np.empty((3, NY, nk))
    gc = np.empty((nk, NY))
    Fc = np.empty((nk, 3))
    vals = np.empty((12, 3))
    ke = np.empty((npp, npp, 12, 12))
    # the state at a Gauss point (written out here, not a helper kernel: a kernel between
    # this one and local_forms_from would compile and link that code once more)
    nh = ms.shape[0]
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
    Hb = np.empty((NY, NY))
    HD = np.empty((NY, NZ))
    XI = np.empty((NZ, NZ))
    Xz = np.empty((NZ, NZ))
    Lb = np.empty((3, NY))
    LD = np.empty((3, NZ))
    Y1 = np.empty((12, NZ))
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
            # The state's forms at the Gauss point as Fourier coefficients in varphi, from
            # half a period of the trapezoidal rule (nq / 2 + 1 points, the reflection
            # symmetry): the cos coefficients of the even entries of H and L and the sin
            # coefficients of the odd ones into HC, LC (with tangent), those of the
            # energy's gradient and of the force into gc, Fc (with residual).
            tn, tt = tn_gp[e, gp], tt_gp[e, gp]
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
            Ew = 0.0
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
                Ew += W * S * wj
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
                    # H is symmetric: its upper triangle here, mirrored below
                    for i in range(NY):
                        for jj in range(i, NY):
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
            E += Ew * w
            if tangent:
                for i in range(NY):
                    for jj in range(i + 1, NY):
                        for t in range(nk):
                            HC[jj, i, t] = HC[i, jj, t]
            if residual:
                _residual_of(gc, Fc, Dp, PVm, ky, sy, kd, sd, odd, ps, g, vals, S * w, w,
                             e, nd, R, Gl)  # fmt: skip
            if not tangent:
                continue
            sw, lw = S * w, lam_cp * w
            # the Gauss point's part of the element tangent ke (npp, npp, 12, 12) from the
            # coefficients HC, LC (weights sin s w and lam c_p w)
            for h in range(npp):
                for h2 in range(h, npp):
                    # the elastic and prestress part of the pair (symmetric: once)
                    for i in range(NY):
                        ka = ky[i]
                        for jj in range(NY):
                            kb = ky[jj]
                            w_ = _pair_weight(HC, i, jj, wt1, wc1, wt2, wc2, h, h2, ka, kb)
                            Hb[i, jj] = sy[i] * sy[jj] * w_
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
                        _load_part(
                            LC, ky, kd, sd, sy, wt1, wc1, wt2, wc2, dn, dr, dc, dv, ha, hb, lw,
                            Xz, Lb, LD,
                        )  # fmt: skip
                        _basis_product(Xz, vals, ke[ha, hb], Y1)
        if tangent:
            _element_triplets(ke, e, nd, rows, cols, vals_out)
    return E, R, Gl, rows, cols, vals_out


def _mode_maps(ps: np.ndarray, D: np.ndarray) -> tuple:
    """``D_p`` of every wave number ``ps`` (npp, 15, 9) and its nonzeros as triplets
    ``(dn, dr, dc, dv)``: count, row, column, value per wave number."""
    npp = ps.shape[0]
    Dp = np.zeros((npp, NY, NZ))
    for h in range(npp):
        for p in range(3):
            Dp[h] += float(ps[h]) ** p * D[p]
    dn = np.zeros(npp, dtype=np.int64)
    dr = np.zeros((npp, NY * NZ), dtype=np.int64)
    dc = np.zeros((npp, NY * NZ), dtype=np.int64)
    dv = np.zeros((npp, NY * NZ))
    for h in range(npp):
        i, j = np.nonzero(Dp[h])  # row-major, as the loops of the kernel
        dn[h] = i.size
        dr[h, : i.size], dc[h, : i.size], dv[h, : i.size] = i, j, Dp[h, i, j]
    return Dp, dn, dr, dc, dv


def _factor_kinds(fam: int, odd: np.ndarray) -> tuple:
    """The factor kinds and signs (:func:`_trig_kind`) of the 15 local variables and of the
    3 displacement components of a perturbation of family ``fam``: ``(ky, sy, kd, sd)``."""
    y = [_trig_kind(fam, bool(odd[i])) for i in range(NY)]
    d = [_trig_kind(fam, i == 2) for i in range(3)]
    return (
        np.array([k for k, _ in y], dtype=np.int64),
        np.array([c for _, c in y]),
        np.array([k for k, _ in d], dtype=np.int64),
        np.array([c for _, c in d]),
    )


def _all_pair_weights(g: int, ps: np.ndarray) -> tuple:
    """:func:`_pair_weights` of every pair of the wave numbers ``ps``, split into the
    coefficient indices and their weights ``(wt1, wc1, wt2, wc2)`` (npp, npp, 2, 2)."""
    npp = ps.shape[0]
    wt1 = np.empty((npp, npp, 2, 2), dtype=np.int64)
    wt2 = np.empty((npp, npp, 2, 2), dtype=np.int64)
    wc1 = np.empty((npp, npp, 2, 2))
    wc2 = np.empty((npp, npp, 2, 2))
    for h in range(npp):
        for h2 in range(npp):
            wt = _pair_weights(int(g), int(ps[h]), int(ps[h2]))
            for ka in range(2):
                for kb in range(2):
                    t1, c1, t2, c2 = wt[ka][kb]
                    wt1[h, h2, ka, kb], wc1[h, h2, ka, kb] = t1, c1
                    wt2[h, h2, ka, kb], wc2[h, h2, ka, kb] = t2, c2
    return wt1, wc1, wt2, wc2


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
def _pair_weight(C, i, j, wt1, wc1, wt2, wc2, h, h2, ka, kb):
    """The varphi-mean of ``C_ij`` times the factors of kinds ``ka``, ``kb`` of the wave
    numbers ``ps[h]``, ``ps[h2]``, from ``C``'s Fourier coefficients (last index) and the
    pair weights of :func:`_all_pair_weights`."""
    return (
        wc1[h, h2, ka, kb] * C[i, j, wt1[h, h2, ka, kb]]
        + wc2[h, h2, ka, kb] * C[i, j, wt2[h, h2, ka, kb]]
    )


@njit(cache=True)
def _load_part(LC, ky, kd, sd, sy, wt1, wc1, wt2, wc2, dn, dr, dc, dv, ha, hb, lw, Xz, Lb, LD):
    """``Xz -= lw P_v^T L D_hb`` of the ordered pair ``(ha, hb)``: the follower load's part,
    not symmetric. ``Lb`` (3, NY) and ``LD`` (3, NZ) are scratch."""
    LD[:] = 0.0
    for i in range(3):
        ka = kd[i]
        for jj in range(NY):
            kb = ky[jj]
            Lb[i, jj] = sd[i] * sy[jj] * _pair_weight(LC, i, jj, wt1, wc1, wt2, wc2, ha, hb, ka, kb)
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

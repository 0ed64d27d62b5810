"""Koiter's initial post-buckling analysis of a harmonic bifurcation, and the bifurcated
branch for small amplitudes without asymptotics (its check).

:func:`koiter` gives ``b`` (``lam / lam_c = 1 + b xi^2`` on the branch), the imperfection
factor ``alpha`` and the 2/3-power knock-down; :func:`fourier_branch` solves the branch in
the wave numbers ``0, n, 2n, ...`` by Newton at prescribed amplitudes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..checks import ConvergenceError
from ..numerics.continuation import newton
from ..result import Result, quantity
from .element import hermite
from .harmonic_element import (
    BWH,
    D_ROWS,
    NODE_DOFS,
    ODD_MASK,
    PV,
    fourier_system,
    imperfection_form,
    koiter_rhs,
    koiter_terms,
)
from .harmonic_modes import (
    ModeLU,
    PathPoint,
    _band_matvec,
    _traction_arrays,
    forms,
    mode_constraints,
    mode_matrices,
)

__all__ = ["Koiter", "fourier_branch", "koiter"]


def _to_physical(x: np.ndarray, rot) -> np.ndarray:
    """``T x``: dofs of a rotated basis (:func:`mode_constraints`) back to the physical ones."""
    x = np.array(x, dtype=float)
    for i, j, angle in rot:
        c, s = math.cos(angle), math.sin(angle)
        x[i], x[j] = c * x[i] - s * x[j], s * x[i] + c * x[j]
    return x


def _to_rotated(F: np.ndarray, rot) -> np.ndarray:
    """``T^T F``: a load vector in the rotated basis."""
    F = np.array(F, dtype=float)
    for i, j, angle in rot:
        c, s = math.cos(angle), math.sin(angle)
        F[i], F[j] = c * F[i] + s * F[j], -s * F[i] + c * F[j]
    return F


def _band_transpose(band: np.ndarray) -> np.ndarray:
    n = band.shape[1]
    out = np.zeros_like(band)
    for d in range(-BWH, BWH + 1):  # out[BWH + d, j] = A^T[j + d, j] = A[j, j + d]
        lo, hi = max(0, -d), min(n, n - d)
        out[BWH + d, lo:hi] = band[BWH - d, lo + d : hi + d]
    return out


def _null_vector(K: np.ndarray, M: np.ndarray, iterations: int = 8) -> np.ndarray:
    """The eigenvector of ``K x = mu M x`` nearest mu = 0 (inverse iteration on the LU)."""
    lu = ModeLU(K)
    x = np.random.default_rng(0).standard_normal(K.shape[1])
    for _ in range(iterations):
        x = lu.solve(_band_matvec(M, x))
        x /= np.max(np.abs(x))
    return x


def _max_normal_deflection(model, u: np.ndarray, x: np.ndarray, per_element: int = 16) -> float:
    """Largest |normal deflection| of the mode ``x`` (6 dofs per node) about the state ``u``.

    Sampled inside the elements (the nodes alone would make the normalisation, and so b,
    depend on where they fall).
    """

    out = 0.0
    for e in range(model.elements):
        L = model.s[e + 1] - model.s[e]
        ue = u[4 * e : 4 * e + 8]
        xe = x[6 * e : 6 * e + 12]
        for t in np.linspace(0.0, 1.0, per_element + 1):
            N, D, _ = hermite(t, L)
            s = model.s[e] + t * L
            dpsi = -math.sin(s) + D @ ue[[0, 1, 4, 5]]
            dphi = math.cos(s) + D @ ue[[2, 3, 6, 7]]
            wn = (-dphi * (N @ xe[[0, 1, 6, 7]]) + dpsi * (N @ xe[[2, 3, 8, 9]])) / math.hypot(
                dphi, dpsi
            )
            out = max(out, abs(wn))
    return out


@dataclass(frozen=True)
class Koiter(Result):
    """Koiter's initial post-buckling analysis of a harmonic bifurcation.

    Attributes
    ----------
    n : int
        The wave number.
    lam_c : float
        The bifurcation load.
    b : float
        The post-buckling coefficient: on the bifurcated branch ``lam / lam_c = 1 + b
        xi^2``, ``xi`` the amplitude of the mode's normal deflection over the thickness
        (the mode normalised to a largest normal deflection h). The quadratic term
        vanishes for ``n >= 1`` (the mode and its half-wave shift are equivalent).
        ``b < 0``: unstable, imperfection-sensitive; ``b > 0``: the shell carries more load
        as the mode grows.
    alpha : float
        Imperfection factor: ``(1 - lam/lam_c) xi + b xi^3 = alpha xi_bar`` for an initial,
        stress-free imperfection of the mode's shape with amplitude ``xi_bar h`` (1 under a
        linear, membrane prebuckling state).
    imperfection : float
        ``xi_bar`` of :attr:`knockdown`.
    knockdown : float or None
        For ``b < 0``, the buckling load of the imperfect shell over ``lam_c`` by Koiter's
        2/3-power law, ``1 - (3 / 2^(2/3)) (alpha xi_bar)^(2/3) (-b)^(1/3)`` (asymptotic:
        meaningful while it stays close to 1); None for ``b >= 0``.
    quadratic : float
        The quadratic coefficient computed (zero to round-off: a check).
    """

    n: int = quantity("", "the wave number of the bifurcation", key="koiter_n")
    lam_c: float
    b: float = quantity("", "Koiter's post-buckling coefficient (< 0: unstable)", key="koiter_b")
    alpha: float = quantity("", "the imperfection factor", key="koiter_alpha")
    imperfection: float = quantity("", "the imperfection amplitude / h", key="imperfection_over_h")
    knockdown: float | None = quantity(
        "", "the imperfect shell's buckling load over lam_c", key="imperfect_over_bifurcation"
    )
    quadratic: float
    seconds: float = quantity("s", "time of the analysis", key="koiter_seconds")
    #: the mode (largest normal deflection h), the second-order fields of wave numbers 0
    #: and 2n, physical dofs (6 per node)
    mode: np.ndarray = field(default=None, repr=False)
    v0: np.ndarray = field(default=None, repr=False)
    v2n: np.ndarray = field(default=None, repr=False)


def koiter(point: PathPoint, n: int, imperfection: float = 0.1, nphi: int | None = None) -> Koiter:
    """Koiter's ``b`` for the bifurcation of wave number ``n`` at ``point`` (where mu_n = 0).

    The second-order field (wave numbers 0 and 2n) is solved on the same elements; the
    third and fourth derivatives of the energy come exactly from truncated Taylor series
    of the strains (:func:`~skfsi.shell.harmonic_element.jet_energy_force`), averaged in
    varphi by the trapezoidal rule on ``nphi`` points (default ``4 n + 4``: exact for the
    products of harmonics n, n, n, n). The path derivative of ``K_n`` is a central
    difference over the axisymmetric path at fixed load ``lam_c (1 +- 1e-4)``, the load
    held as ``point.load`` (exact for a uniform pressure; for a coupled state the flow's
    change along the path, and its response to the mode, ``point.flow``, are left out).
    """

    t0 = time.perf_counter()
    n = int(n)
    if n < 1:
        raise ValueError(f"n = {n}: Koiter's b is for wave numbers n >= 1")
    point = replace(point, flow=None)  # the banded, held-traction tangents
    model, load = point.model, point.load
    problem = model.loaded(load)
    if point.interpolated:  # not an equilibrium: the one at its load (before the fold)
        q = newton(problem, point.q, point.lam, where="Koiter: the bifurcation state")
        point = replace(point, q=q, interpolated=False)
    f = point.forms()
    nphi = 4 * n + 4 if nphi is None else int(nphi)
    rot_n, _ = mode_constraints(model, n)
    K, M, _ = mode_matrices(f, n)
    x_r = _null_vector(K, M)
    y_r = _null_vector(_band_transpose(K), M)
    x = _to_physical(x_r, rot_n)
    psi = _to_physical(y_r, rot_n)
    # normalise the mode: largest normal deflection h (lengths in R)
    u = model.to_u(point.q)
    scale = model.h_over_R / _max_normal_deflection(model, u, x)
    x, x_r = x * scale, x_r * scale
    beta = model.h_over_R**2 / 3.0
    tn, tt = _traction_arrays(model, load)
    lam_cp = f.lam_cp
    args = (model.s, u, model.nu, beta, tn, tt, lam_cp, x)
    # second-order field: K_0 v0 = -F0 and (1/2) K_2n v2n = -F2n
    v = {}
    for m, c_m in ((0, 1.0), (2 * n, 0.5)):
        F = koiter_rhs(*args, n, m, nphi, D_ROWS, PV, ODD_MASK)
        rot_m, fixed = mode_constraints(model, m)
        Km, _, _ = mode_matrices(f, m)
        rhs = -_to_rotated(F, rot_m) / c_m
        rhs[fixed] = 0.0
        v[m] = _to_physical(ModeLU(Km).solve(rhs), rot_m)
    A, B, C = koiter_terms(*args, psi, v[0], v[2 * n], n, nphi, D_ROWS, PV, ODD_MASK)
    # d K_n / d lam along the path, by central differences of the equilibrium at fixed load
    _, g, K0 = problem.evaluate(point.q, point.lam)
    dq = problem.solve(K0, g)
    dl = 1e-4 * abs(point.lam)
    Ks = []
    for sgn in (1.0, -1.0):
        lam = point.lam + sgn * dl
        q = newton(problem, point.q + sgn * dl * dq, lam, where="Koiter: path derivative")
        Ks.append(mode_matrices(forms(model, q, lam, load), n)[0])
    kappa = 0.5 * float(y_r @ _band_matvec(Ks[0] - Ks[1], x_r)) / (2.0 * dl)
    lam2 = -(A + B) / kappa
    b = lam2 / point.lam
    P = -0.5 * imperfection_form(model.s, u, model.nu, beta, x, psi, n, D_ROWS)
    alpha = P / (kappa * point.lam)
    knock = None
    if b < 0.0:
        knock = 1.0 - 3.0 / 2.0 ** (2.0 / 3.0) * abs(alpha * imperfection) ** (2.0 / 3.0) * (
            -b
        ) ** (1.0 / 3.0)
    quad = -C / (kappa * point.lam)
    return Koiter(
        n,
        point.lam,
        b,
        alpha,
        imperfection,
        knock,
        quad,
        time.perf_counter() - t0,
        x,
        v[0],
        v[2 * n],
    )


def fourier_branch(
    point: PathPoint, k: Koiter, xis: Sequence[float], multiples: int = 3, nphi: int | None = None
) -> list[tuple[float, float]]:
    """The bifurcated branch itself, for small mode amplitudes: ``[(xi, lam), ...]``.

    Solves the shell truncated to the wave numbers ``0, n, ..., (multiples - 1) n``
    (:func:`~skfsi.shell.harmonic_element.fourier_system`) by Newton, with the amplitude of
    the mode ``k.mode`` in the wave-number-n field prescribed to ``xi`` (in units of h),
    from Koiter's asymptotic state. ``(lam / lam_c - 1) / xi^2`` tends to ``k.b`` as
    ``xi -> 0``: a check of the asymptotic analysis (its algebra, the second-order fields,
    the jets) by a solution that makes none of its approximations.
    """

    point = replace(point, flow=None)  # the held traction, as koiter's
    model, load = point.model, point.load
    n = k.n
    ms = np.array([j * n for j in range(multiples)], dtype=np.int64)
    nphi = 4 * (multiples - 1) * n + 8 if nphi is None else int(nphi)
    nd = NODE_DOFS * (model.elements + 1)
    nh = ms.size
    # block rotations and constraints of every wave number
    T = np.eye(nh * nd)
    fixed = []
    for h, m in enumerate(ms):
        rot, fx = mode_constraints(model, int(m))
        for i, j, angle in rot:
            c, s_ = math.cos(angle), math.sin(angle)
            a, b_ = h * nd + i, h * nd + j
            T[a, a], T[a, b_], T[b_, a], T[b_, b_] = c, -s_, s_, c
        fixed += [h * nd + i for i in fx]
    free = np.setdiff1d(np.arange(nh * nd), fixed)
    beta = model.h_over_R**2 / 3.0
    tn, tt = _traction_arrays(model, load)
    cp = model.scale_of(load)
    u = model.to_u(point.q)
    a0 = np.zeros(nd)
    for d in range(4):
        a0[d::NODE_DOFS] = u[d::4]
    mode = k.mode
    Mn = mode_matrices(point.forms(), n)[1]
    wM = _band_matvec(Mn, mode)
    norm = float(mode @ wM)
    out = []
    for xi in xis:
        A = np.zeros((nh, nd))
        A[0] = a0 + xi**2 * k.v0
        A[1] = xi * mode
        if nh > 2:
            A[2] = xi**2 * k.v2n
        lam = k.lam_c * (1.0 + k.b * xi**2)
        for _ in range(30):
            Ri, G, Ti, Tg = fourier_system(
                model.s, model.nu, beta, tn, tt, A, ms, nphi, D_ROWS, PV, ODD_MASK
            )
            R = Ri - lam * cp * G
            Tm = Ti - lam * cp * Tg
            c = float(A[1] @ wM) / norm - xi
            # in the rotated basis: x_phys = T x_rot
            Rr = (T.T @ R)[free]
            Kr = (T.T @ Tm @ T)[np.ix_(free, free)]
            gr = -(T.T @ (cp * G))[free]
            crow = np.zeros(nh * nd)
            crow[nd : 2 * nd] = wM / norm
            cr = (T.T @ crow)[free]
            m_ = free.size
            Big = np.zeros((m_ + 1, m_ + 1))
            Big[:m_, :m_] = Kr
            Big[:m_, m_] = gr
            Big[m_, :m_] = cr
            sol = np.linalg.solve(Big, -np.append(Rr, c))
            dx = np.zeros(nh * nd)
            dx[free] = sol[:m_]
            A = A + (T @ dx).reshape(nh, nd)
            lam += sol[m_]
            if np.max(np.abs(sol[:m_])) < 1e-12 and abs(sol[m_]) < 1e-12 * abs(lam):
                break
        else:
            raise ConvergenceError("Fourier branch", f"no convergence at xi = {xi}", lam)
        out.append((float(xi), float(lam)))
    return out

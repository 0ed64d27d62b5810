"""Harmonic (Fourier-mode) tangent of the shell: identities, derivatives, benchmarks."""

import math

import numpy as np
import pytest

from skfsi.shell import CapModel, snap
from skfsi.shell import harmonic as hm
from skfsi.shell.banded import dense as axi_dense
from skfsi.shell.element import FOLLOWER, TRACTION, assemble
from skfsi.shell.harmonic_element import D_ROWS, NY, ODD, PV, local_forms

NO = np.zeros((0, 0))


def _forms(S, Y, nu=0.4, beta=3e-3, tn=-1.0, tt=0.3):
    """``(W, H, L, F, gW)`` of :func:`local_forms` at ``Y``."""
    H, L, F, G, gW = (
        np.empty((NY, NY)),
        np.empty((3, NY)),
        np.empty(3),
        np.empty((6, NY)),
        np.empty(NY),
    )
    W = local_forms(S, Y, nu, beta, tn, tt, H, L, F, G, gW)
    return W, H, L, F, gW


def _general_Y(seed=1):
    """A general (non-axisymmetric) surface point: all 15 derivatives of O(1)."""
    rng = np.random.default_rng(seed)
    Y = np.zeros(NY)
    Y[0:3] = [-0.4, 0.9, 0.1]  # X_1
    Y[3:6] = [0.05, -0.1, 0.6]  # X_2
    return Y + 0.1 * rng.standard_normal(NY)


def test_local_derivatives_match_finite_differences():
    """Gradient, Hessian of the energy density and the force's derivative, at a general Y."""
    S = 0.55
    Y = _general_Y()
    _, H, L, _, gW = _forms(S, Y)
    h = 1e-4
    eye = np.eye(NY)
    W = lambda y: _forms(S, y)[0]  # noqa: E731
    Hfd = np.array(
        [
            [
                (
                    W(Y + h * eye[i] + h * eye[j])
                    - W(Y + h * eye[i] - h * eye[j])
                    - W(Y - h * eye[i] + h * eye[j])
                    + W(Y - h * eye[i] - h * eye[j])
                )
                / (4 * h * h)
                for j in range(NY)
            ]
            for i in range(NY)
        ]
    )
    gfd = np.array([(W(Y + h * eye[i]) - W(Y - h * eye[i])) / (2 * h) for i in range(NY)])
    Lfd = np.column_stack(
        [(_forms(S, Y + h * eye[i])[3] - _forms(S, Y - h * eye[i])[3]) / (2 * h) for i in range(NY)]
    )
    # central differences: truncation ~h^2 * (higher derivatives ~ 10) and round-off
    # ~eps / h^2 * |W| ~ 1e-8; the entries are O(1)
    assert np.abs(gW - gfd).max() < 1e-7 * np.abs(gW).max()
    assert np.abs(H - Hfd).max() < 1e-6 * np.abs(H).max()
    assert np.abs(L - Lfd).max() < 1e-7 * np.abs(L).max()
    assert np.allclose(H, H.T, atol=1e-14 * np.abs(H).max())


def test_mode_map_is_the_derivative_of_the_cosine_mode():
    """D_n maps (U, U', U'') to the derivatives of the 3D field U cos n phi e_x + ... ."""
    n = 3
    s0 = 0.7
    # fields and their s-derivatives at s0: polynomials
    c = np.array([[0.3, -0.2, 0.5], [0.1, 0.4, -0.3], [-0.2, 0.6, 0.25]])  # Ux, Ur, V

    def fields(s):
        d = s - s0
        return np.array([ci[0] + ci[1] * d + ci[2] * d * d for ci in c])

    def dX(s, p):
        ux, ur, v = fields(s)
        return np.array(
            [
                ux * math.cos(n * p),
                ur * math.cos(n * p) * math.cos(p) - v * math.sin(n * p) * math.sin(p),
                ur * math.cos(n * p) * math.sin(p) + v * math.sin(n * p) * math.cos(p),
            ]
        )  # Cartesian (x, y, z) with e_r = (0, cos p, sin p), e_phi = (0, -sin p, cos p)

    z = np.array([c[0, 0], c[0, 1], 2 * c[0, 2], c[1, 0], c[1, 1], 2 * c[1, 2]])
    z = np.append(z, [c[2, 0], c[2, 1], 2 * c[2, 2]])
    w = (D_ROWS[0] + n * D_ROWS[1] + n * n * D_ROWS[2]) @ z
    h = 1e-4
    for p in (0.3, 1.1, 2.5):
        frame = np.array([[1, 0, 0], [0, math.cos(p), math.sin(p)], [0, -math.sin(p), math.cos(p)]])
        d1 = (dX(s0 + h, p) - dX(s0 - h, p)) / (2 * h)
        d2 = (dX(s0, p + h) - dX(s0, p - h)) / (2 * h)
        d11 = (dX(s0 + h, p) - 2 * dX(s0, p) + dX(s0 - h, p)) / h**2
        d12 = (dX(s0 + h, p + h) - dX(s0 + h, p - h) - dX(s0 - h, p + h) + dX(s0 - h, p - h)) / (
            4 * h * h
        )
        d22 = (dX(s0, p + h) - 2 * dX(s0, p) + dX(s0, p - h)) / h**2
        y = np.concatenate([frame @ v for v in (d1, d2, d11, d12, d22)])
        # even components go like cos n phi, odd ones like -sin n phi (the factor i)
        expect = w * math.cos(n * p)
        expect[ODD] = -w[ODD] * math.sin(n * p)
        assert np.allclose(y, expect, atol=1e-5)
        disp = frame @ dX(s0, p)
        v = PV @ z
        assert np.allclose(
            disp, [v[0] * math.cos(n * p), v[1] * math.cos(n * p), -v[2] * math.sin(n * p)]
        )


def test_even_and_odd_variables_decouple_in_an_axisymmetric_state():
    """The reflection phi -> -phi: H and L have no even-odd entries (the cos/sin split)."""
    from skfsi.shell.harmonic_element import base_variables

    Y = np.empty(NY)
    base_variables(0.6, 0.01, -0.02, 0.3, 0.02, 0.05, -0.1, Y)
    _, H, L, _, _ = _forms(math.sin(0.6), Y, 0.5, 1e-4, -1.0, 0.2)
    even = np.setdiff1d(np.arange(NY), ODD)
    assert np.abs(H[np.ix_(even, ODD)]).max() <= 1e-15 * np.abs(H).max()
    assert np.abs(L[np.ix_([0, 1], ODD)]).max() <= 1e-15 * np.abs(L).max()
    assert np.abs(L[np.ix_([2], even)]).max() <= 1e-15 * np.abs(L).max()


@pytest.fixture(scope="module")
def fig1c_path():
    m = CapModel(theta=math.radians(30), h_over_R=1 / 65.22, elements=40)
    return m, snap(m)


@pytest.mark.parametrize("kind", ["pressure", "traction"])
def test_wave_number_zero_is_the_axisymmetric_tangent(fig1c_path, kind):
    """K_0 (elastic + prestress, and the load stiffness) equals the axisymmetric tangent."""
    m, res = fig1c_path
    st = res.path.states[len(res.path.states) // 2]
    rng = np.random.default_rng(0)
    shape = m.gauss_s.shape
    if kind == "traction":
        load = hm.Traction(-1.0 + 0.3 * rng.random(shape), 0.2 * rng.standard_normal(shape))
        kk, tn, tt = TRACTION, load.tn, load.tt
    else:
        load, kk, tn, tt = hm.PRESSURE, FOLLOWER, NO, NO
    f = hm.forms(m, st.q, st.lam, load)
    K, _, Kg = hm.mode_matrices(f, 0, constrained=False)
    beta = m.h_over_R**2 / 3
    _, _, _, Ki, Kga = assemble(m.s, m.to_u(st.q), m.nu, beta, kk, True, tn, tt)
    idx = np.array([6 * k + d for k in range(m.elements + 1) for d in range(4)])
    for mine, theirs in ((K, Ki), (Kg, Kga)):
        A, B = hm.dense(mine)[np.ix_(idx, idx)], axi_dense(theirs)
        # two evaluations of the same Hessian in a different order: round-off, a few eps
        assert np.abs(A - B).max() <= 1e-14 * np.abs(B).max()
    # with the boundary conditions: the model's own tangent (pole held, free rim)
    Kc, _, _ = hm.mode_matrices(f, 0)
    _, _, Km = m.loaded(load).evaluate(st.q, st.lam)
    A, B = hm.dense(Kc)[np.ix_(idx, idx)], axi_dense(Km)
    assert np.abs(A - B).max() <= 1e-14 * np.abs(B).max()


def test_mode_zero_eigenvalue_vanishes_at_the_limit_point(fig1c_path):
    """mu_0 at the refined limit point is zero to the limit point's accuracy."""
    m, res = fig1c_path
    f0 = hm.forms(m, np.zeros(m.ndof), 0.0)
    scale = hm.mode_eigenvalue(f0, 0)
    mu = hm.mode_eigenvalue(hm.forms(m, res.limit.q, res.lam_s), 0)
    # the limit point is refined to w within 1e-8: mu ~ sqrt-like, far below 1e-6 of its
    # unloaded value (measured 1e-10)
    assert abs(mu) < 1e-6 * scale


def test_jets_give_the_third_and_fourth_derivatives():
    """The truncated Taylor series of the energy against differences of its analytic Hessian."""
    from skfsi.shell.harmonic_element import jet_energy_force, jet_table

    S, nu, beta, tn, tt = 0.55, 0.4, 3e-3, -1.0, 0.3
    Y = _general_Y()
    rng = np.random.default_rng(3)
    a, b, c = (rng.standard_normal(NY) for _ in range(3))
    h = 1e-4
    # W'''[a, b, c] = d/dt (a^T H(Y + t c) b)
    d3 = (a @ _forms(S, Y + h * c)[1] @ b - a @ _forms(S, Y - h * c)[1] @ b) / (2 * h)
    Yj = np.zeros((NY, 8))
    Yj[:, 0], Yj[:, 4], Yj[:, 2], Yj[:, 1] = Y, a, b, c
    W, F = np.empty(8), np.empty((3, 8))
    jet_energy_force(S, Yj, nu, beta, tn, tt, jet_table(1, 1, 1), 3, W, F)
    assert abs(W[7] - d3) < 1e-7 * abs(d3)
    assert abs(W[0] - _forms(S, Y)[0]) < 1e-14
    # force: F''[a, b] = d/dt (L(Y + t b) a)
    f2 = (_forms(S, Y + h * b)[2] @ a - _forms(S, Y - h * b)[2] @ a) / (2 * h)
    assert np.allclose(F[:, 6], f2, rtol=1e-7, atol=1e-9)
    # W''''[a, a, a, b] / 6 = (1/6) d^2/dt^2 (a^T H(Y + t a) b)
    Hab = lambda t: a @ _forms(S, Y + t * a)[1] @ b  # noqa: E731
    h = 1e-3
    d4 = (Hab(h) - 2 * Hab(0.0) + Hab(-h)) / h**2
    Yj = np.zeros((NY, 8))
    Yj[:, 0], Yj[:, 2], Yj[:, 1] = Y, a, b
    jet_energy_force(S, Yj, nu, beta, tn, tt, jet_table(3, 1, 0), 4, W, F)
    # second differences: truncation ~h^2 |W^(6)| ~ 1e-5 relative
    assert abs(6 * W[7] - d4) < 1e-4 * abs(d4)


def test_fourier_system_reduces_to_the_mode_tangents(fig1c_path):
    """The truncated non-axisymmetric solver at an axisymmetric state: its residual is the
    axisymmetric one and its tangent the block diagonal of the harmonic tangents (1/2 for
    n >= 1, the varphi-average of cos^2)."""
    from skfsi.shell.harmonic_element import NODE_DOFS, ODD_MASK, fourier_system

    m, res = fig1c_path
    st = res.path.states[3]
    nd = NODE_DOFS * (m.elements + 1)
    u = m.to_u(st.q)
    A = np.zeros((3, nd))
    for d in range(4):
        A[0, d::NODE_DOFS] = u[d::4]
    ms = np.array([0, 2, 4])
    tn, tt = -np.ones(m.gauss_s.shape), np.zeros(m.gauss_s.shape)
    beta = m.h_over_R**2 / 3
    Ri, G, Ti, Tg = fourier_system(m.s, m.nu, beta, tn, tt, A, ms, 24, D_ROWS, PV, ODD_MASK)
    cp = m.scale_of(hm.PRESSURE)
    R = Ri - st.lam * cp * G
    r, _, _ = m.evaluate(st.q, st.lam)
    idx = np.array([6 * k + d for k in range(m.elements + 1) for d in range(4)])
    R0 = R[:nd][idx]
    R0[m.fixed] = 0.0
    # sums of O(|R_int|) terms in another order: round-off (measured 7e-12 relative)
    scale = np.abs(Ri).max()
    assert np.abs(R0 - r).max() < 1e-10 * scale  # the axisymmetric residual (~0)
    assert np.abs(R[nd:]).max() < 1e-10 * scale  # no load on the other wave numbers
    f = hm.forms(m, st.q, st.lam)
    T = Ti - st.lam * cp * Tg
    for h, n in enumerate(ms):
        K, _, Kg = hm.mode_matrices(f, n, constrained=False)
        Kn = hm.dense(K - st.lam * cp * Kg) * (1.0 if n == 0 else 0.5)
        blk = T[h * nd : (h + 1) * nd, h * nd : (h + 1) * nd]
        if n == 0:  # sin(0 phi) = 0: the cos family of n = 0 has no torsion
            blk, Kn = blk[np.ix_(idx, idx)], Kn[np.ix_(idx, idx)]
        assert np.abs(blk - Kn).max() < 1e-10 * np.abs(Kn).max()
    off = T[:nd, nd:]
    assert np.abs(off).max() < 1e-10 * np.abs(T).max()


@pytest.fixture(scope="module")
def clamped_lambda8():
    """Huang's clamped cap, lambda = 8, R/h = 100, nu = 1/3: bifurcation into n = 4."""
    nu, hr, lam = 1 / 3, 0.01, 8.0
    theta = math.acos(1 - lam**2 / (4 * math.sqrt(3 * (1 - nu**2))) * hr)
    m = CapModel(theta=theta, h_over_R=hr, nu=nu, elements=20, rim="clamped")
    res = snap(m)
    return m, res, hm.shell_harmonics(res, 4)


def test_koiter_b_is_the_slope_of_the_bifurcated_branch(clamped_lambda8):
    """b from the asymptotic analysis against the branch solved in wave numbers 0, n, 2n."""
    m, res, chk = clamped_lambda8
    assert chk.asymmetric_n == 4
    p = chk.first.crossing
    k = hm.koiter(p, 4)
    assert abs(k.quadratic) < 1e-12  # the quadratic term vanishes by symmetry
    branch = hm.fourier_branch(p, k, [0.05, 0.1])
    slopes = [(lam / k.lam_c - 1) / xi**2 for xi, lam in branch]
    # (lam/lam_c - 1)/xi^2 = b + c xi^2: extrapolate to xi = 0
    b0 = slopes[0] - (slopes[1] - slopes[0]) / 3
    # measured agreement 1e-4 (the branch's own xi^4 term and the 2n truncation at xi^4)
    assert abs(b0 - k.b) < 2e-3 * abs(k.b)


@pytest.mark.slow
def test_cli_modes_limits_and_keys():
    """--modes out of range is a one-line error naming it; in range, the keys are there."""
    import json
    import subprocess
    import sys

    for bad in ("0", "-1", "1000"):
        p = subprocess.run(
            [sys.executable, "-m", "skfsi", "shell", "--modes", bad],
            capture_output=True,
            text=True,
        )
        assert p.returncode == 2
        assert p.stderr.count("\n") == 1 and f"modes = {bad}" in p.stderr and "[1, 100]" in p.stderr
    p = subprocess.run(
        [sys.executable, "-m", "skfsi", "shell", "--theta-deg", "30", "--R-over-h", "65.22"]
        + ["--modes", "--json"],  # --modes alone: N = limits.HARMONIC_MODES = 8
        capture_output=True,
        text=True,
    )
    d = json.loads(p.stdout)
    assert d["axisymmetric_holds"] is True and d["asymmetric_n"] is None
    assert d["asymmetric_dp_over_dp_s"] is None and d["koiter_b"] is None
    eig = d["eigenvalues_at_fold"]
    assert set(eig) == {str(n) for n in range(9)}
    # n = 0 vanishes at the fold; the others are positive and, from n = 2, rise with n
    assert abs(eig["0"]) < 1e-6 * eig["2"] and all(eig[str(n)] > 0 for n in range(1, 9))
    assert all(eig[str(n + 1)] > eig[str(n)] for n in range(1, 8))


@pytest.mark.parametrize("lam, p_tr, n_tr", [(6.0, 0.777, 2), (8.0, 0.769, 4)])
def test_clamped_caps_bifurcate_as_teng_and_rotter(lam, p_tr, n_tr, clamped_lambda8):
    """Huang's clamped caps (R/h = 100, nu = 1/3): the first non-axisymmetric bifurcation
    against Teng & Rotter (1989b, Table 3; Huang 1964 within 0.5 % of it): the same wave
    number, the pressure within 1 % (the two references differ by up to 0.6 %, ours by
    0.34-0.51 % here; the mesh error is below 1e-5)."""
    if lam == 8.0:
        _, res, chk = clamped_lambda8
    else:
        nu, hr = 1 / 3, 0.01
        theta = math.acos(1 - lam**2 / (4 * math.sqrt(3 * (1 - nu**2))) * hr)
        res = snap(CapModel(theta=theta, h_over_R=hr, nu=nu, elements=40, rim="clamped"))
        chk = hm.shell_harmonics(res, 4)
    assert not chk.axisymmetric_holds and chk.asymmetric_n == n_tr
    assert chk.first.crossing.lam == pytest.approx(p_tr, rel=0.01)
    assert chk.first.crossing.lam < res.lam_s  # it comes before the axisymmetric snap


def test_sphere_modes_share_the_classical_pressure():
    """A hemisphere with a symmetric equator (the complete sphere) under external pressure:
    n = 0 and n = 2 (modes of one degree) become unstable at the same pressure, within
    O(h/R) of Zoelly's classical one (R/h = 100, 60 elements: 0.9939; their difference
    shrinks with the mesh: 1.5e-5 here, 6e-6 at 79 elements, validation/harmonic_sphere.py)."""
    from skfsi.shell import banded
    from skfsi.shell.element import FOLLOWER

    m = CapModel(math.pi / 2, 0.01, 0.3, elements=60, rim="clamped", grading=0.0)
    beta, cp = m.h_over_R**2 / 3, m.scale_of(hm.PRESSURE)
    last = 4 * m.elements
    fixed = [1, 2, last, last + 3]  # apex: u_x' = u_r = 0; equator: u_x = u_r' = 0

    def state(lam, q):
        for _ in range(30):
            _, fi, g, Ki, Kg = assemble(m.s, q, m.nu, beta, FOLLOWER, True, NO, NO)
            r, K = fi - lam * cp * g, Ki - lam * cp * Kg
            r[fixed] = 0.0
            if np.abs(r).max() < 1e-12 * np.abs(fi).max():
                return q
            for i in fixed:
                K = banded.pin(K, i, copy=False)
            q = q + banded.solve(K, -r)
        return q

    def mu(lam, n, q):
        K, M, _ = hm.mode_matrices(
            hm.forms(m, q, lam, hm.PRESSURE), n, pole="free", edge="symmetric"
        )
        return hm.smallest_eigenvalue(K, M)

    q = np.zeros(m.ndof)
    for lam in (0.3, 0.6, 0.9):
        q = state(lam, q)
    crit = {}
    for n in (0, 2):
        lo, hi, qa = 0.9, 1.05, q
        for _ in range(30):  # bisection on the eigenvalue's sign
            mid = 0.5 * (lo + hi)
            qm = state(mid, qa)
            if mu(mid, n, qm) > 0:
                lo, qa = mid, qm
            else:
                hi = mid
        crit[n] = 0.5 * (lo + hi)
    assert crit[0] == pytest.approx(1.0, abs=0.01)  # O(h/R) of the classical pressure
    assert abs(crit[0] - crit[2]) < 1e-4  # one eigenvalue of the sphere (measured 1.5e-5)

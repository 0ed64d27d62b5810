"""The ovalised shell: the sparse multi-harmonic problem, its tangent, its branch."""

import math
import warnings

import numpy as np
import pytest
import scipy.sparse as sp

from skfsi.shell import CapModel, snap
from skfsi.shell import harmonic as hm
from skfsi.shell import ovalised as ov
from skfsi.shell.harmonic_element import (
    COS,
    D_ROWS,
    NODE_DOFS,
    ODD_MASK,
    PV,
    SIN,
    assemble_mode,
    fourier_forms,
    fourier_system,
)


def _small_model():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a coarse mesh: the kernels' algebra only
        return CapModel(theta=math.radians(60), h_over_R=0.02, nu=0.5, elements=8)


def _state(m, ms, seed=1):
    nd = NODE_DOFS * (m.elements + 1)
    A = 1e-2 * np.random.default_rng(seed).standard_normal((len(ms), nd))
    A[0, 4::NODE_DOFS] = A[0, 5::NODE_DOFS] = 0.0  # no torsion in the axisymmetric part
    return A


def test_sparse_forms_equal_the_dense_fourier_system():
    """fourier_forms (Fourier coefficients of half a period) against fourier_system (the
    trapezoidal rule on the whole circle, dense): the same residual and tangent, to
    round-off, for a general state of wave numbers 0, 2, 4 and a traction with shear."""
    m = _small_model()
    ms = np.array([0, 2, 4], dtype=np.int64)
    A = _state(m, ms)
    tn = -1.0 + 0.2 * np.random.default_rng(2).random(m.gauss_s.shape)
    tt = 0.3 * np.ones(m.gauss_s.shape)
    beta, nq, lam_cp = m.h_over_R**2 / 3, 10, 0.37
    R, G, T, Tg = fourier_system(m.s, m.nu, beta, tn, tt, A, ms, 2 * nq, D_ROWS, PV, ODD_MASK)
    _, R2, G2, rows, cols, vals = fourier_forms(
        m.s, m.nu, beta, tn, tt, A, ms, 2, nq, ms, COS, lam_cp, True, True, D_ROWS, PV, ODD_MASK,
        np.zeros((0, A.shape[1])),
    )  # fmt: skip
    N = R.size
    T2 = sp.coo_matrix((vals, (rows, cols)), shape=(N, N)).toarray()
    # sums of the same terms in another order: measured 1e-15 relative
    assert np.abs(R2 - R).max() < 1e-12 * np.abs(R).max()
    assert np.abs(G2 - G).max() < 1e-12 * np.abs(G).max()
    assert np.abs(T2 - (T - lam_cp * Tg)).max() < 1e-12 * np.abs(T).max()


@pytest.mark.parametrize("fam", [COS, SIN])
def test_class_tangents_at_an_axisymmetric_state_are_the_mode_tangents(fam):
    """At an axisymmetric state every wave number decouples and both families share the
    harmonic check's tangent K_n (twice it: the varphi-mean of cos^2 is 1/2)."""
    m = _small_model()
    A = _state(m, [0])
    u = np.zeros(m.ndof)
    for d in range(4):
        u[d::4] = A[0, d::NODE_DOFS]
    f = hm.forms(m, u, 0.05)
    tn, tt = -np.ones(m.gauss_s.shape), np.zeros(m.gauss_s.shape)
    nd = A.shape[1]
    ps = np.array([1, 3], dtype=np.int64)
    _, _, _, rows, cols, vals = fourier_forms(
        m.s, m.nu, m.h_over_R**2 / 3, tn, tt, A, np.array([0]), 1, 8, ps, fam, f.lam_cp,
        False, True, D_ROWS, PV, ODD_MASK, np.zeros((0, nd)),
    )  # fmt: skip
    T = sp.coo_matrix((vals, (rows, cols)), shape=(2 * nd, 2 * nd)).toarray()
    for h, p in enumerate(ps):
        Kp = hm.dense(assemble_mode(m.s, f.HZ, f.GZ, int(p), f.lam_cp, False)[0])
        blk = T[h * nd : (h + 1) * nd, h * nd : (h + 1) * nd]
        assert np.abs(2 * blk - Kp).max() < 1e-12 * np.abs(Kp).max()
    assert np.abs(T[:nd, nd:]).max() < 1e-12 * np.abs(T).max()


@pytest.fixture(scope="module")
def clamped_lambda8():
    """Huang's clamped cap, lambda = 8, R/h = 100, nu = 1/3: bifurcation into n = 4."""
    nu, hr, lam = 1 / 3, 0.01, 8.0
    theta = math.acos(1 - lam**2 / (4 * math.sqrt(3 * (1 - nu**2))) * hr)
    m = CapModel(theta=theta, h_over_R=hr, nu=nu, elements=20, rim="clamped")
    chk = hm.shell_harmonics(snap(m), 4)
    p = chk.first.crossing
    return m, p, hm.koiter(p, chk.first.n)


@pytest.fixture(scope="module")
def free_cap():
    """The paper's pole-held cap, theta = 60 deg, R/h = 50: bifurcation into n = 2."""
    m = CapModel(theta=math.radians(60), h_over_R=0.02, nu=0.5, elements=24)
    chk = hm.shell_harmonics(snap(m), 3)
    p = chk.first.crossing
    return m, p, hm.koiter(p, chk.first.n)


@pytest.mark.parametrize("case", ["clamped_lambda8", "free_cap"])
def test_tangent_matches_finite_differences(case, request):
    """The exact tangent of FourierShell (rotated rim dofs and pole conditions included)
    against central differences of its residual, at Koiter's state of amplitude h."""
    m, p, k = request.getfixturevalue(case)
    prob = ov.FourierShell(m, k.n, 3)
    A, _ = ov._koiter_fields(p, k, 1.0, 3, prob.nd)
    q = prob.from_fields(A)
    lam = k.lam_c
    _, g, K = prob.evaluate(q, lam)
    dq = np.random.default_rng(0).standard_normal(prob.ndof) * m.h_over_R
    eps = 1e-5
    fd = prob.evaluate(q + eps * dq, lam, False)[0] - prob.evaluate(q - eps * dq, lam, False)[0]
    fd /= 2 * eps
    # central differences: truncation ~eps^2 |r'''| (measured 6e-10 relative)
    assert np.abs(fd - K @ dq).max() < 1e-7 * np.abs(K @ dq).max()
    # r is linear in lam: the difference has no truncation error, only round-off eps |r| /
    # dl, so a large step (dl = 1e-6 left 1.5e-9 of |g| on numpy 1.24 / numba 0.58)
    dl = 1e-2 * lam
    fdl = (prob.evaluate(q, lam - dl, False)[0] - prob.evaluate(q, lam + dl, False)[0]) / (2 * dl)
    assert np.abs(fdl - g).max() < 1e-9 * np.abs(g).max()


def test_an_axisymmetric_state_is_the_axisymmetric_model(free_cap):
    """Embedded in the multi-harmonic problem, an axisymmetric equilibrium stays one, with
    the axisymmetric model's load vector and energy."""
    m, p, k = free_cap
    prob = ov.FourierShell(m, k.n, 3)
    q = prob.from_axisymmetric(p.q)
    r, g, _ = prob.evaluate(q, p.lam)
    ra, ga, _ = m.evaluate(p.q, p.lam)
    assert np.linalg.norm(r) < 1e-9 * np.linalg.norm(g)  # the state's own residual ~1e-13
    assert np.linalg.norm(g) == pytest.approx(np.linalg.norm(ga), rel=1e-12)
    assert prob.energy(q) == pytest.approx(m.energy(p.q), rel=1e-12)
    assert prob.w(q) == pytest.approx(p.w, rel=1e-12)


def test_the_branch_leaves_with_koiters_slope(clamped_lambda8):
    """(lam / lam_c - 1) / xi^2 on the branch tends to Koiter's b as xi -> 0."""
    m, p, k = clamped_lambda8
    prob = ov.FourierShell(m, k.n, 3)
    Mn = hm.mode_matrices(p.forms(), k.n)[1]
    wM = hm._band_matvec(Mn, k.mode)
    slopes = []
    for xi0 in (0.1, 0.2):
        st, _ = ov.branch_start(prob, p, k, xi0)
        xi = float(prob.fields(st.q)[1] @ wM) / float(k.mode @ wM)
        slopes.append((st.lam / k.lam_c - 1) / xi**2)
    b0 = slopes[0] - (slopes[1] - slopes[0]) / 3  # b + c xi^2: extrapolated to xi = 0
    assert abs(b0 - k.b) < 2e-3 * abs(k.b)


def test_the_patterns_rotation_is_a_null_vector_of_the_sin_class(free_cap):
    """On the branch, turning the pattern about the axis costs nothing: the sin family's
    tangent annihilates the rotation vector in the branch's own wave numbers (0, n, 2n; to
    the varphi quadrature's error); in 3n, which the truncated state does not balance, it
    leaves 3n times the residual the truncation drops."""
    m, p, k = free_cap
    for nq, tol in ((16, 1e-12), (None, 1e-7)):
        # 16 points per period integrate the quartic membrane energy of 0, 2, 4 exactly:
        # round-off (measured 1e-14); the default 2 K + 4 = 10 leaves 2e-9
        prob = ov.FourierShell(m, k.n, 3, nq=nq)
        st, _ = ov.branch_start(prob, p, k, 1.0)
        c = next(c for c in prob.classes if c.fam == SIN and 0 in c.ps)
        assert c.ps == (0, 2, 4, 6)
        K = prob.class_tangent(st.q, st.lam, c)
        t = prob.rotation_vector(st.q, c)
        P = prob._class_basis(c)
        y = (P @ (K @ t)).reshape(len(c.ps), prob.nd)
        scale = np.linalg.norm(K.K @ np.abs(t))
        assert np.linalg.norm(y[:3]) < tol * scale
        assert np.linalg.norm(y[3]) > 1e-3 * scale  # (measured 1e-2): a real test of the rows


def test_an_unstable_bifurcation_is_the_snap(clamped_lambda8):
    """Huang's clamped cap bifurcates with b < 0: its load falls along the branch, so the
    snap along the path is the bifurcation itself (n = 4), nothing is followed."""
    m, p, k = clamped_lambda8
    chk = hm.shell_harmonics(snap(m), 4)
    ps = ov.path_snap(chk, koiter_result=k)
    assert k.b < 0 and ps.n == 4 and ps.end.startswith("unstable bifurcation")
    assert ps.lam == k.lam_c and ps.ratio == pytest.approx(chk.lam_ratio, rel=1e-12)


def test_a_secondary_bifurcation_below_the_maximum_comes_first(free_cap):
    """theta = 60 deg, R/h = 50, K = 8: an odd class (m = 1, 3, ..., 15) crosses just
    below the ovalised branch's load maximum. Followed without the watch the branch reaches
    its maximum; watched, it stops at the crossing, the lower load (to the bisection's
    SECONDARY_RTOL). The step that passed both reported the maximum before the watch ran on
    it (the old order of the checks)."""
    m, p, k = free_cap
    free = ov.ovalised_branch(p, k.n, 8, koiter_result=k, watch=False)
    br = ov.ovalised_branch(p, k.n, 8, koiter_result=k)
    assert free.end == "limit point"
    # an odd class (the tilt's: m = 1, 3, ...; cos at 24 elements, sin at 38)
    assert br.end == "secondary bifurcation"
    assert br.secondary.endswith("m = 1, 3, 5, 7, 9, 11, 13, 15")
    gap = 1.0 - br.lam_snap / free.lam_snap  # measured 6.5e-4 at 38 elements
    assert 0.0 < gap < 2.0 * ov.SECONDARY_RTOL + 1e-3


def test_the_classes_watched_every_other_state_end_the_branch_where_every_state_does(
    free_cap, monkeypatch
):
    """The watched classes are tested at every WATCH_EVERY-th state, the skipped ones
    tested back where a class changed: the branch (K = 4, 24 elements: a secondary
    bifurcation in an odd class) ends at the same state, with the same snap, as with a
    test at every state, and with a stride of 3 (a state skipped before the change)."""
    from skfsi.shell import fourier_follow as ff

    m, p, k = free_cap
    ends = {}
    for every in (1, 2, 3):
        monkeypatch.setattr(ff, "WATCH_EVERY", every)
        br = ov.ovalised_branch(p, k.n, 4, koiter_result=k)
        ends[every] = (br.end, br.secondary, len(br.states), br.lam_snap)
    assert ends[1][0] == "secondary bifurcation"
    for every in (2, 3):
        assert ends[every][:3] == ends[1][:3]
        assert ends[every][3] == pytest.approx(ends[1][3], rel=1e-12)


def _cli(*args):
    import json
    import subprocess
    import sys

    p = subprocess.run(
        [sys.executable, "-m", "skfsi", *args, "--json"], capture_output=True, text=True
    )
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


@pytest.mark.slow
def test_shell_snaps_along_the_ovalised_branch():
    """Issue 21's acceptance: the theta = 60 deg, R/h = 50 cap ovalises (n = 2) at 0.346 of
    its axisymmetric fold and snaps on the ovalised branch below the fold; today's keys
    stay as they were."""
    d = _cli("shell", "--theta-deg", "60", "--R-over-h", "50", "--nu", "0.5", "--modes", "12")
    assert d["snap_n"] == 2 and d["asymmetric_n"] == 2
    assert d["snap_end"] in ("limit point", "secondary bifurcation")
    # b > 0: the branch carries more than its bifurcation load, and less than the fold
    assert d["asymmetric_dp_over_dp_s"] < d["snap_dp_over_dp_s"] < 1.0
    assert d["snap_dp_Pa"] == pytest.approx(d["snap_dp_over_dp_s"] * d["dp_s_Pa"], rel=1e-12)
    for key in ("dp_s_over_dp_b", "koiter_b", "eigenvalues_at_fold", "asymmetric_dp_Pa"):
        assert key in d
    assert d["dp_s_over_dp_b"] == pytest.approx(0.184887, rel=1e-5)  # the fold, unchanged


def test_shell_that_stays_axisymmetric_snaps_at_its_fold():
    d = _cli("shell", "--theta-deg", "30", "--R-over-h", "65.22", "--modes", "8")
    assert d["snap_n"] == 0 and d["snap_dp_over_dp_s"] == 1.0
    assert d["snap_dp_Pa"] == d["dp_s_Pa"] and d["snap_seconds"] == 0.0


@pytest.mark.slow
def test_level_one_where_nothing_crosses_is_unchanged():
    """Fig. 1c at level 1: the scan finds no crossing, Q_cr is the axisymmetric one."""
    real = _cli("snap", "--level", "1")["levels"]["1"]
    axi = _cli("snap", "--level", "1", "--axisymmetric")["levels"]["1"]
    assert real["snap_n"] == 0 and axi["snap_n"] is None
    assert real["Q_cr_ml_min"] == axi["Q_cr_ml_min"] == real["axisymmetric_Q_cr_ml_min"]
    assert axi["axisymmetric_holds"] is None  # --axisymmetric: no scan, as before


def test_the_surface_is_the_sphere_and_the_axisymmetric_shape(free_cap, tmp_path):
    """The 3-D surface: the undeformed cap on its unit sphere; an axisymmetric state's
    section is the axisymmetric model's meridian; the VTU written reads back."""
    import meshio

    m, p, k = free_cap
    prob = ov.FourierShell(m, k.n, 3)
    X, Y, Z = prob.surface(np.zeros(prob.ndof), per_element=3, nphi=9)
    assert np.abs(X**2 + Y**2 + (1.0 - Z) ** 2 - 1.0).max() < 1e-14
    q = prob.from_axisymmetric(p.q)
    X, Y, Z = prob.surface(q, per_element=8, nphi=5)
    x, r = m.shape(p.q, per_element=8)
    assert np.abs(np.hypot(X, Y) - r[:, None]).max() < 1e-14
    assert np.abs(-Z - x[:, None]).max() < 1e-14
    A, _ = ov._koiter_fields(p, k, 1.0, 3, prob.nd)
    prob.write_vtu(str(tmp_path / "s.vtu"), prob.from_fields(A))
    mesh = meshio.read(tmp_path / "s.vtu")
    assert mesh.point_data["displacement"].shape == (mesh.points.shape[0], 3)
    assert np.abs(mesh.point_data["displacement"]).max() > 0.5 * m.h_over_R  # the mode, h


@pytest.mark.slow
def test_level_one_follows_the_ovalised_branch():
    """predict_threshold(axisymmetric=False) at level 1 for the theta = 60 deg, R/h = 50
    shell: Q_cr is the ovalised branch's snap, between the bifurcation's flow rate and the
    fold's, which stays as axisymmetric_Q_cr_ml_min; the default keeps the fold."""
    from skfsi import Channel, Flow, Fluid, Scene, Shell
    from skfsi.coupling import predict_threshold

    channel = Channel.from_lab(Rc_mm=18.55769)
    scene = Scene(
        shell=Shell(R=15e-3, h=0.3e-3, theta=math.radians(60), E=1.1e6, nu=0.5),
        channel=channel,
        fluid=Fluid(mu=1.0, rho=970.0),
        flow=Flow.from_lab(Q_ml_min=100, channel=channel),
    )
    real = predict_threshold(scene, 1, elements=24, axisymmetric=False)
    axi = predict_threshold(scene, 1, elements=24)
    # the odd sin class crosses just below the branch's maximum
    # (test_a_secondary_bifurcation_below_the_maximum_comes_first)
    assert real.snap_n == 2 and real.snap_end == "secondary bifurcation"
    assert axi.snap_n is None and axi.Q_cr_ml_min == real.axisymmetric_Q_cr_ml_min
    assert real.asymmetric_Q_cr_ml_min < real.Q_cr_ml_min < real.axisymmetric_Q_cr_ml_min
    # the level-1 flow rate is proportional to the pressure: the 38-element shell's ratio
    # 0.6470 (38 elements, validation/ovalised_convergence.csv) to the 24 elements' mesh error
    assert real.Q_cr_ml_min / real.axisymmetric_Q_cr_ml_min == pytest.approx(0.6470, rel=0.02)
    assert real.shape.shape[0] == 2 and not np.allclose(real.shape, axi.shape)
    # the 3-D surface at the snap (snap --vtu's -shell3d.vtu): the reference on the sphere of
    # radius R about (0, 0, -R), the ovalised state's rim out of round by many h (n = 2),
    # the fold's state round, and its phi = 0 section the threshold's meridian
    R, h = scene.shell.R, scene.shell.h
    for th in (real, axi):
        ref = th.surface.reference
        assert np.abs(np.linalg.norm(ref + [0.0, 0.0, R], axis=-1) - R).max() < 1e-12 * R
    rim = lambda th: np.hypot(*th.surface.deformed[-1, :, :2].T)  # noqa: E731
    assert np.ptp(rim(real)) > 2 * h and np.ptp(rim(axi)) < 1e-12 * R
    x, r = axi.shape
    assert np.abs(axi.surface.deformed[:, 0, 2] - x[:: 2]).max() < 1e-12 * R
    assert np.abs(axi.surface.deformed[:, 0, 0] - r[:: 2]).max() < 1e-12 * R

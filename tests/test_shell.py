"""Shell element and path following: exact identities, derivatives, equilibrium, benchmarks."""

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from skfsi import Shell
from skfsi.checks import ConvergenceError
from skfsi.shell import (
    CapModel,
    arc_length,
    default_elements,
    displacement_control,
    is_bistable,
    load_control,
    min_eigenvalue,
    shell_snap,
    snap,
)
from skfsi.shell.banded import dense
from skfsi.shell.element import FOLLOWER, TRACTION, VOLUME, assemble
from skfsi.shell.element import assemble as _assemble
from skfsi.theory import dp_b

DATA = Path(__file__).parent / "data"
NO = np.zeros((0, 0))  # no traction field


@pytest.fixture(scope="module")
def cap60():
    """theta = 60 deg, R/h = 50: the acceptance case, snapped once for several tests."""
    m = CapModel(theta=math.radians(60), h_over_R=0.02, elements=40)
    return m, snap(m, stability=True)


def test_undeformed_and_rigid_translation_are_stress_free():
    s = np.linspace(0.0, 1.0, 9)
    u = np.zeros(4 * len(s))
    E, f, _, _, _ = assemble(s, u, 0.5, 1e-4, FOLLOWER, False, NO, NO)
    assert E < 1e-30 and np.abs(f).max() < 1e-15
    u[0::4] = 0.37  # axial translation
    E, f, _, _, _ = assemble(s, u, 0.5, 1e-4, FOLLOWER, False, NO, NO)
    assert E < 1e-28 and np.abs(f).max() < 1e-14


def test_mirror_inversion_is_an_isometry():
    m = CapModel(theta=1.0, h_over_R=0.01, elements=32)
    q = m.mirrored()
    E = m.energy(q)
    # no stretching; bending k1 = k2 = -2: beta * g(-2, -2) * int sin = beta * 4 * 2 * (1+nu)...
    beta = 0.01**2 / 3
    exact = beta * ((1 - 0.5) * 8 + 0.5 * 16) * (1 - math.cos(1.0))
    assert E == pytest.approx(exact, rel=1e-6)


@pytest.mark.parametrize("kind", [FOLLOWER, VOLUME, TRACTION])
def test_residual_and_tangents_match_finite_differences(kind):
    s = np.array([0.0, 0.15, 0.4, 0.7, 1.1])
    n = 4 * len(s)
    rng = np.random.default_rng(1)
    u = 0.05 * rng.standard_normal(n)
    tn, tt = (rng.standard_normal((4, 4)) for _ in range(2)) if kind == TRACTION else (NO, NO)

    def assemble(s, u, nu, beta, kind, tangent):
        return _assemble(s, u, nu, beta, kind, tangent, tn, tt)

    E, f, g, K, Kg = assemble(s, u, 0.45, 2e-3, kind, True)
    eps = 1e-6
    fd_f, fd_K, fd_G = np.zeros(n), np.zeros((n, n)), np.zeros((n, n))
    for i in range(n):
        up, um = u.copy(), u.copy()
        up[i] += eps
        um[i] -= eps
        Ep, fp, gp, _, _ = assemble(s, up, 0.45, 2e-3, kind, False)
        Em, fm, gm, _, _ = assemble(s, um, 0.45, 2e-3, kind, False)
        fd_f[i] = (Ep - Em) / (2 * eps)
        fd_K[:, i] = (fp - fm) / (2 * eps)
        fd_G[:, i] = (gp - gm) / (2 * eps)
    assert np.abs(fd_f - f).max() < 1e-7 * np.abs(f).max()
    assert np.abs(fd_K - dense(K)).max() < 1e-7 * np.abs(dense(K)).max()
    assert np.abs(fd_G - dense(Kg)).max() < 1e-7 * np.abs(dense(Kg)).max()
    sym = dense(Kg)
    if kind == VOLUME:  # a potential has a symmetric Hessian ...
        assert np.abs(sym - sym.T).max() < 1e-14
    else:  # ... the follower load has not: it is not the gradient of anything here
        assert np.abs(sym - sym.T).max() > 1e-3


def test_global_equilibrium_pole_reaction(cap60):
    """The pole reaction balances the axial resultant pi r_rim^2 dp of the live pressure."""
    m, res = cap60
    for st in res.path.states[3::4] + [res.limit]:
        reaction = m.reactions(st.q, st.lam)
        r_rim = math.sin(m.theta) + st.q[-2]
        resultant = st.lam * m.load_scale * r_rim**2 / 2  # int phi phi' ds = r_rim^2 / 2
        assert reaction[0] == pytest.approx(-resultant, rel=1e-7)  # the rod pulls upstream
        free = np.setdiff1d(np.arange(m.ndof), m.fixed)
        assert np.abs(reaction[free]).max() < 1e-7 * abs(resultant)  # Newton's TOL


def test_load_control_cannot_pass_the_limit_point(cap60):
    m, res = cap60
    path = load_control(m, 0.95 * res.lam_s, steps=19)  # below: fine
    assert path.lam[-1] == pytest.approx(0.95 * res.lam_s)
    with pytest.raises(ConvergenceError) as exc:
        load_control(m, 1.05 * res.lam_s, steps=20)
    e = exc.value
    assert "load control" in e.where and "limit point" in str(e)
    assert e.load > res.lam_s and len(e.history) > 0


def test_arc_length_follows_the_displacement_controlled_path(cap60):
    m, res = cap60
    dc = res.path
    al = arc_length(m, dc.states[0], 0.02, 400, stop=lambda s: s.w > 0.6)
    for st in dc.states:
        if 0.05 < st.w < 0.6:
            assert np.interp(st.w, al.w, al.lam) == pytest.approx(st.lam, rel=2e-3)


def test_limit_point_is_where_stability_is_lost(cap60):
    m, res = cap60
    assert res.min_eig_before > 0  # the pre-buckling branch is stable
    eig = min_eigenvalue(m, res.limit.q, res.limit.lam)
    assert abs(eig) < 1e-3 * res.min_eig_before or abs(eig) < 1e-9
    # the refined maximum is higher than every path point
    assert res.lam_s >= res.path.lam.max()


def test_snapping_pressure_converges_in_the_elements():
    th, hr = math.radians(60), 0.02
    lam = [snap(CapModel(theta=th, h_over_R=hr, elements=n)).lam_s for n in (20, 40, 80)]
    e1, e2 = abs(lam[0] - lam[2]), abs(lam[1] - lam[2])
    assert e2 < 1e-5 * lam[2]  # 40 elements: 1e-5
    assert e1 / e2 > 10  # high order (observed ~ 4-5)
    n = default_elements(th, hr)
    assert abs(snap(CapModel(theta=th, h_over_R=hr, elements=n)).lam_s - lam[2]) < 1e-4 * lam[2]


def test_acceptance_case_numbers(cap60):
    """theta = 60 deg, R/h = 50, nu = 0.5: dp_s / (theta dp_b) and w_s (regression to 1e-4)."""
    _, res = cap60
    assert res.prefactor == pytest.approx(0.17656, rel=1e-4)
    assert 0.09 <= res.prefactor <= 0.25  # the paper's range
    assert res.w_s == pytest.approx(0.703, abs=5e-3)


def read_teng_rotter():
    with open(DATA / "clamped_cap_snap.csv") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    head, body = rows[0], rows[1:]
    return [dict(zip(head, map(float, r), strict=True)) for r in body]


@pytest.mark.parametrize("row", read_teng_rotter(), ids=lambda r: f"lambda={r['lambda']}")
def test_clamped_cap_against_teng_rotter(row):
    """Classical benchmark: clamped cap, pressure on the convex side, R/h = 100, nu = 0.3."""
    nu, h_over_R = 0.3, 0.01
    H_over_h = row["lambda"] ** 2 / (4 * math.sqrt(3 * (1 - nu**2)))
    theta = math.acos(1 - H_over_h * h_over_R)
    m = CapModel(theta=theta, h_over_R=h_over_R, nu=nu, elements=40, rim="clamped")
    lam = snap(m).lam_s
    tol = 0.02 if row["lambda"] != 5.5 else 0.03  # 5.5 sits on the steep jump
    assert lam == pytest.approx(row["teng_rotter_1989a"], rel=tol)


def test_volume_potential_is_not_the_pressure():
    """The SI's enclosed-volume potential adds a spurious rim force at a free rim."""
    m = CapModel(theta=math.radians(60), h_over_R=0.02, elements=24, load="volume")
    q = np.zeros(m.ndof)
    _, g_vol, _ = m.evaluate(q, 0.0, tangent=False)
    _, g_fol, _ = CapModel(theta=m.theta, h_over_R=0.02, elements=24).evaluate(q, 0.0, False)
    # interior dofs agree; at the rim the volume form adds (1/3)(phi psi dphi - phi^2 dpsi)
    assert np.abs(g_vol[4:-4] - g_fol[4:-4]).max() < 1e-10 * np.abs(g_fol).max()
    rim_r, rim_x = math.sin(m.theta), math.cos(m.theta) - 1
    assert g_vol[-4] - g_fol[-4] == pytest.approx(-m.load_scale * rim_r**2 / 3, rel=1e-10)
    assert g_vol[-2] - g_fol[-2] == pytest.approx(m.load_scale * rim_r * rim_x / 3, rel=1e-10)
    # the axial resultant (the value dofs' sum, by partition of unity) is a third of
    # the pressure's: int phi phi' ds - phi_rim^2 / 3 = phi_rim^2 (1/2 - 1/3)
    gv = assemble(m.s, q, 0.5, 1e-4, VOLUME, False, NO, NO)[2]
    gf = assemble(m.s, q, 0.5, 1e-4, FOLLOWER, False, NO, NO)[2]
    assert gf[0::4].sum() == pytest.approx(rim_r**2 / 2, rel=1e-10)
    assert gv[0::4].sum() == pytest.approx(rim_r**2 / 6, rel=1e-10)
    with pytest.raises(ConvergenceError, match="does not snap"):
        snap(m)


def test_bistability():
    m = CapModel(theta=math.radians(60), h_over_R=0.02, elements=40)
    ok, st = is_bistable(m)
    assert ok and st.w == pytest.approx(1.0, abs=0.03)  # close to the mirror image, w = 1
    shallow = CapModel(theta=2.5 * math.sqrt(0.01), h_over_R=0.01, elements=40)
    assert not is_bistable(shallow)[0]


def test_rod_clamp_changes_dp_s_by_a_few_percent():
    """The paper: clamping the pole region up to theta/20 changes dp_s by up to 3 %."""
    th, hr = math.radians(45), 0.02
    lam0 = snap(CapModel(theta=th, h_over_R=hr, elements=40)).lam_s
    for frac in (40, 20):
        lam1 = snap(CapModel(theta=th, h_over_R=hr, s_c=th / frac, elements=40)).lam_s
        assert 1e-4 < abs(lam1 - lam0) / lam0 < 0.03


def test_shell_snap_in_si_units():
    sh = Shell(R=0.015, h=0.3e-3, theta=math.radians(60), E=1.1e6, nu=0.5)
    r = shell_snap(sh, elements=40)
    assert r.dp_s == pytest.approx(r.snapping.lam_s * dp_b(1.1e6, 0.3e-3, 0.015, 0.5), rel=1e-12)
    assert r.dp_s_over_E == pytest.approx(r.dp_s / 1.1e6, rel=1e-12)
    assert r.w_s == pytest.approx(r.w_s_over_R * 0.015, rel=1e-12)
    assert r.bistable is True
    # the cap jumps to the inverted branch: its rim beyond the mirror position's ~1 R
    assert r.w_snapped_over_R > r.w_s_over_R and r.w_snapped_over_R > 1.0


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        (dict(theta=0.0), "theta"),
        (dict(theta=3.5), "theta"),
        (dict(h_over_R=0.5), "h/R"),
        (dict(h_over_R=1e-7), "h/R"),
        (dict(nu=0.6), "nu"),
        (dict(s_c=1.0), "s_c"),
        (dict(elements=3), "elements"),
        (dict(elements=2.5), "elements"),
        (dict(rim="hinged"), "rim"),
        (dict(load="dead"), "load"),
    ],
)
def test_bad_model_input(kw, name):
    p = dict(theta=1.0, h_over_R=0.02)
    p.update(kw)
    with pytest.raises(ValueError, match=rf"^{name} "):
        CapModel(**p)


def test_displacement_control_reports_folds(cap60):
    """Past the maximum the rim displacement folds back: w-control stops and says so."""
    m, _ = cap60
    path, done = displacement_control(m, 2 * (1 - math.cos(m.theta)), 24)
    assert not done and 0.7 < path.w[-1] < 0.8


def test_under_resolved_mesh_warns():
    from skfsi import SkfsiWarning

    with pytest.warns(SkfsiWarning, match="bending length"):
        CapModel(theta=math.radians(60), h_over_R=0.001, elements=48)


def test_traction_field_reproduces_the_uniform_pressure():
    m = CapModel(theta=math.radians(60), h_over_R=0.02, elements=40)
    ones = np.ones((40, 4))
    mt = CapModel(
        theta=m.theta, h_over_R=0.02, elements=40, load="traction", traction=(-ones, 0 * ones)
    )
    q = 0.02 * np.random.default_rng(3).standard_normal(m.ndof)
    for a, b in zip(m.evaluate(q, 0.1), mt.evaluate(q, 0.1), strict=True):
        assert np.abs(a - b).max() < 1e-14
    assert snap(mt).lam_s == pytest.approx(snap(m).lam_s, rel=1e-12)


def test_shear_traction_balances_the_pole_reaction():
    """A tangential traction alone: the pole carries its axial resultant 2 pi int t_x r dA."""
    m0 = CapModel(theta=math.radians(45), h_over_R=0.02, elements=32)
    tt = 0.5 * np.sin(m0.gauss_s)  # towards the rim
    m = CapModel(
        theta=m0.theta,
        h_over_R=0.02,
        elements=32,
        load="traction",
        traction=(np.zeros_like(tt), tt),
    )
    path = load_control(m, 0.05, steps=5)
    st = path.states[-1]
    reaction = m.reactions(st.q, st.lam)[0]
    # axial resultant per unit c_p: int phi tt psi' ds on the deformed shape
    from skfsi.shell.element import GAUSS_W, GAUSS_X, hermite

    u = m.to_u(st.q)
    total = 0.0
    for e in range(m.elements):
        L = m.s[e + 1] - m.s[e]
        ue = u[4 * e : 4 * e + 8]
        for k in range(GAUSS_X.size):
            N, D, _ = hermite(GAUSS_X[k], L)
            sg = m.gauss_s[e, k]
            phi = math.sin(sg) + N @ ue[[2, 3, 6, 7]]
            dpsi = -math.sin(sg) + D @ ue[[0, 1, 4, 5]]
            total += phi * tt[e, k] * dpsi * GAUSS_W[k] * L
    assert reaction == pytest.approx(-st.lam * m.load_scale * total, rel=1e-7)


def test_traction_input_is_checked():
    with pytest.raises(ValueError, match="traction must be a pair"):
        CapModel(theta=1.0, h_over_R=0.02, elements=32, load="traction")
    with pytest.raises(ValueError, match="traction must be a pair"):
        CapModel(
            theta=1.0,
            h_over_R=0.02,
            elements=32,
            load="traction",
            traction=(np.zeros((31, 4)), np.zeros((31, 4))),
        )


def test_an_early_wrinkle_is_flagged():
    """A hemisphere with a rod of s_c = theta/20: the first maximum is a shallow wrinkle."""
    from skfsi import SkfsiWarning

    sh = Shell(R=0.015, h=0.3e-3, theta=math.pi / 2, E=1.1e6, s_c=math.pi / 40)
    with pytest.warns(SkfsiWarning, match="wrinkle"):
        r = shell_snap(sh, bistability=False)
    assert r.prefactor < 0.05

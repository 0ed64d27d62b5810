"""Shell element and path following: exact identities, derivatives, equilibrium, benchmarks."""

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from skfsi import Shell
from skfsi.checks import ConvergenceError
from skfsi.numerics import continuation
from skfsi.numerics.algebra import DENSE
from skfsi.numerics.continuation import State, limit_points
from skfsi.numerics.roots import hermite_extremum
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
from skfsi.shell.banded import BW, dense
from skfsi.shell.element import FOLLOWER, TRACTION, VOLUME, assemble
from skfsi.shell.element import assemble as _assemble
from skfsi.shell.snapping import WRINKLE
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
    # round-off: strains of a few eps (sin^2 + cos^2 - 1), so E ~ eps^2 and f ~ eps times
    # an O(1) stiffness (measured 1e-33, 1e-16; translated 6e-32, 1.4e-15); a stress in
    # these states would be O(1e-2) at least
    assert E < 1e-30 and np.abs(f).max() < 1e-13
    u[0::4] = 0.37  # axial translation
    E, f, _, _, _ = assemble(s, u, 0.5, 1e-4, FOLLOWER, False, NO, NO)
    assert E < 1e-28 and np.abs(f).max() < 1e-13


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
        # round-off relative to the entries (measured 2e-17)
        assert np.abs(sym - sym.T).max() < 1e-13 * np.abs(sym).max()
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
    """theta = 60 deg, R/h = 50, nu = 0.5: dp_s / (theta dp_b) and w_s (regression to 1e-4).

    The limit point is refined to ~1e-8 in w, far below 1e-4, so the tolerance tests the
    path following (which maximum, how refined), not the machine. The discretisation
    error is larger for w_s than for dp_s (the maximum is flat): 40 elements give
    w_s = 0.70256, 160 give 0.70316; dp_s agrees to 1e-6.
    """
    _, res = cap60
    assert res.prefactor == pytest.approx(0.17656, rel=1e-4)
    assert 0.09 <= res.prefactor <= 0.25  # the paper's range
    assert res.w_s == pytest.approx(0.702564, rel=1e-4)
    assert res.warnings == ()
    # the snap: a large drop after the maximum (followed until it exceeds WRINKLE)
    assert res.first.kind == "maximum" and res.drop > WRINKLE * res.lam_s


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


def test_displacement_control_from_a_state_towards_w_zero():
    # the step bound is 2 |w_end - w_start| / steps: towards w_end = 0 from the inverted
    # state it used to be 0 (2 |w_end| / steps), and the path stopped after one step
    m = CapModel(theta=math.radians(60), h_over_R=0.02, elements=40)
    inv = is_bistable(m)[1]
    path, _ = displacement_control(m, 0.0, 20, start=inv)
    w = path.w
    assert len(w) > 5 and np.all(np.diff(w) < 0)
    assert w[-1] < 0.5 * inv.w  # the inverted branch followed back by more than half
    assert np.all(np.abs(np.diff(w)) <= 2 * inv.w / 20 * (1 + 1e-12))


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
        # the same integrals by two code paths: round-off relative to the entries (up to 5e4)
        assert np.abs(a - b).max() < 1e-12 * max(1.0, np.abs(a).max())
    # equal assemblies up to round-off; Newton (error ~TOL^2) and the limit refinement
    # (tol 1e-10 in the path parameter, lam error ~tol^2) cannot amplify that to 1e-9
    assert snap(mt).lam_s == pytest.approx(snap(m).lam_s, rel=1e-9)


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


def test_thirty_degree_cap_reports_its_wrinkle_not_a_later_maximum():
    """theta = 30 deg, R/h = 20 (not bistable): a shallow wrinkle at half the rim's travel.

    The reference is the path followed in 40x smaller steps; its limit points are refined
    to ~1e-8 in w, so coarse and fine step counts must agree far below 1e-4.
    """
    th, hr = math.radians(30), 0.05
    m = CapModel(theta=th, h_over_R=hr, elements=default_elements(th, hr))
    travel = 2 * (1 - math.cos(th))  # the rim's travel to full inversion
    fine, done = displacement_control(m, travel, 480)
    assert done
    ref = limit_points(m, fine)
    assert [st.method for _, st in ref] == ["maximum", "minimum"]  # one wrinkle, no snap
    lam_ref, w_ref = ref[0][1].lam, ref[0][1].w
    assert w_ref / travel == pytest.approx(0.5, abs=0.02)
    assert lam_ref / th == pytest.approx(0.188, abs=0.002)
    for steps in (12, 48):
        res = snap(m, steps=steps)
        assert res.lam_s == pytest.approx(lam_ref, rel=1e-6)
        assert res.w_s == pytest.approx(w_ref, rel=1e-4)
        assert [lp.kind for lp in res.limit_points] == ["maximum", "minimum"]
        assert res.first.complete and 0 < res.drop < 1e-3 * res.lam_s
        assert res.drop == pytest.approx(ref[0][1].lam - ref[1][1].lam, rel=1e-3)
        assert len(res.warnings) == 1 and "wrinkle" in res.warnings[0]


def test_shell_snap_re_emits_the_warnings_of_snap():
    from skfsi import SkfsiWarning

    with pytest.warns(SkfsiWarning):  # not bistable (the scene says so)
        sh = Shell(R=0.015, h=0.75e-3, theta=math.radians(30), E=1.1e6)
    with pytest.warns(SkfsiWarning, match="shallow wrinkle") as rec:
        r = shell_snap(sh, bistability=False)
    assert [str(w.message) for w in rec if "wrinkle" in str(w.message)] == list(r.warnings)
    assert r.warnings == r.snapping.warnings and r.prefactor < 0.2


def test_a_cap_without_load_maximum_does_not_snap():
    """theta = 5 deg: the load rises up to full inversion. snap and shell_snap both refuse."""
    m = CapModel(theta=math.radians(5), h_over_R=0.02, elements=32)
    with pytest.raises(ConvergenceError, match="no load maximum .* does not snap"):
        snap(m)
    with pytest.warns(Warning):
        sh = Shell(R=0.015, h=0.3e-3, theta=math.radians(5), E=1.1e6)
    with pytest.raises(ConvergenceError, match="no load maximum"):
        shell_snap(sh)


class Wrinkle:
    """A one-dof :class:`~skfsi.numerics.continuation.Problem`: ``lam = f(w)`` with a wrinkle.

    ``f`` is a cubic about ``x0`` with a maximum and a minimum ``2 sqrt(-c / 3)`` apart
    and a drop of ``(4/3) (-c)^1.5 / sqrt(3)`` (2.4e-5 for c = -1e-3) between them.
    """

    ndof, control_dof, load_sign, free = 1, 0, 1.0, np.array([0])
    algebra = DENSE  # the continuation asks the problem for its storage: here dense

    def __init__(self, c=-1e-3, x0=0.5):
        self.c, self.x0 = c, x0

    def f(self, x):
        def g(x):
            return (x - self.x0) ** 3 + self.c * (x - self.x0)

        return g(x) - g(0.0)

    def evaluate(self, q, lam, tangent=True):
        K = None
        if tangent:
            K = np.array([[3 * (q[0] - self.x0) ** 2 + self.c]])
        return np.array([self.f(q[0]) - lam]), np.array([1.0]), K

    def solve(self, K, b):
        with np.errstate(divide="ignore", invalid="ignore"):
            return b / K[0, 0]

    def w(self, q):
        return float(q[0])

    def check_physical(self, q, where, lam):
        pass

    def energy(self, q):
        raise NotImplementedError

    def mirrored(self):
        raise NotImplementedError


@pytest.mark.parametrize("method", ["displacement", "arc length"])
def test_a_step_straddling_a_tiny_wrinkle_is_caught(method, monkeypatch):
    """Both ends of a step climb, the Hermite interpolant between them does not: bisect.

    With the bisection disabled (WRINKLE_STEP = inf) the same steps jump the wrinkle
    unseen, which shows that the test exercises it.
    """
    p = Wrinkle()
    xm = p.x0 - math.sqrt(-p.c / 3)

    def run():
        if method == "displacement":
            return displacement_control(p, 1.0, 4)[0]
        start = State(np.zeros(1), 0.0, 0.0)
        return arc_length(p, start, 0.3, 20, stop=lambda s: s.w > 1.0)

    found = limit_points(p, run())
    assert [st.method for _, st in found] == ["maximum", "minimum"]
    assert found[0][1].w == pytest.approx(xm, abs=1e-8)
    assert found[0][1].lam == pytest.approx(p.f(xm), abs=1e-12)
    assert found[1][1].w == pytest.approx(2 * p.x0 - xm, abs=1e-8)
    monkeypatch.setattr(continuation, "WRINKLE_STEP", math.inf)
    assert limit_points(p, run()) == []


def test_hermite_extremum():
    # the interpolant of a cubic is the cubic: x^3 - x on [0, 1] has its minimum at 1/sqrt(3)
    assert hermite_extremum(0.0, 0.0, -1.0, 2.0, 1.0) == pytest.approx(1 / math.sqrt(3))
    assert hermite_extremum(0.0, 1.0, 1.0, 1.0, 1.0) is None  # a straight line
    assert hermite_extremum(0.0, 2.0, 1.0, 3.0, 1.0) is None  # x^2 + x


def test_results_print_short_and_give_scalars(cap60):
    import json

    _, res = cap60
    for text in (repr(res), repr(res.first)):
        assert "\n" not in text and len(text) < 200 and "array" not in text
    json.dumps(res.as_dict())  # scalars only
    sh = Shell(R=0.015, h=0.3e-3, theta=math.radians(60), E=1.1e6, nu=0.5)
    r = shell_snap(sh, elements=40)
    assert len(repr(r)) < 200 and "\n" not in repr(r)
    d = r.as_dict()
    json.dumps(d)
    assert d["prefactor"] == r.prefactor and d["warnings"] == []


def test_banded_helpers_agree_with_dense_algebra():
    from skfsi.shell import banded

    n = 30
    rng = np.random.default_rng(5)
    A = rng.standard_normal((n, n))
    A[np.abs(np.subtract.outer(np.arange(n), np.arange(n))) > BW] = 0.0
    K = np.zeros((2 * BW + 1, n))
    banded.set_dense(K, A)
    assert np.array_equal(banded.dense(K), A)
    assert np.array_equal(banded.dense(K, 20, 28), A[20:28, 20:28])
    assert np.array_equal(banded.col(K, 3), A[:, 3])
    cols, vals = banded.row(K, 12)
    assert np.array_equal(vals, A[12, cols])
    P = banded.dense(banded.pin(K, 9))
    assert P[9, 9] == 1.0 and np.count_nonzero(P[9]) == 1 and np.count_nonzero(P[:, 9]) == 1
    b = rng.standard_normal((n, 2))
    # LU with partial pivoting: backward stable, residual ~ cond * eps
    x = banded.solve(K, b)
    assert np.abs(A @ x - b).max() < 1e-10 * np.abs(A).max() * np.abs(x).max()
    S = A + A.T
    for shift in (-1.0, 1.0):  # just below and above the smallest eigenvalue
        Ss = S + (shift - np.linalg.eigvalsh(S)[0]) * np.eye(n)
        banded.set_dense(K, Ss)
        assert banded.is_positive_definite(K) is (shift > 0)


def test_hermite_values_is_the_kernels_basis():
    """The numpy basis (the model's interpolation and shape) and the kernel's (the
    assembly) are two copies of the same expressions: equal to the bit."""
    from skfsi.shell.element import hermite, hermite_values

    rng = np.random.default_rng(7)
    xi, L = rng.random(50), 0.01 + rng.random(50)
    N, D, D2 = hermite_values(xi, L)
    for k in range(xi.size):
        n, d, d2 = hermite(xi[k], L[k])
        assert np.array_equal(N[k], n) and np.array_equal(D[k], d) and np.array_equal(D2[k], d2)

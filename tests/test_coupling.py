"""Two-way coupling: the interface transfer, the accelerations, the threshold per level."""

import json
import math

import numpy as np
import pytest

from skfsi import fig1c_scene
from skfsi.coupling import (
    IQNILS,
    Aitken,
    Constant,
    CoupledCap,
    CouplingError,
    CouplingOptions,
    material_coordinates,
    meridian,
    predict_threshold,
    ramp_threshold,
    traction_from_forces,
)
from skfsi.shell import CapModel


@pytest.fixture(scope="module")
def deformed():
    """A 40 deg cap and a smooth, finite deformation of it (not an equilibrium)."""
    m = CapModel(theta=math.radians(40), h_over_R=0.02, elements=24)
    rng = np.random.default_rng(1)
    q = (
        0.02
        * rng.standard_normal(m.ndof)
        * np.repeat([1.0, 0.3, 1.0, 0.3], m.elements + 1)[
            np.argsort(np.tile(np.arange(4), m.elements + 1), kind="stable")
        ]
    )
    q[m.fixed] = 0.0
    return m, q


def test_position_and_frame_are_the_deformed_geometry(deformed):
    m, q = deformed
    s = np.linspace(0.0, m.theta, 301)
    x, r = m.position(q, s)
    # at the nodes the Hermite field is the nodal value
    u = q.reshape(-1, 4)
    xn, rn = m.position(q, m.s)
    assert np.allclose(xn, np.cos(m.s) - 1 + u[:, 0], atol=1e-14)
    assert np.allclose(rn, np.sin(m.s) + u[:, 2], atol=1e-14)
    # the tangent is dX/ds / |dX/ds|: central differences with step 1e-6 (truncation
    # ~1e-12 times the third derivative, round-off ~1e-10)
    s0, ds = s[1:-1], 1e-6
    n, t, J = m.frame(q, s0)
    dX = (m.position(q, s0 + ds) - m.position(q, s0 - ds)) / (2 * ds)
    assert np.allclose(t * J, dX, atol=1e-7)
    assert np.allclose((n * t).sum(axis=0), 0.0, atol=1e-14)
    assert np.allclose(np.hypot(*n), 1.0, atol=1e-14)
    # undeformed: n points to the sphere's centre (upstream), J = 1
    n0, _, J0 = m.frame(np.zeros(m.ndof), s)
    assert np.allclose(n0, -np.vstack([np.cos(s), np.sin(s)]), atol=1e-14)
    assert np.allclose(J0, 1.0, atol=1e-14)


def test_transfer_reproduces_the_consistent_load_vector(deformed):
    """The kernel's load vector of the handed-over traction is sum_j F_j N_k(s_j) exactly."""
    m, q = deformed
    rng = np.random.default_rng(2)
    s_pts = np.sort(rng.uniform(0.0, m.theta, 400))
    F = rng.standard_normal((2, 400))
    T = traction_from_forces(m, q, s_pts, F, scale=1.0)
    g = m._assemble(q, False, T)[2]
    e, N, _ = m.interpolation(s_pts)
    expect = np.zeros(m.ndof)
    for c in range(2):  # dofs per node: (u_x, u_x', u_r, u_r')
        for k in range(4):
            node, slope = divmod(k, 2)
            np.add.at(expect, 4 * (e + node) + 2 * c + slope, F[c] * N[:, k])
    # an identity up to round-off of the dense projection (condition ~1e6 at most)
    assert np.abs(g - expect).max() < 1e-9 * np.abs(expect).max()


def test_transfer_of_a_uniform_pressure_recovers_it():
    """Point forces of a unit pressure on the concave side come back as tn = -1, tt = 0."""
    m = CapModel(theta=math.radians(60), h_over_R=0.02, elements=32)
    # a fine midpoint rule of p n dA / (2 pi): force -n r ds on the undeformed cap
    edges = np.linspace(0.0, m.theta, 20001)
    s = 0.5 * (edges[1:] + edges[:-1])
    ds = np.diff(edges)
    F = np.vstack([np.cos(s), np.sin(s)]) * np.sin(s) * ds  # -n = (cos s, sin s)
    T = traction_from_forces(m, np.zeros(m.ndof), s, F, scale=1.0)
    # midpoint rule against the shape functions: error ~ (ds / L)^2 ~ 3e-5 on the
    # smallest (rim) elements, L ~ 0.01
    assert np.allclose(T.tn, -1.0, atol=1e-4) and np.allclose(T.tt, 0.0, atol=1e-4)


def test_flow_force_reaches_the_shell_conserved():
    """The axial force on the shell equals the flow's drag on the same shape (round-off)."""
    scene = fig1c_scene()
    m = CapModel.from_shell(scene.shell)
    p = CoupledCap(m, scene.scales.R_over_Rc, CouplingOptions())
    q = np.zeros(m.ndof)
    T = p.unit_traction(q)
    g = m._assemble(q, False, T)[2]
    sol = p._solver.solve()
    # shell load per unit lam, axial value dofs summed, back in the flow's units
    axial = g[0::4].sum() / p.force_scale * 2 * math.pi
    assert axial == pytest.approx(sol.drag, rel=1e-9)
    curve, s_v = meridian(m, q, p.length_scale)
    s_nodes = material_coordinates(curve, s_v, sol.nodes)
    assert s_nodes.min() >= 0 and s_nodes.max() == pytest.approx(m.theta, abs=1e-12)


def test_material_coordinates_on_a_curled_curve_are_exact():
    """A 120 deg circular arc (r falls towards the rim) with non-uniform material
    coordinates: vertices and points along the chords get theirs to round-off."""
    from skfsi.geometry import polyline

    u = np.linspace(0.0, 1.0, 61)
    phi = math.radians(120.0) * u**1.5  # the vertices' colatitudes
    curve = polyline(np.column_stack([0.5 * (np.cos(phi) - 1), 0.5 * np.sin(phi)]))
    s_v = 2.0 * u + 0.3 * u**2  # any increasing material coordinate
    rng = np.random.default_rng(3)
    k = rng.integers(0, 60, 200)
    t = rng.random(200)
    pts = curve.points
    nodes = (pts[k] + t[:, None] * (pts[k + 1] - pts[k])).T
    expected = s_v[k] + t * (s_v[k + 1] - s_v[k])
    assert np.allclose(material_coordinates(curve, s_v, nodes), expected, atol=1e-12)
    assert np.allclose(material_coordinates(curve, s_v, pts.T), s_v, atol=1e-12)
    beyond = phi > math.pi / 2  # where r decreases: r alone cannot tell the points apart
    assert beyond.sum() > 10


@pytest.mark.filterwarnings("ignore:Re = .* exceeds 2")
# the coarse size-2 mesh, moved by the passes, drops to ~6 deg: the warning is expected
# here (the default mesh's threshold above is the reference it is compared with)
@pytest.mark.filterwarnings("ignore:the flow mesh reached a smallest angle")
@pytest.mark.filterwarnings("ignore:elements = 16 resolves the bending length")  # coarse on purpose
def test_hemisphere_gets_a_level2_threshold_below_level1():
    """theta = 90 deg (delta = 0.7, R/h = 33): the rim curls in as the shell inverts
    (w/R ~ 1.3-1.6), which the flow mesher used to refuse. On a coarse setting (flow mesh
    size 2, 16 shell elements, tolerances 1e-3; 3 s) the level-2 threshold is 0.2988,
    within 1 % of the default settings' 0.2967 (validation/fig4.py) and 16 % below
    level 1's 0.3549, as pressure coupling lowers it for every shell at delta >= 0.7."""
    from skfsi.mesh import GradedSpec
    from skfsi.sweep.grid import scene_from_si

    R = 0.015
    si = dict(R=R, h=R / 33.0, theta=math.pi / 2, E=1.1e6, nu=0.5, s_c=0.0, Rc=R / 0.7,
              mu=1.0, rho=970.0, Umax=0.001, Ri=None, length=None)  # fmt: skip
    scene = scene_from_si(si)
    options = CouplingOptions(mesh=GradedSpec(size=2.0), tol=1e-3, lam_rtol=1e-3)
    r2 = predict_threshold(scene, 2, options=options, elements=16)
    r1 = predict_threshold(scene, 1)
    assert r2.w_cr_over_R > 1.4  # well into the curled shapes
    assert r2.cauchy_cr == pytest.approx(0.2967, rel=0.02)
    assert r2.cauchy_cr < 0.9 * r1.cauchy_cr


def _linear_map(rho: float):
    """H(x) = A x + b with the spectral radius of A equal to ``rho`` (x* = 1)."""
    rng = np.random.default_rng(3)
    Q, _ = np.linalg.qr(rng.standard_normal((20, 20)))
    A = Q @ np.diag(np.linspace(-rho, 0.3 * rho, 20)) @ Q.T
    b = np.ones(20) - A @ np.ones(20)
    return lambda x: A @ x + b


@pytest.mark.parametrize(
    ("scheme", "converges"),
    [(Constant(1.0), False), (Aitken(0.5), True), (IQNILS(0.1), True)],
)
def test_unrelaxed_staggering_diverges_where_acceleration_converges(scheme, converges):
    """A fixed point whose map has spectral radius 1.5: plain staggering must fail."""
    H = _linear_map(1.5)
    x = np.zeros(20)
    scheme.start()
    for _ in range(60):
        Hx = H(x)
        if np.linalg.norm(Hx - x) < 1e-10:
            break
        x = scheme.update(x, Hx)
    assert bool(np.linalg.norm(x - 1.0) < 1e-8) is converges


def test_iqn_ils_filter_keeps_the_newest_column():
    acc = IQNILS(omega0=0.5, filter=0.5)
    acc.start()
    x = np.zeros(4)
    for k in range(4):  # collinear residual differences: the filter must prune
        Hx = np.array([1.0, 2.0, 3.0, 4.0]) * (k + 1)
        x = acc.update(x, Hx)
    assert 1 <= len(acc._V) <= 2


@pytest.fixture(scope="module")
def fig1c_levels():
    scene = fig1c_scene()
    return scene, {lv: predict_threshold(scene, lv) for lv in (0, 1, 2, 3)}


def test_fig1c_thresholds_per_level(fig1c_levels):
    """Levels 0-3 for the paper's Fig. 1c shell, against skfsi's converged references.

    References (validation/coupling_convergence.py): level 2 118.05, level 3 111.68 mL/min,
    the values on flow meshes refined twice; the default mesh is within 1.5e-4 of them,
    the shell's elements (x2) and the tolerances (100x) change them by < 3e-5, so 2e-3
    bounds the error on any machine. Level 1 is the shell under the disk's FE pressure
    (134.37 mL/min: the shell's dp_s to 1e-5, Gamma_FE to 2e-6); level 0 the closed form
    with c = 0.20 (148.9 mL/min, exact arithmetic).
    """
    _, r = fig1c_levels
    assert r[0].Q_cr_ml_min == pytest.approx(148.89, rel=1e-4)
    assert r[1].Q_cr_ml_min == pytest.approx(134.37, rel=2e-3)
    assert r[2].Q_cr_ml_min == pytest.approx(118.05, rel=2e-3)
    assert r[3].Q_cr_ml_min == pytest.approx(111.68, rel=2e-3)
    # the shear pushes the shell too: level 3 snaps earlier than level 2
    assert r[3].Q_cr_ml_min < r[2].Q_cr_ml_min < r[1].Q_cr_ml_min < r[0].Q_cr_ml_min
    for lv in (2, 3):
        res = r[lv]
        assert res.iterations <= 30  # flow solves: warm starts and quasi-Newton at work
        # each state converged: its last residual below tol, or (a state after the
        # first) the contraction's bound on its traction's error below tol / 10
        for h in res.history:
            bound = h["error_bound"]
            assert h["residuals"][-1] < 1e-4 if bound is None else bound < 1e-5
        assert sum(h["error_bound"] is None for h in res.history) >= 1
        # the threshold is the maximum of the coupled path
        assert res.Umax_cr == pytest.approx(res.path_Umax.max(), rel=1e-12)
        assert res.cauchy_cr == pytest.approx(
            res.Umax_cr * fig1c_scene().scales.cauchy_per_umax, rel=1e-12
        )


def test_ramp_and_bisection_bracket_the_path_following_threshold(fig1c_levels):
    """The paper's protocol agrees with the limit point (and a ramp alone overshoots)."""
    scene, r = fig1c_levels
    S = scene.scales
    lam_cr = r[3].Umax_cr * S.lam_per_umax
    m = CapModel.from_shell(scene.shell)
    opts = CouplingOptions(acceleration="iqn-ils", omega=0.5, tol=1e-6, max_iter=60)
    ramp = ramp_threshold(m, S.R_over_Rc, lam_step=0.3 * lam_cr, bisections=4, options=opts)
    # bracket width 0.3 / 2^4 ~ 2 %, plus the coupling tolerance
    assert ramp.lam_stable <= lam_cr * (1 + 1e-3)
    assert ramp.lam_snapped >= lam_cr * (1 - 1e-3)
    assert ramp.overshoot > lam_cr  # the ramp's own level is past the threshold
    assert ramp.flow_solves > r[3].iterations  # and the protocol costs more


def test_threshold_results_are_complete_and_json_ready(fig1c_levels):
    import pickle

    _, r = fig1c_levels
    for res in r.values():
        d = res.as_dict()
        for key in ("level", "Q_cr_ml_min", "cauchy_cr", "Umax_cr", "w_cr_over_R", "seconds"):
            assert key in d
        json.dumps(d, allow_nan=False)
        assert pickle.loads(pickle.dumps(res)).Q_cr == res.Q_cr
    assert r[0].w_cr_over_R is None and r[3].w_cr_over_R > 0


def test_bad_levels_and_shapes_are_refused():
    scene = fig1c_scene()
    with pytest.raises(ValueError, match="^level "):
        predict_threshold(scene, 7)
    with pytest.raises(ValueError, match="^scene "):
        predict_threshold("x", 1)
    with pytest.raises(ValueError, match="^acceleration "):
        CouplingOptions(acceleration="magic")


def test_a_shell_touching_the_wall_is_reported():
    """The flow cannot mesh a shape that reaches the tube wall: a named error, not a hang."""
    scene = fig1c_scene()
    m = CapModel.from_shell(scene.shell)
    p = CoupledCap(m, scene.scales.R_over_Rc, CouplingOptions())
    p.unit_traction(np.zeros(m.ndof))
    q = np.zeros(m.ndof)
    q[2::4] = np.sin(m.s) * 1.2  # r grows by 120 %: the rim passes r = Rc
    with pytest.raises(CouplingError, match="not admissible"):
        p.unit_traction(q)


def test_snap_command(tmp_path, capsys):
    from skfsi.cli import main

    png = tmp_path / "snap.png"
    assert main(["snap", "--json", "--level", "0", "1", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["levels"]) == {"0", "1"}
    for key in ("Q_cr_ml_min", "cauchy_cr", "Umax_cr", "w_cr_over_R", "seconds", "iterations"):
        assert key in out["levels"]["1"]
    assert png.stat().st_size > 10_000
    assert main(["snap", "--level", "7"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--level" in err[0]
    assert main(["snap", "--theta-deg", "200"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "theta" in err[0]


def test_cheapest_level_follows_the_measured_deviations():
    from skfsi.coupling import cheapest_level

    scene = fig1c_scene()  # theta = 30 deg: between the grid's 25 and 35 deg
    assert cheapest_level(scene, 0.01) == (3, 0.0)
    level, bound = cheapest_level(scene, 0.3)
    # level 2 deviates by at most 15 % at 35 deg, delta <= 0.7 (validation/fig4.py)
    assert level == 2 and 0.1 < bound <= 0.3
    assert cheapest_level(scene, 10.0)[0] == 0
    with pytest.raises(ValueError, match="^within "):
        cheapest_level(scene, -1)


@pytest.mark.parametrize("w_star", [1.2, 1.0, 0.72, 0.6, 0.45])
def test_threshold_search_finds_a_maximum_on_either_side_of_the_guess(monkeypatch, w_star):
    """The march and the parabola on a model path lam = 1 - (w - w*)^2, w1 = 1.

    Whatever side of the one-way guess the maximum lies, the search must bracket it
    strictly and refine it to lam_rtol (a coarse march point is not a maximum).
    """
    import types

    import skfsi.coupling.coupled as C

    class Model:
        def __init__(self, *args):
            self.flow_solves = self.remeshes = 0
            self.min_angle_deg, self.flow_seconds = 30.0, 0.0

        def unit_traction(self, q, lam):
            return None

        def solve_at(self, w, q, lam, T, trust_contraction=False):
            return C.CoupledState(w, 1.0 - (w - w_star) ** 2, np.zeros(2), None, 1)

    rest = types.SimpleNamespace(w=0.0, lam=0.0, q=np.zeros(2), dq_dw=None, slope=math.nan)
    one_way = types.SimpleNamespace(w_s=1.0, lam_s=1.0, path=types.SimpleNamespace(states=[rest]))
    monkeypatch.setattr(C, "CoupledCap", Model)
    monkeypatch.setattr(C, "snap", lambda model: one_way)
    monkeypatch.setattr(C, "_guess", lambda path, w: (None, None, np.zeros(2)))
    monkeypatch.setattr(C, "meridian", None)
    model = types.SimpleNamespace(ndof=2, gauss_s=np.zeros((1, 1)), loaded=lambda T: None)
    res = C.coupled_threshold(model, 1.0, CouplingOptions(lam_rtol=1e-8, search="march"))
    assert res.lam == pytest.approx(1.0, abs=1e-7)  # the parabola is exact here
    assert res.w == pytest.approx(w_star, abs=1e-3)


def test_the_surrogate_search_finds_the_marched_maximum_in_fewer_flow_solves():
    """Fig. 1c, level 2: the surrogate search (the default) lands on the march's maximum
    to the coupling's own tolerance (tol = 1e-4 on the traction; they differ by 4e-5),
    in 5 flow solves (the rest on a coarser mesh, then 2 + 1 + 1: the second state ended
    by the contraction's bound) where the march takes 10."""
    scene = fig1c_scene()
    marched = predict_threshold(scene, 2, options=CouplingOptions(search="march"))
    surrogate = predict_threshold(scene, 2)
    assert surrogate.Q_cr_ml_min == pytest.approx(marched.Q_cr_ml_min, rel=1e-4)
    assert surrogate.iterations <= 5 < marched.iterations
    with pytest.raises(ValueError, match="search = 'newton' is not one of"):
        CouplingOptions(search="newton")


def test_a_fixed_point_trusting_its_contraction_stops_within_its_bound():
    """The map T -> T* + c (T - T*) (c = 1e-3, a contraction like the coupled one's under
    rim-displacement control): the first fixed point measures c (three passes from far); the next,
    trusting it, stops after one pass with H(x), whose error is within the bound
    c / (1 - c) r it reports (here exact: the map is linear) and below tol; without the
    trust it takes a second pass to get its residual below tol."""
    from skfsi.coupling import CoupledCap
    from skfsi.shell.loads import Traction

    scene = fig1c_scene()
    model = CapModel.from_shell(scene.shell)
    cap = CoupledCap(model, scene.scales.R_over_Rc, CouplingOptions(acceleration="constant"))
    shape = model.gauss_s.shape
    rng = np.random.default_rng(1)
    star = Traction(rng.normal(size=shape) - 40.0, rng.normal(size=shape))
    c = 1e-3  # from T0 = 2 T* - ...: residuals ~1, 1e-3, 1e-6

    def flow_pass(q, lam, same, state):
        T = state
        return Traction(star.tn + c * (T.tn - star.tn), star.tt + c * (T.tt - star.tt))

    def shell_pass(T, k, where):
        return np.zeros(model.ndof), 1.0, T  # the "state" carries the traction on

    def error(x):
        T = cap.traction_of(x)
        d = np.concatenate([(T.tn - star.tn).ravel(), (T.tt - star.tt).ravel()])
        return np.linalg.norm(d * cap._weight) / np.linalg.norm(cap._vec(star))

    far = Traction(2.0 * star.tn, 0.5 * star.tt)
    x, *_, k, res = cap.fixed_point("first", far, 1.0, shell_pass, flow_pass)
    assert k == 3 and cap.contraction == pytest.approx(c, rel=1e-9)  # residuals 1, c, c^2
    # residual ~5e-3: 10 c r = 5e-5 < tol (CONTRACTION_SAFETY = 10)
    near = Traction(star.tn * (1 + 0.005), star.tt)
    x, *_, k, res = cap.fixed_point(
        "trusted", near, 1.0, shell_pass, flow_pass, trust_contraction=True
    )
    assert k == 1 and res[0] > cap.options.tol
    # (the bound is relative to |H(x)|, the error here to |T*|: 1e-3 apart at most)
    assert error(x) <= cap.last_bound * (1 + 1e-3) and error(x) < cap.options.tol
    assert cap.last_bound == pytest.approx(c / (1 - c) * res[0], rel=1e-12)
    x, *_, k, res = cap.fixed_point("verified", near, 1.0, shell_pass, flow_pass)
    assert k == 2 and res[-1] < cap.options.tol and math.isnan(cap.last_bound)


def test_the_harmonic_check_adds_no_flow_solve_where_no_mode_crosses(monkeypatch):
    """Fig. 1c, level 2, along the path the shell takes (the CLI's default): the harmonic
    check blends the path below the march from the threshold's own rest traction, so the
    level's flow solves are the threshold's (5), no wave number crosses (snap_n 0) and the
    fold is the threshold. Before: a second rest solve on a new coupled mesh (6 solves)."""
    solves = []
    unit_traction = CoupledCap.unit_traction

    def counted(self, *a, **k):
        solves.append(a[0])
        return unit_traction(self, *a, **k)

    monkeypatch.setattr(CoupledCap, "unit_traction", counted)
    th = predict_threshold(fig1c_scene(), 2, axisymmetric=False)
    assert th.snap_n == 0 and th.axisymmetric_holds
    assert th.Q_cr_ml_min == th.axisymmetric_Q_cr_ml_min
    assert len(solves) == th.iterations == 5

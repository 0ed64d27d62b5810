"""Axisymmetric Stokes: exact solutions, Van Dyke's series, consistency of the drag, the mesher."""

import math
from pathlib import Path

import numpy as np
import pytest

from skfsi import theory
from skfsi.flow import drag, obstacle_curve, solve_stokes
from skfsi.geometry import Curve, cap, disk, inverted_cap, polyline
from skfsi.mesh import MeshSpec, read_vtu, refine_rim, tube_from_mesh, tube_mesh, write_vtu

MESHES = Path(__file__).parents[1] / "meshes"


def fine(curve, levels=8, **kw):
    """Reference-quality mesh: a coarse base refined isotropically at the rim (Gamma ~1e-5)."""
    return refine_rim(tube_mesh(curve, MeshSpec(h_rim=0.01, growth=1.3, **kw)), levels)


def van_dyke(delta):
    """Drag of a disk translating in a tube / (16 mu U a): Van Dyke's series alone."""
    return sum(c * delta**n for n, c in enumerate(theory.VAN_DYKE_D)) / (1 - delta) ** 2


def test_poiseuille_is_reproduced_to_round_off():
    tube = tube_mesh(None)
    sol = solve_stokes(tube, walls=("wall",))
    b = sol.basis_u
    ix, ir = b.nodal_dofs[0], b.nodal_dofs[1]
    r = tube.mesh.p[1]
    # P2-P1 holds Poiseuille exactly: what is left is sparse-LU round-off, cond * eps
    # (1e-14 measured with numpy 1.24 and 2.4); 1e-9 leaves room for other BLAS builds
    assert np.abs(sol.u[ix] - (1 - r**2)).max() < 1e-9
    assert np.abs(sol.u[ir]).max() < 1e-9
    # dp/dx = -4 mu Umax / Rc^2, and p = 0 at the outlet (natural condition)
    length = tube.x_out - tube.x_in
    assert sol.pressure_drop() == pytest.approx(4 * length, rel=1e-9)  # round-off, as above
    x = tube.mesh.p[0]
    assert np.abs(sol.p - 4 * (tube.x_out - x)).max() < 1e-9 * 4 * length  # round-off


@pytest.mark.parametrize("degree", [2, 3, 4])
def test_taylor_hood_matrices_equal_scikit_fem_assembly(degree):
    from skfem import Basis, ElementVector, asm, bmat

    from skfsi.flow.forms import divergence, viscous
    from skfsi.flow.taylor_hood import HOOP_ORDER, TaylorHood, element_class
    from skfsi.mesh import GradedSpec, graded_mesh

    mesh = graded_mesh(obstacle_curve(0.6, math.radians(40)), GradedSpec(size=2.0)).mesh
    th = TaylorHood(mesh, degree)
    bu = Basis(mesh, ElementVector(element_class(degree)()), intorder=HOOP_ORDER)
    bp = bu.with_element(element_class(degree - 1)())
    # scikit-fem's numbering: the vectors are scikit-fem fields
    assert np.array_equal(bu.with_element(element_class(degree)()).element_dofs, th.scalar_dofs)
    assert np.array_equal(bp.element_dofs, th.pressure_dofs)
    B = asm(divergence, bu, bp)
    ref = bmat([[asm(viscous, bu), -B.T], [-B, None]], "csr")
    # the same sums of products in another order (and the polynomial parts integrated
    # exactly rather than by the hoop term's rule): equal to round-off (entries ~1, the
    # hoop term 1/r ~1e4 next to the axis)
    assert abs(th.matrix() - ref).max() <= 1e-12 * abs(ref).max()


def test_degree_k_matrices_are_degree_k_plus_1_restricted():
    # what the hierarchical estimate relies on: K_k = P^T K_(k+1) P to round-off
    from skfsi.flow.taylor_hood import TaylorHood
    from skfsi.mesh import GradedSpec, graded_mesh

    mesh = graded_mesh(obstacle_curve(0.6, math.radians(40)), GradedSpec(size=2.0)).mesh
    for k in (2, 3):
        lo, hi = TaylorHood(mesh, k), TaylorHood(mesh, k + 1)
        P = lo.prolongation(hi)
        K = lo.matrix()
        assert abs(P.T @ hi.matrix() @ P - K).max() <= 1e-12 * abs(K).max()


@pytest.mark.slow
def test_translating_disk_matches_van_dyke():
    """Van Dyke's problem itself: the FE agrees with his series to 1e-4 at delta = 0.2."""
    sol = solve_stokes(fine(disk(0.2)), translating=True)
    assert -sol.drag / (16 * 0.2) == pytest.approx(van_dyke(0.2), rel=1e-4)


def test_disk_in_poiseuille_flow_matches_the_series_at_small_delta():
    """The FE drag to an estimated 1e-5 (the corrected drag, 9.5e-6 and 2.5e-6 estimated;
    1.1 and 2.7 s, where the isotropically refined structured mesh of before took 16 and
    17 s at load 8 and was off by 7.7e-5 at delta = 0.05)."""
    from skfsi.flow import drag_to_tolerance

    sol = drag_to_tolerance(0.2, rtol=1e-5)
    assert sol.gamma_error_estimate <= 1e-5
    # eq. 2's own error at delta = 0.2 (~2e-4; FE 1.1e-4 above it)
    assert sol.gamma == pytest.approx(theory.gamma(0.2), rel=5e-4)
    # and tends to the unbounded broadside disk, D = 16 mu U a, as delta -> 0
    small = drag_to_tolerance(0.05, rtol=1e-5)
    assert small.gamma == pytest.approx(theory.gamma(0.05), rel=1e-3)
    assert abs(small.gamma - 1) < 0.12


@pytest.mark.slow
def test_wakiya_factor_is_only_leading_order():
    """Finding: Poiseuille / translating drag ratio at delta = 0.6 is 0.779, not 1 - 2 delta^2/3.

    The paper's eq. 2 multiplies Van Dyke's translating-disk series by Faxen's
    (1 - 2 delta^2 / 3) = 0.760; the FE ratio, in which mesh errors cancel, is 0.779, so
    eq. 2 underestimates dp_W by 2.5 % here.
    """
    tube = fine(disk(0.6), levels=6)
    ratio = solve_stokes(tube).drag / -solve_stokes(tube, translating=True).drag
    assert ratio == pytest.approx(0.7790, abs=5e-4)  # 0.77905; mesh errors ~4e-5 each
    assert ratio > (1 - 2 * 0.36 / 3) * 1.02


def test_reaction_and_traction_drag_agree():
    sol = drag(0.6)
    assert sol.drag_traction == pytest.approx(sol.drag, rel=1e-2)
    ref = 16 * 0.6 * 5.4030304  # validation/flow_convergence.py (P4-corrected), +- 1e-8
    # the consistent reaction converges faster than the traction integral at the rim
    assert abs(sol.drag / ref - 1) < 3e-4  # the default mesh's error: 7.4e-5 measured
    assert abs(sol.drag - ref) < abs(sol.drag_traction - ref)
    # on a flat disk the viscous traction is radial: the pressure integral is the axial
    # force, up to the traction integral's error at the rim's singularity
    assert sol.drag_pressure == pytest.approx(sol.drag, rel=1e-2)


def test_traction_integrates_to_the_force():
    sol = drag(0.6, theta=math.radians(40))
    total = 0.0
    for face in ("obstacle_up", "obstacle_down"):
        s, tp, tv = sol.traction(face)
        assert np.all(np.diff(s) >= 0) and s[-1] == pytest.approx(sol.tube.curve.length, rel=1e-2)
        assert tp.shape == tv.shape == (2, s.size)
    total = sol.force_by_traction()[0]
    assert total == pytest.approx(sol.drag_traction, rel=1e-12)


def test_series_fails_as_delta_tends_to_one():
    """The truncated series underestimates the drag badly near delta = 1 (lubrication)."""
    sol = drag(0.9)
    assert sol.gamma > 1.2 * theory.gamma(0.9)


def test_move_obstacle_keeps_topology_and_matches_a_fresh_mesh():
    c0 = cap(0.6 / math.sin(math.radians(40)), math.radians(40))
    c1 = cap(0.6 / math.sin(math.radians(35)), math.radians(35))
    tube = tube_mesh(c0)
    moved = tube.move_obstacle(c1)
    assert np.array_equal(moved.mesh.t, tube.mesh.t)
    for name, facets in tube.mesh.boundaries.items():
        assert np.array_equal(moved.mesh.boundaries[name], facets)
    fresh = solve_stokes(tube_mesh(c1)).gamma
    assert solve_stokes(moved).gamma == pytest.approx(fresh, rel=2e-3)


def test_move_obstacle_rejects_bad_moves():
    tube = tube_mesh(disk(0.6))
    far = polyline(np.column_stack([np.full(50, 3.5), np.linspace(0, 0.6, 50)]))
    with pytest.raises(ValueError, match="leaves"):
        tube.move_obstacle(far)
    folded = polyline([[0, 0], [0.1, 0.4], [0.3, 0.3], [0.2, 0.5]])  # r not monotone
    with pytest.raises(ValueError, match="r increasing"):
        tube.move_obstacle(folded)
    # rows follow the column, so even a rim bent nearly parallel to the axis does not
    # invert a triangle: only the r-ordering of the column nodes could
    r = np.linspace(0, 0.6, 200)
    bent = tube.move_obstacle(polyline(np.column_stack([-10 * np.maximum(r - 0.55, 0), r])))
    assert bent.quality()["min_angle_deg"] > 0


def test_reference_meshes_reproduce_the_drag(tmp_path):
    for name, theta in (("disk_delta0.6", None), ("cap_theta40_delta0.6", math.radians(40))):
        mesh, _ = read_vtu(str(MESHES / f"{name}.vtu"))
        from_file = solve_stokes(tube_from_mesh(mesh)).gamma
        # the meshes are regenerated with the same topology and nodes equal to ~1e-15 on
        # any numpy build (tied diagonals within DIAGONAL_TIE take a-c; the rows' ratios
        # by expm1, not q**k - 1): the same sparse solve twice, equal to round-off of an
        # ill-conditioned LU (graded thin rows), 1e-7. Before, the last bit of sin/cos
        # flipped 24 tied cells of the cap (numpy 1.24 vs 2.4) and Gamma moved by 5e-5
        assert from_file == pytest.approx(drag(0.6, theta, MeshSpec()).gamma, rel=1e-7)
    sol = drag(0.6)
    write_vtu(str(tmp_path / "s.vtu"), sol.tube, {"p": sol.p})
    mesh, data = read_vtu(str(tmp_path / "s.vtu"))
    assert np.array_equal(mesh.t, sol.tube.mesh.t) and np.allclose(data["p"], sol.p)


def test_structured_mesh_is_reproducible_to_the_last_bit_of_its_input():
    # numpy builds differ in the last bit of sin/cos/pow: perturbing the curve by an ulp
    # stands for that. The 40 deg cap has cells whose diagonals tie exactly; an exact
    # comparison flipped 24 of them for some perturbations (DIAGONAL_TIE cures it)
    c = obstacle_curve(0.6, math.radians(40))
    ref = tube_mesh(c, MeshSpec()).mesh
    for seed in range(5):
        noise = 1.0 + 2e-16 * np.random.default_rng(seed).standard_normal(c.points.shape)
        pts = c.points * noise
        pts[0, 1] = 0.0
        mesh = tube_mesh(polyline(pts), MeshSpec()).mesh
        assert np.array_equal(mesh.t, ref.t)
        assert np.abs(mesh.p - ref.p).max() < 1e-13


def test_geometric_rows_are_accurate_near_a_ratio_of_one():
    from decimal import Decimal, getcontext

    from skfsi.mesh.structured import _geometric_rows

    getcontext().prec = 40
    n, L = 40, 1.0
    for excess in (1e-3, 1e-6, 1e-9):
        h0 = L / n * (1.0 - excess)  # q - 1 ~ excess: q**k - 1 lost ~1/excess ulps
        pts = _geometric_rows(np.array([h0]), np.array([L]), n)[0]
        # the exact points of the geometric row through the same end, in 40 digits
        q = Decimal(1)
        lo, hi = Decimal(1), Decimal(2)
        for _ in range(120):
            q = (lo + hi) / 2
            s = Decimal(h0) * (q**n - 1) / (q - 1)
            lo, hi = (lo, q) if s > Decimal(L) else (q, hi)
        exact = np.array([float((q**k - 1) / (q**n - 1)) for k in range(n + 1)])
        # a few ulps of the normalised points (the exact q of the bisection itself is
        # known to ~1e-16 only: the points then move by ~1e-16 each)
        assert np.abs(pts - exact).max() < 1e-14


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: obstacle_curve(1.0), "^delta "),
        (lambda: obstacle_curve(1.2), "^delta "),
        (lambda: obstacle_curve(-0.1), "^delta "),
        (lambda: obstacle_curve(0.6, theta=2.0), "^theta "),
        (lambda: Curve(np.array([[0.0, 0.1], [0.0, 0.5]])), "start on the axis"),
        (lambda: Curve(np.array([[0.0, 0.0], [0.1, 0.3], [0.2, -0.1]])), "crosses"),
        (lambda: polyline([[0, 0], [0.2, 0.2], [0.2, 0.4], [-0.1, 0.1], [0.3, 0.3]]), "itself"),
        (lambda: tube_mesh(polyline([[0, 0], [0.1, 1.2]])), "inside the tube"),
        (lambda: MeshSpec(growth=1.0), "^growth "),
        (lambda: MeshSpec(h_rim=-1.0), "^h_rim "),
    ],
)
def test_bad_geometry_is_refused(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_inlet_and_outlet_are_long_enough():
    """Doubling the default inlet and outlet lengths changes the drag by < 1e-4."""
    spec = MeshSpec()
    base = solve_stokes(fine(disk(0.6), levels=4)).drag
    longer = solve_stokes(fine(disk(0.6), levels=4, L_in=2 * spec.L_in, L_out=2 * spec.L_out)).drag
    assert abs(longer / base - 1) < 1e-4


@pytest.mark.slow
def test_valve_matches_eq4_with_the_corrected_sign():
    from skfsi.flow import valve

    a = valve(0.76, math.radians(53), L=5.0)
    b = valve(0.76, math.radians(53), L=10.0)
    assert a.S_bar > 0
    # the L-independent entrance part cancels in the difference of two tube lengths
    slope = ((b.dp_after - b.dp_before) - (a.dp_after - a.dp_before)) / 5.0
    assert slope == pytest.approx(theory.valve_S_bar(0.76), rel=2e-4)  # mesh error: 7e-5
    entrance_a = (a.S_bar - theory.valve_S_bar(0.76)) * a.L
    entrance_b = (b.S_bar - theory.valve_S_bar(0.76)) * b.L
    assert abs(entrance_b - entrance_a) < 0.05 * abs(entrance_a)


def test_closed_valve_does_not_leak():
    """The inverted cap and the inner tube form one wall: no flow enters the closed tube.

    With the rim vertex shared, its P1 pressure dof would couple the closed tube to the
    outside, and 2.6 % of the flow leaks into it (xi = 0.95); the annulus' pressure
    gradient then misses the analytic one by the same amount.
    """
    from skfsi.mesh import InnerWall

    xi, th = 0.95, math.radians(63)
    R = xi / math.sin(th)
    depth = R * (1 - math.cos(th))
    closed = inverted_cap(R, th)
    tube = tube_mesh(closed, inner=InnerWall(xi, depth, depth + 8.0))
    sol = solve_stokes(tube)
    m = tube.mesh
    on = np.abs(m.p[1] - 1) < 1e-12
    x, pw = m.p[0, on], sol.p[on]
    sel = (x > depth + 2) & (x < depth + 6)
    G = -np.polyfit(x[sel], pw[sel], 1)[0]
    A = 1 - xi**4 - (1 - xi**2) ** 2 / math.log(1 / xi)
    # 8 mu Q / (pi Rc^4 A) with Q = pi/2; the log profile is not in P2: 1e-7 measured
    assert G == pytest.approx(4 / A, rel=1e-5)
    from scipy.integrate import trapezoid  # numpy < 2 has no np.trapezoid

    rs = np.linspace(0, xi, 2001)
    # the axial component's scalar basis: probes of a vector basis need scikit-fem >= 12
    bx, ix = sol.basis_u.split_bases()[0], sol.basis_u.split_indices()[0]
    ux = bx.probes(np.vstack([np.full_like(rs, depth + 4), rs])) @ sol.u[ix]
    assert abs(trapezoid(ux * 2 * np.pi * rs, rs)) < 1e-4 * math.pi / 2


def test_inner_tube_input_is_checked():
    from skfsi.mesh import InnerWall

    with pytest.raises(ValueError, match="^xi "):
        InnerWall(1.2, 0.0, 1.0)
    with pytest.raises(ValueError, match="downstream"):
        InnerWall(0.5, 1.0, 0.5)
    with pytest.raises(ValueError, match="rim radius"):
        tube_mesh(disk(0.4), inner=InnerWall(0.5, 0.1, 2.0))
    c = cap(0.5 / math.sin(math.radians(40)), math.radians(40))
    with pytest.raises(ValueError, match="overlaps"):
        tube_mesh(c, inner=InnerWall(0.5, -0.05, 2.0))


@pytest.mark.slow
def test_reference_valve_meshes_give_s_bar():
    from skfsi.flow import valve

    drops = []
    for state in ("open", "closed"):
        mesh, _ = read_vtu(str(MESHES / f"valve_xi0.76_{state}.vtu"))
        drops.append(solve_stokes(tube_from_mesh(mesh)).pressure_drop())
    res = valve(0.76, math.radians(53), L=10.0)
    # same spec and, since the rows' ratios are summed by expm1 and tied diagonals take
    # a-c, the same mesh on any numpy build (before, nodes moved by 4e-9 where the ratio
    # is near 1 and 362 cells flipped: S_bar by 4.3e-8 between numpy 1.24 and 2.4). What
    # is left is the LU's round-off, ~3e-10 (issue 7), in a difference of two drops
    # (S_bar is ~1/20 of each): 1e-7
    assert (drops[1] - drops[0]) / 10.0 == pytest.approx(res.S_bar, rel=1e-7)


@pytest.mark.slow
def test_navier_stokes_keeps_poiseuille_and_is_even_in_re():
    # Poiseuille flow solves Navier-Stokes exactly: the convective term vanishes
    tube = tube_mesh(None)
    sol = solve_stokes(tube, walls=("wall",), reynolds=10.0)
    r = tube.mesh.p[1]
    # exact in P2 again: round-off of the sparse solves (8e-15 measured), as for Stokes
    assert np.abs(sol.u[sol.basis_u.nodal_dofs[0]] - (1 - r**2)).max() < 1e-9
    # in a tube the drag's inertial correction is even in Re (reversing the flow
    # reverses the drag), so it starts as Re^2
    disk_tube = tube_mesh(disk(0.4), MeshSpec(h_rim=0.004, L_in=4, L_out=8))
    d0 = solve_stokes(disk_tube).drag
    e1 = solve_stokes(disk_tube, reynolds=0.5).drag / d0 - 1
    e2 = solve_stokes(disk_tube, reynolds=1.0).drag / d0 - 1
    assert e2 / e1 == pytest.approx(4.0, rel=0.05)
    assert 0 < e2 < 1e-3  # the SI: below 0.1 % for Re < 2


def test_picard_failure_is_reported():
    from skfsi.checks import ConvergenceError

    with pytest.raises(ConvergenceError, match="Picard") as exc:
        solve_stokes(tube_mesh(disk(0.4)), reynolds=30.0, max_iter=2)
    assert len(exc.value.history) == 2


def test_iterative_solver_agrees_with_the_direct_one():
    tube = tube_mesh(disk(0.6), MeshSpec(h_rim=0.004))
    direct = solve_stokes(tube)
    it = solve_stokes(tube, solver="iterative")
    rep = it.seconds["krylov"]
    assert it.gamma == pytest.approx(direct.gamma, rel=1e-6)
    assert rep.iterations > 0 and rep.residual < 1e-4
    # warm start from the previous shape's solution after a small move
    moved = tube.move_obstacle(obstacle_curve(0.6, math.radians(5)))
    warm = solve_stokes(moved, solver="iterative", initial=it).seconds["krylov"]
    assert warm.iterations < rep.iterations
    with pytest.raises(ValueError, match="^solver "):
        solve_stokes(tube, solver="cg")


@pytest.mark.slow
def test_rim_refinement_converges_geometrically():
    """Isotropic refinement at the rim: the drag error shrinks 4 times per two levels."""
    base = tube_mesh(disk(0.6), MeshSpec(h_rim=0.01, growth=1.3))
    g = [solve_stokes(refine_rim(base, k)).gamma for k in (3, 5, 7)]
    assert (g[2] - g[1]) / (g[1] - g[0]) == pytest.approx(0.25, abs=0.05)
    refined = refine_rim(base, 2)
    assert set(refined.mesh.boundaries) == set(base.mesh.boundaries)
    with pytest.raises(ValueError, match="^levels "):
        refine_rim(base, -1)


def test_resolve_after_move_reuses_the_factorisation():
    from skfsi.flow import StokesSolver

    tube = tube_mesh(obstacle_curve(0.6, math.radians(20)))
    solver = StokesSolver(tube)
    solver.solve()
    moved = tube.move_obstacle(obstacle_curve(0.6, math.radians(21)))
    reused = solver.solve(moved)
    assert solver.solves == 2 and solver.factorisations == 1
    fresh = solve_stokes(moved)
    # GMRES preconditioned by the old factors is converged to 1e-10 of the right-hand side
    assert reused.drag == pytest.approx(fresh.drag, rel=1e-8)


def test_flow_solution_pickles_small_and_keeps_its_forces():
    import pickle

    sol = drag(0.6, math.radians(40))
    data = pickle.dumps(sol)
    assert len(data) < 3e6  # mesh and fields, no bases or factors
    back = pickle.loads(data)
    assert back.gamma == sol.gamma
    # the nodal forces are the consistent reaction: they sum to the drag
    assert 2 * math.pi * back.force[0].sum() == pytest.approx(sol.drag, rel=1e-12)
    # pressure part: the traction integral of the pressure, up to quadrature order
    assert 2 * math.pi * back.force_pressure[0].sum() == pytest.approx(sol.drag_pressure, rel=1e-6)
    assert back.basis_u.N == sol.basis_u.N  # rebuilt on demand


def test_move_obstacle_refuses_meshes_it_cannot_move():
    base = tube_mesh(disk(0.6))
    for tube in (refine_rim(base, 1), tube_from_mesh(base.mesh)):
        with pytest.raises(ValueError, match="needs a mesh built by tube_mesh"):
            tube.move_obstacle(disk(0.5))


@pytest.mark.parametrize("delta", [0.65, 0.85])
def test_gamma_fe_table_interpolates_the_fe(delta):
    direct = solve_stokes(fine(disk(delta), levels=8)).gamma
    # spline between converged nodes vs a levels=8 mesh: 5.5e-5 and 1.8e-4 measured
    assert theory.gamma_fe(delta) == pytest.approx(direct, rel=1e-3)


def test_cap_traction_feeds_the_shell_with_the_flow_force():
    """The traction handed to the shell carries the flow's axial force (to 1 %)."""
    from skfsi.shell import CapModel

    theta, delta = math.radians(30), 0.6
    R = delta / math.sin(theta)
    sol = drag(delta, theta)
    m0 = CapModel(theta=theta, h_over_R=0.015, elements=48)
    tn, tt = sol.cap_traction(m0.gauss_s, R)
    m = CapModel(theta=theta, h_over_R=0.015, elements=48, load="traction", traction=(tn, tt))
    g = m._assemble(np.zeros(m.ndof), False)[2]
    # sum over the axial value dofs = int phi t_x J ds (R units); the flow's force is
    # 2 pi int t_x r ds in Rc units: the two differ by R^2 / (2 pi)
    axial = g[0::4].sum()
    assert axial * 2 * math.pi * R**2 == pytest.approx(sol.drag_traction, rel=1e-2)
    assert np.all(tn[:, :] < 0)  # the flow pushes the cap downstream everywhere


# --- the flow domain (issue 14): one home for the tube and the valve's inner tube --------


def _inner_fraction(sol, xi):
    """Share of the flow rate through the outlet below r = xi (the inner tube)."""
    from skfem import FacetBasis

    m = sol.tube.mesh
    f = m.boundaries["outlet"]
    mid = m.p[1, m.facets[:, f]].mean(axis=0)
    fb = FacetBasis(m, sol.basis_u.elem, facets=f[mid < xi])
    r = np.asarray(fb.global_coordinates())[1]
    return float(np.sum(fb.interpolate(sol.u)[0] * r * fb.dx)) * 2 * math.pi / (math.pi / 2)


def test_valve_domain_splits_the_flow_like_poiseuille_as_the_tube_grows():
    """Inner tube and annulus discharge at one pressure: the split tends to the ratio of
    their Poiseuille conductances (the paper's SI), the entrance's share falling like 1/L."""
    from skfsi.flow import FlowDomain

    xi = 0.6
    inner = xi**4
    annulus = 1 - xi**4 - (1 - xi**2) ** 2 / math.log(1 / xi)
    exact = inner / (inner + annulus)
    err = {}
    for L in (8.0, 16.0):
        sol = solve_stokes(FlowDomain.valve(xi, 0.0, L).mesh(None))
        err[L] = _inner_fraction(sol, xi) - exact
    # measured: -2.56e-3 and -1.31e-3, L * error -0.0205 and -0.0209 (entrance effect)
    assert 0.0 < -err[16.0] < 2e-3
    assert err[16.0] * 16.0 == pytest.approx(err[8.0] * 8.0, rel=0.05)


def test_valve_domain_from_a_scene_and_a_rim_off_the_tube_radius():
    """The lip from the scene; a deforming rim (0.600 -> 0.612 Rc) meshes and moves with
    the tube (the mesher used to demand the rim on Ri); too close to the lip is refused."""
    from skfsi import InnerTube, Scene, fig1c_scene
    from skfsi.flow import FlowDomain
    from skfsi.mesh import TubeContact

    s = fig1c_scene()
    scene = Scene(s.shell, s.channel, s.fluid, s.flow, InnerTube.from_xi(0.6, s.channel, 0.125))
    domain = FlowDomain.from_scene(scene)
    R = s.shell.R / s.channel.Rc
    depth = R * (1 - math.cos(s.shell.theta))
    # the default lip is the mirror image of the undeformed rim (xi = delta)
    assert domain.inner.x_start == pytest.approx(depth, rel=1e-12)
    # 10 Rc long: meshed VALVE_CUT past the lip, the rest the outlet's resistances
    assert domain.inner.length == pytest.approx(10.0, rel=1e-12)
    assert domain.inner.x_end - domain.inner.x_start == pytest.approx(3.0, rel=1e-12)
    rest = cap(R, s.shell.theta)
    tube = domain.mesh(rest)
    # the nearest point of the sphere (centre (-R, 0)) to the lip lies within the cap
    nearest = math.hypot(depth + R, 0.6) - R
    assert domain.lip_gap(rest) == pytest.approx(nearest, rel=1e-5)  # the chords' error
    flatter = polyline(rest.points * np.array([0.8, 1.02]))  # rim at r = 0.612
    moved = domain.move(tube, flatter)
    assert not moved.remeshed and np.array_equal(moved.mesh.t, tube.mesh.t)
    assert moved.quality()["min_angle_deg"] > 15.0
    # the rim pushed to 5e-3 Rc of the lip: refused with the gap
    inverted = inverted_cap(R, s.shell.theta).points
    near = polyline(inverted * np.array([(depth - 5e-3) / depth, 1.0]))
    with pytest.raises(TubeContact, match="lip") as info:
        domain.move(tube, near)
    assert info.value.gap == pytest.approx(5e-3, rel=1e-6)
    assert domain.lip_gap(polyline(inverted)) == 0.0  # the rigid inverted cap seals it


# ---------------------------------------------------------------- the drag's error


def _graded(curve, size, **kw):
    from skfsi.mesh import GradedSpec, graded_mesh

    return graded_mesh(curve, GradedSpec(size=size, **kw))


def test_adjoint_is_the_obstacle_at_unit_speed_and_gives_the_drag():
    """z = 1 in x on the obstacle, the free equations hold, and D = -2 pi z^T K x."""
    from skfsi.flow.taylor_hood import TaylorHood

    sol = solve_stokes(_graded(obstacle_curve(0.6, math.radians(40)), 2.0))
    z = sol.adjoint()
    sys_ = sol.system
    K = TaylorHood(sol.tube.mesh, 2).matrix()
    assert np.all(z[2 * sys_.obstacle] == 1.0)
    r = K @ z
    assert np.abs(r[sys_.free]).max() < 1e-9 * np.abs(r).max()  # round-off of the LU
    x = np.concatenate([sol.u, sol.p])
    assert -2 * math.pi * z @ (K @ x) == pytest.approx(sol.drag, rel=1e-10)


@pytest.mark.parametrize("degree", [2, 3])
def test_enriched_estimate_is_the_next_degree_on_the_mesh(degree):
    """Solved exactly, the estimate is D_(k+1) - D_k on the same mesh (the hierarchical
    surplus and the primal's factors); the indicators sum to it."""
    from skfsi.flow.estimate import drag_error

    tube = _graded(obstacle_curve(0.6, math.radians(40)), 2.0 if degree == 2 else 3.0)
    sol = solve_stokes(tube, degree=degree)
    err = drag_error(sol, rtol=1e-10, maxiter=400)
    assert err.indicators.sum() == pytest.approx(err.eta, rel=1e-10)
    if degree == 2:
        exact = solve_stokes(tube, degree=3).drag - sol.drag
        assert err.eta == pytest.approx(exact, rel=1e-7)
    # the default GMRES tolerance: the corrected bilinear form within 5 % of it, from below
    # (3.5 % on this coarse mesh; 0.7-3.5 % on the validation cases)
    ratio = drag_error(sol).eta / err.eta
    assert 0.95 < ratio <= 1.0 + 1e-9


def test_geometric_error_is_the_drag_of_the_curve_instead_of_its_chords():
    """The 90 deg cap at sizes 3 and 1.5 (P3): the chords make the drag 3.3e-3 and 2e-4
    low; corrected by both estimates the two agree to 2.7e-5 (the Hadamard term is first
    order in the chords' distance to the curve), 1 % of their raw difference."""
    from skfsi.flow.estimate import drag_error

    curve = obstacle_curve(0.6, math.pi / 2)
    out = []
    for f in (3.0, 1.5):
        sol = solve_stokes(_graded(curve, f), degree=3)
        err = drag_error(sol)
        out.append((sol.drag + err.eta, err.eta_geometry))
    (a, ga), (b, gb) = out
    assert abs(a - b) / b > 5e-4  # the chords' drag differs
    assert ga > 0 and gb > 0  # the chords lie inside the cap: the curve holds more drag
    assert abs((a + ga) / (b + gb) - 1) < 0.02 * abs(a / b - 1)
    assert drag_error(solve_stokes(_graded(obstacle_curve(0.6), 2.0))).eta_geometry == 0.0


def test_fast_assembly_equals_the_coo_matrix():
    """The numba CSC pattern and scatter give the COO matrix's free block and lifting."""
    from skfsi.flow.solver import StokesSystem

    tube = _graded(obstacle_curve(0.6, math.radians(40)), 2.0)
    for degree in (2, 3):
        s = StokesSystem(tube.mesh, ("wall", "obstacle_up", "obstacle_down"), degree=degree)
        th, pat = s.th, s.pattern
        K = th.matrix().tocsr()
        x = s.boundary_values(tube.mesh.p)
        Kff, lift = pat.assemble(*th.element_matrices(), x)
        ref = K[pat.free][:, pat.free]
        assert abs(Kff - ref).max() <= 1e-12 * abs(ref).max()
        assert Kff.nnz == ref.nnz  # the same sparsity: no explicit zeros
        ref_lift = -(K[pat.free][:, pat.prescribed] @ x[pat.prescribed])
        assert np.abs(lift - ref_lift).max() <= 1e-12 * np.abs(ref_lift).max()
        res = pat.residual(*th.element_matrices(), x)
        assert np.abs(res - K @ x).max() <= 1e-12 * np.abs(K @ x).max()


def test_fresh_meshes_are_kept_and_never_changed():
    """A domain's fresh graded mesh of a curve is made once (the coupled threshold starts
    from the same undeformed shell each call); a remesh by ``move`` flags a copy, not the
    kept mesh."""
    from skfsi.flow import FlowDomain
    from skfsi.mesh import GradedSpec

    spec = GradedSpec(size=2.0)
    flat, cup = obstacle_curve(0.6), obstacle_curve(0.6, math.radians(40))
    a = FlowDomain(None, spec, 2).mesh(flat)
    assert FlowDomain(None, spec, 2).mesh(flat) is a
    assert FlowDomain(None, GradedSpec(size=2.5), 2).mesh(flat) is not a
    domain = FlowDomain(None, spec, 2)
    moved = domain.move(a, cup, min_angle_deg=89.0)  # no mesh keeps 89 deg: a remesh
    assert moved.remeshed and not domain.mesh(cup).remeshed and not a.remeshed
    assert np.array_equal(moved.mesh.p, domain.mesh(cup).mesh.p)  # the mesher is deterministic

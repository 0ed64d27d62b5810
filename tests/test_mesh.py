"""The graded Delaunay mesher: quality bounds, the mesh contract, drag accuracy, motion."""

import logging
import math
from pathlib import Path

import numpy as np
import pytest

from skfsi.flow import solve_stokes
from skfsi.geometry import cap, inverted_cap, obstacle_curve, polyline
from skfsi.mesh import (
    MAX_ANGLE_DEG,
    MIN_ANGLE_DEG,
    GradedSpec,
    InnerWall,
    TubeContact,
    graded_mesh,
)
from skfsi.mesh.quality import orientation

logging.getLogger("skfem").setLevel(logging.ERROR)

#: Gamma of the delta = 0.6 disk, converged (validation/flow_convergence.py: P3 corrected
#: by its estimate on two meshes, which agree to 5e-8).
GAMMA_DISK_06 = 5.4030304


def flattened(theta_deg=60.0, delta=0.6, squash=0.3):
    """A cap flattened by the flow: its axial coordinate scaled by ``squash``."""
    c = cap(delta / math.sin(math.radians(theta_deg)), math.radians(theta_deg))
    return polyline(c.points * np.array([squash, 1.0]))


def valve(closed: bool, xi=0.76, theta_deg=40.0, L=4.0):
    theta = math.radians(theta_deg)
    R = xi / math.sin(theta)
    depth = R * (1 - math.cos(theta))
    curve = inverted_cap(R, theta) if closed else cap(R, theta)
    return curve, InnerWall(xi, depth, depth + L)


def curled(theta_deg, R=0.6, n=400):
    """A rigid spherical cap of any opening, pole at x = 0: beyond 90 deg r falls to the rim."""
    s = np.linspace(0.0, math.radians(theta_deg), n)
    return polyline(np.column_stack([R * (np.cos(s) - 1), R * np.sin(s)]))


def kinked_pole(R, turn_deg, delta=0.6):
    """A shell whose pole region is an arc of radius ``R`` turning by ``turn_deg``, then a
    straight cone to the rim: the curvature jumps from 1/R to 0 (a coupled shell's pole
    near inversion; the size field's nearest-vertex bound once ended the fine facets in
    one step there: 5-7 deg)."""
    a = np.linspace(0.0, math.radians(turn_deg), 12)
    arc = np.column_stack([R * (1 - np.cos(a)), R * np.sin(a)])
    d = np.array([math.sin(a[-1]), math.cos(a[-1])])
    line = arc[-1] + np.linspace(0.0, (delta - arc[-1, 1]) / d[1], 40)[1:, None] * d
    return polyline(np.vstack([arc, line]))


#: A theta = 90 deg, delta = 0.95 hemisphere inverting under level-2 flow (w/R = 1.54):
#: its rim has curled back towards the axis and bulged out to r = 0.959 (beyond
#: DELTA_FE_MAX), the pole region wiggles.
DEFORMED_HEMISPHERE = polyline(
    np.loadtxt(Path(__file__).parent / "data" / "deformed_hemisphere.csv", delimiter=",")
)

FAMILIES = {
    "disk 0.05": (obstacle_curve(0.05), None),
    "disk 0.6": (obstacle_curve(0.6), None),
    "disk 0.95": (obstacle_curve(0.95), None),
    "cap 40 deg": (obstacle_curve(0.6, math.radians(40)), None),
    "cap 90 deg": (obstacle_curve(0.6, math.radians(90)), None),
    "cap 90 deg, delta 0.95": (obstacle_curve(0.95, math.radians(90)), None),
    "inverted cap 60 deg": (inverted_cap(0.6 / math.sin(math.radians(60)), math.radians(60)), None),
    "flattened cap": (flattened(), None),
    "curled cap 110 deg": (curled(110.0), None),
    "curled cap 120 deg": (curled(120.0), None),
    "deformed hemisphere": (DEFORMED_HEMISPHERE, None),
    "kinked pole 0.01, 30 deg": (kinked_pole(0.01, 30.0), None),
    "kinked pole 0.1, 45 deg": (kinked_pole(0.1, 45.0), None),
    "valve open": valve(False),
    "valve closed": valve(True),
}


@pytest.fixture(scope="module", params=list(FAMILIES))
def family(request):
    curve, inner = FAMILIES[request.param]
    return graded_mesh(curve, inner=inner)


def test_angles_are_bounded_for_every_family(family):
    q = family.quality()
    assert q["min_angle_deg"] >= MIN_ANGLE_DEG
    assert q["max_angle_deg"] <= MAX_ANGLE_DEG
    assert q["max_aspect_ratio"] < 6.0
    assert {"triangles", "vertices", "h_min", "h_max"} <= set(q)


def test_mesh_is_conforming_and_fills_the_tube(family):
    m = family.mesh
    # scikit-fem sorts each triangle's vertices: the unsigned areas must tile the tube
    area = 0.5 * np.abs(orientation(m.p, m.t))
    assert area.min() > 0
    area = area.sum()
    assert area == pytest.approx(family.x_out - family.x_in, rel=1e-12)
    assert m.p[1].min() == 0.0 and m.p[1].max() == 1.0


def test_slit_faces_are_distinct_and_share_only_the_free_ends(family):
    m = family.mesh
    names = {"inlet", "outlet", "wall", "axis", "obstacle_up", "obstacle_down"}
    assert names <= set(m.boundaries)
    assert ("inner_tube" in m.boundaries) == (family.inner is not None)
    up = np.unique(m.facets[:, m.boundaries["obstacle_up"]])
    down = np.unique(m.facets[:, m.boundaries["obstacle_down"]])
    shared = np.intersect1d(up, down)
    sealed = family.inner is not None and abs(family.inner.x_start - family.rim[0]) < 1e-12
    # the rim is one node of both faces unless the cap closes the inner tube
    assert len(shared) == (0 if sealed else 1)
    if not sealed:
        assert np.allclose(m.p[:, shared[0]], family.rim)
    # both faces cover the whole curve, and their nodes coincide pairwise
    for face in ("obstacle_up", "obstacle_down"):
        f = m.facets[:, m.boundaries[face]]
        length = np.hypot(*(m.p[:, f[0]] - m.p[:, f[1]])).sum()
        assert length == pytest.approx(family.curve.length, rel=1e-3)
    assert np.allclose(np.sort(m.p[1, up]), np.sort(m.p[1, down]))
    # the upstream face's elements lie to the left of the curve run from the axis to the
    # rim (upstream for a disk), the downstream face's to the right: for any meridian,
    # a rim curling back towards the axis included
    for face, sign in (("obstacle_up", 1.0), ("obstacle_down", -1.0)):
        f = m.facets[:, m.boundaries[face]]
        a, b = m.p[:, f[0]], m.p[:, f[1]]
        forward = family.curve.locate(b.T) > family.curve.locate(a.T)
        a, b = np.where(forward, a, b), np.where(forward, b, a)
        mid = m.p[:, m.t[:, m.f2t[0, m.boundaries[face]]]].mean(axis=1)
        side = (b[0] - a[0]) * (mid[1] - a[1]) - (b[1] - a[1]) * (mid[0] - a[0])
        assert np.all(sign * side > 0)


def test_poiseuille_is_exact_on_the_empty_tube():
    tube = graded_mesh(None)
    sol = solve_stokes(tube, walls=("wall",))
    # exact in P2-P1: sparse-LU round-off, bounded as in test_flow's Poiseuille test
    assert sol.pressure_drop() == pytest.approx(4 * (tube.x_out - tube.x_in), rel=1e-9)
    assert tube.quality()["min_angle_deg"] >= MIN_ANGLE_DEG


def test_default_mesh_gives_the_disk_drag_to_the_target():
    sol = solve_stokes(graded_mesh(obstacle_curve(0.6)))
    assert abs(sol.gamma / GAMMA_DISK_06 - 1) < 2e-3
    assert sol.drag_traction == pytest.approx(sol.drag, rel=2e-2)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["curled cap 110 deg", "deformed hemisphere"])
def test_drag_around_a_curled_rim_converges_under_refinement(name):
    """Refining by 1.41 twice. The chords of the curved faces dominate the raw drag's error
    (the deformed hemisphere: 3.9e-5 then 2.4e-5 of the drag); corrected by its estimate
    (the next degree and the chords' Hadamard term) the drag changes by 1.5e-6 then 7e-8
    (110 deg cap: 5e-7 then 1.2e-6, the estimate's own GMRES error, ~3 % of it); each raw
    drag's error against the finest corrected one lies within its reported bound (SAFETY x
    the estimate, plus a margin where its two parts cancel: DragError.bound)."""
    from skfsi.flow.estimate import drag_error

    curve = FAMILIES[name][0]
    raw, corrected, estimate = [], [], []
    for f in (1.0, 0.71, 0.5):
        m = graded_mesh(curve, GradedSpec(size=f))
        q = m.quality()
        assert q["min_angle_deg"] >= MIN_ANGLE_DEG and q["max_angle_deg"] <= MAX_ANGLE_DEG
        sol = solve_stokes(m)
        err = drag_error(sol)
        raw.append(sol.drag)
        corrected.append(sol.drag + err.total)
        estimate.append(err.bound)
    changes = np.abs(np.diff(corrected)) / abs(corrected[-1])
    assert changes[0] < 3e-6 and changes[1] < 3e-6
    for d, e in zip(raw, estimate, strict=True):
        assert abs(d - corrected[-1]) <= e


def test_drag_of_a_rigid_cap_is_smooth_in_theta_across_90_deg():
    """R = 0.6 caps of 86-94 deg, r monotone below 90 deg and not above: one cubic fits
    the drags to mesh noise (residuals <= 7.5e-6 of the drag, no jump at 90 deg)."""
    theta = np.array([86.0, 88.0, 89.0, 90.0, 91.0, 92.0, 94.0])
    drag = np.array([solve_stokes(graded_mesh(curled(t))).drag for t in theta])
    fit = np.polyval(np.polyfit(theta - 90.0, drag, 3), theta - 90.0)
    assert np.all(np.abs(drag / fit - 1) < 3e-5)
    assert np.all(np.diff(drag) > 0)  # deeper cups hold more drag


def test_refining_halves_the_sizes_and_shrinks_the_tip_faster():
    from skfsi.mesh.delaunay import TIP

    spec = GradedSpec()
    fine = spec.refined(2)
    assert fine.size == spec.size / 2
    # the rosette's innermost ring follows the error of the rest: TIP size^5
    assert spec.h_tip == pytest.approx(TIP) and fine.h_tip == pytest.approx(TIP / 32)
    assert GradedSpec(tip=1e-8).refined(2).h_tip == pytest.approx(1e-8 / 32)
    a, b = graded_mesh(obstacle_curve(0.6), spec), graded_mesh(obstacle_curve(0.6), fine)
    ratio = b.quality()["triangles"] / a.quality()["triangles"]
    assert 3.0 < ratio < 5.5


def test_bad_input_is_refused():
    # a hairpin whose end comes back within 0.004 Rc of its start: self-contact (below
    # GAP_MIN = 0.01 times its radius 0.5)
    hairpin = [[0, 0], [0, 0.5], [-0.3, 0.5], [-0.3, 0.3], [-0.004, 0.3]]
    with pytest.raises(
        ValueError, match=r"within 0.004 Rc .* of itself: \(x, r\) = \(-0.004, 0.3\)"
    ):
        graded_mesh(polyline(hairpin))
    with pytest.raises(ValueError, match="intersects itself"):
        graded_mesh(polyline([[0, 0], [0, 0.5], [-0.3, 0.5], [-0.3, 0.3], [0.1, 0.3]]))
    with pytest.raises(ValueError, match=r"r = 0.995 .* GAP_MIN"):
        graded_mesh(polyline([[0, 0], [0, 0.995], [-0.2, 0.9]]))
    with pytest.raises(ValueError, match="inside the tube"):
        graded_mesh(polyline([[0, 0], [0, 1.0]]))
    with pytest.raises(ValueError, match="grading"):
        GradedSpec(grading=1.2)
    # the rim need not lie on the inner tube's radius, but must keep clear of the tube
    free = graded_mesh(obstacle_curve(0.4), inner=InnerWall(0.5, 0.1, 2.0))
    assert free.quality()["min_angle_deg"] >= MIN_ANGLE_DEG
    with pytest.raises(TubeContact, match=r"crosses the inner tube \(r = 0.3 Rc\) at x = 0 "):
        graded_mesh(obstacle_curve(0.4), inner=InnerWall(0.3, 0.0, 2.0))
    with pytest.raises(TubeContact, match=r"within 0.005 Rc .* lip at \(x, r\) = \(0.005, 0.4\)"):
        graded_mesh(obstacle_curve(0.4), inner=InnerWall(0.4, 0.005, 2.0))
    with pytest.raises(TubeContact, match=r"within 0.008 Rc .* wall, from its rim"):
        graded_mesh(polyline([[0, 0], [0, 0.3], [1.0, 0.492]]), inner=InnerWall(0.5, 0.1, 2.0))
    with pytest.raises(ValueError, match=r"upstream of the outlet"):
        graded_mesh(polyline([[0, 0], [0, 0.3], [2.5, 0.35]]), inner=InnerWall(0.5, 0.1, 2.0))


# ---------------------------------------------------------------- moving the obstacle


def test_move_keeps_topology_and_the_drag_of_a_fresh_mesh():
    """A 60 deg cap pushed to a strongly flattened one (x * 0.3), in one move."""
    from skfsi.mesh.motion import MOVE_MIN_ANGLE_DEG

    rest = graded_mesh(flattened(squash=1.0))
    target = flattened(squash=0.3)
    moved = rest.move_obstacle(target)
    assert not moved.remeshed
    assert np.array_equal(moved.mesh.t, rest.mesh.t)
    for name, facets in rest.mesh.boundaries.items():
        assert np.array_equal(moved.mesh.boundaries[name], facets)
    assert moved.quality()["min_angle_deg"] >= MOVE_MIN_ANGLE_DEG
    # the obstacle's nodes are on the new curve, the rim on its rim
    up = np.unique(moved.mesh.facets[:, moved.mesh.boundaries["obstacle_up"]])
    pts = target.points
    x = np.interp(moved.mesh.p[1, up], pts[:, 1], pts[:, 0])
    assert np.abs(moved.mesh.p[0, up] - x).max() < 1e-3 * target.length
    assert np.any(np.all(np.isclose(moved.mesh.p.T, target.rim), axis=1))
    fresh = solve_stokes(graded_mesh(target)).gamma
    assert solve_stokes(moved).gamma == pytest.approx(fresh, rel=1e-3)


def test_moves_in_steps_keep_the_mesh_and_remesh_when_forced():
    """Flattened in steps to 0.1 of its depth, the 60 deg cap keeps its mesh (the elastic
    extension from the reference shape: angles 16.1-133 deg at 0.1, 15.1-134 at 0.05,
    measured)."""
    from skfsi.mesh.motion import MOVE_MAX_ANGLE_DEG, MOVE_MIN_ANGLE_DEG

    start = graded_mesh(flattened(squash=1.0))
    tube = start
    for squash in (0.8, 0.6, 0.4, 0.2, 0.1):
        tube = tube.move_obstacle(flattened(squash=squash))
        assert not tube.remeshed and np.array_equal(tube.mesh.t, start.mesh.t)
        q = tube.quality()
        assert q["min_angle_deg"] >= MOVE_MIN_ANGLE_DEG and q["max_angle_deg"] <= MOVE_MAX_ANGLE_DEG
    # a bound no moved mesh meets forces a fresh mesh, with a new topology
    fresh = tube.move_obstacle(flattened(squash=0.06), min_angle_deg=89.0)
    assert fresh.remeshed and fresh.quality()["min_angle_deg"] >= MIN_ANGLE_DEG


def test_resolve_after_a_move_reuses_the_factors():
    from skfsi.flow import StokesSolver

    tube = graded_mesh(flattened(squash=1.0))
    solver = StokesSolver(tube)
    solver.solve()
    moved = tube.move_obstacle(flattened(squash=0.97))
    sol = solver.solve(moved)
    assert solver.factorisations == 1 and solver.solves == 2
    assert sol.gamma == pytest.approx(solve_stokes(moved).gamma, rel=1e-8)


def test_move_with_an_inner_tube_and_bad_moves():
    curve, inner = valve(False)
    tube = graded_mesh(curve, inner=inner)
    R = 0.76 / math.sin(math.radians(38))
    moved = tube.move_obstacle(cap(R, math.radians(38)))
    assert np.array_equal(moved.mesh.t, tube.mesh.t) and not moved.remeshed
    tube_nodes = np.unique(tube.mesh.facets[:, tube.mesh.boundaries["inner_tube"]])
    assert np.array_equal(moved.mesh.p[:, tube_nodes], tube.mesh.p[:, tube_nodes])
    with pytest.raises(ValueError, match="of itself"):
        tube.move_obstacle(polyline([[0, 0], [0, 0.5], [-0.3, 0.5], [-0.3, 0.3], [-0.004, 0.3]]))
    with pytest.raises(ValueError, match="meshed length"):
        tube.move_obstacle(polyline([[0, 0], [tube.x_out + 0.1, 0.76]]))
    with pytest.raises(TubeContact, match="crosses the inner tube"):
        tube.move_obstacle(polyline([[0, 0], [0, 0.5], [inner.x_start + 0.5, 0.9]]))


# ---------------------------------------------------------------- accuracy target

#: Converged Gamma (validation/flow_convergence.py, +- 3e-8 relative) and, for the 40 deg
#: cap, its shear part (+- 2e-6).
GAMMA_HEMISPHERE_06 = 7.6716555
CAP40 = (5.5236185, 0.531419)
#: The delta = 0.9 hemisphere (validation/flow_convergence.py, +- 2.4e-7 relative).
GAMMA_HEMISPHERE_09 = 194.64389


def test_disk_drag_is_all_pressure_and_the_parts_sum_to_the_drag():
    from skfsi.flow.accuracy import drag_parts

    sol = solve_stokes(graded_mesh(obstacle_curve(0.6)))
    pressure, shear = drag_parts(sol)
    # the viscous traction on a flat no-slip face has no normal component
    assert abs(shear) < 1e-10 * sol.drag
    for method in ("projected", "viscous", "pressure"):
        assert sum(drag_parts(sol, method)) == pytest.approx(sol.drag, rel=1e-12)
    with pytest.raises(ValueError, match="method"):
        drag_parts(sol, "nodal")


def test_cap_shear_part_converges_with_the_reaction():
    """The projected split of the 40 deg cap: its shear part to ~1e-4 of Gamma.

    The structured default mesh's traction integrals were off by +6 % in the shear.
    """
    from skfsi.flow.accuracy import drag_parts

    gamma, shear_ref = CAP40
    errors = []
    for size in (1.41, 1.0):
        sol = solve_stokes(
            graded_mesh(obstacle_curve(0.6, math.radians(40)), GradedSpec(size=size))
        )
        errors.append(abs(drag_parts(sol)[1] / (16 * 0.6) - shear_ref) / gamma)
    assert errors[1] < 2e-4 and errors[1] < errors[0]


@pytest.mark.parametrize(
    "theta_deg, converged", [(None, GAMMA_DISK_06), (90.0, GAMMA_HEMISPHERE_06)]
)
def test_drag_to_tolerance_bounds_its_error(theta_deg, converged):
    """One mesh; ``gamma`` is the adjoint-corrected drag, its estimate's effectivity index
    (estimate / true error) in [1, 3] (1.21 and 2.08 measured, flow_effectivity.csv);
    the uncorrected drag's too (1.29 and 1.60), and it is 7x and 19x further off.

    Fails on the code before issue 23, where ``gamma`` was the uncorrected drag: its error
    on the 1e-3 mesh, 1.7e-3 / 1.5e-4 here, is above the corrected one's estimate."""
    from skfsi.flow.accuracy import drag_to_tolerance

    theta = None if theta_deg is None else math.radians(theta_deg)
    res = drag_to_tolerance(0.6, theta, rtol=1e-3)
    true = abs(res.gamma / converged - 1)
    assert true <= res.gamma_error_estimate <= min(3 * true, 1e-3)
    true_u = abs(res.gamma_uncorrected / converged - 1)
    assert true_u <= res.gamma_uncorrected_error_estimate <= 3 * true_u
    assert true_u > 5 * true
    assert res.gamma_corrected == res.gamma
    assert len(res.history) == 1
    d = res.as_dict()
    keys = {"gamma", "gamma_error_estimate", "gamma_corrected", "gamma_uncorrected"}
    keys |= {"gamma_uncorrected_error_estimate", "gamma_pressure", "gamma_shear"}
    assert keys | {"mesh_min_angle_deg", "dofs", "seconds"} <= set(d)
    # the parts split the mesh's own drag (the consistent reaction)
    assert d["gamma_pressure"] + d["gamma_shear"] == pytest.approx(
        d["gamma_uncorrected"], rel=1e-12
    )
    assert d["mesh_min_angle_deg"] >= MIN_ANGLE_DEG


def test_drag_to_tolerance_refines_by_its_indicators(monkeypatch):
    """The delta = 0.6 disk at rtol = 1e-4 with the first mesh aimed 8x too coarse
    (``AIM``): its estimate misses, the second mesh, sized by the indicators, meets it:
    the true error below the estimate, the estimate below rtol and within 4x of the
    error (6.2e-6 and 3.4x measured: the refined mesh overshoots rtol 5x).

    The refined mesh keeps the mesher's angles, and says nothing: the size scale of the
    refinement is graded (``graded_sizes``, the field's envelope); ungraded it left a
    0.6 deg triangle next to the curved face, silently."""
    import warnings

    import skfsi.flow.accuracy as accuracy
    from skfsi import SkfsiWarning

    monkeypatch.setattr(accuracy, "AIM", 8.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SkfsiWarning)
        res = accuracy.drag_to_tolerance(0.6, rtol=1e-4)
    assert len(res.history) >= 2 and res.history[0]["estimate"] > 1e-4
    true = abs(res.gamma / GAMMA_DISK_06 - 1)
    assert true <= res.gamma_error_estimate <= min(4 * true, 1e-4)
    assert res.mesh_min_angle_deg >= MIN_ANGLE_DEG


def test_a_mesh_outside_the_validated_angles_warns(monkeypatch):
    """A fresh graded mesh whose angles leave ``WARN_ANGLES_DEG`` says so (here the bounds
    are moved inside the mesh's own 20-130 deg to make it happen)."""
    import skfsi.mesh.delaunay as delaunay
    from skfsi import SkfsiWarning

    curve = obstacle_curve(0.6, math.radians(40))
    monkeypatch.setattr(delaunay, "WARN_ANGLES_DEG", (45.0, 100.0))
    with pytest.warns(SkfsiWarning, match="validated: 20-130 deg"):
        graded_mesh(curve, GradedSpec(size=2.0))


def test_graded_sizes_grow_at_most_by_the_slope():
    """The graded sizes are the largest below the asked ones that grow at most by
    ``growth`` per unit distance between neighbouring triangles."""
    from skfem import MeshTri

    from skfsi.mesh import graded_sizes

    m = MeshTri.init_tensor(np.linspace(0, 1, 21), np.linspace(0, 1, 21))
    c = m.p[:, m.t].mean(axis=1)
    asked = np.where(c[0] < 0.5, 1.0, 1e-3)
    H = graded_sizes(m, asked, 0.5)
    assert np.all(H <= asked) and H.min() == 1e-3
    a, b = m.f2t[:, m.f2t[1] >= 0]
    assert np.all(np.abs(H[a] - H[b]) <= 0.5 * np.hypot(*(c[:, a] - c[:, b])) * (1 + 1e-9))
    # the largest such: the exact distance to the fine half along the graph, times 0.5
    assert H[np.argmin(np.abs(c[0] - 0.1) + np.abs(c[1] - 0.5))] > 0.15


@pytest.mark.parametrize(
    "name, converged",
    [("graded_disk_delta0.6", GAMMA_DISK_06), ("graded_cap_theta90_delta0.6", GAMMA_HEMISPHERE_06)],
)
def test_graded_reference_meshes_keep_their_faces_and_drag(name, converged):
    from pathlib import Path

    from skfsi.mesh import read_vtu, tube_from_mesh

    mesh, _ = read_vtu(str(Path(__file__).parents[1] / "meshes" / f"{name}.vtu"))
    tube = tube_from_mesh(mesh)
    assert tube.quality()["min_angle_deg"] >= MIN_ANGLE_DEG
    assert {"obstacle_up", "obstacle_down", "inlet", "outlet", "wall", "axis"} <= set(
        mesh.boundaries
    )
    assert abs(solve_stokes(tube).gamma / converged - 1) < 2e-4


def test_opening_the_sealed_valve_remeshes():
    closed, inner = valve(True)
    tube = graded_mesh(closed, inner=inner)
    R = 0.76 / math.sin(math.radians(40))
    opened = tube.move_obstacle(cap(R, math.radians(40)))  # rim upstream: the seal opens
    assert opened.remeshed
    up = np.unique(opened.mesh.facets[:, opened.mesh.boundaries["obstacle_up"]])
    down = np.unique(opened.mesh.facets[:, opened.mesh.boundaries["obstacle_down"]])
    assert len(np.intersect1d(up, down)) == 1  # the open cap's rim is shared again


@pytest.mark.parametrize("n_arms", [1, 3])
def test_a_rosettes_rings_follow_a_similarity_of_its_tip_and_arms(n_arms):
    """The rings of a rosette (skfsi.mesh.motion._RingMap, every ring at once) move by the
    similarity that moves its tip and its arms' crossings: a rotation by 0.3 rad, a
    scale of 0.7 and a shift, to round-off, with one arm and with three."""
    from skfsi.mesh.delaunay import RosetteNodes
    from skfsi.mesh.motion import _move_rings

    ang = np.linspace(0.0, 2 * np.pi, 12, endpoint=False) + 0.05
    pts, rings = [np.array([[0.2], [0.5]])], []
    for k, rad in enumerate((0.04, 0.02, 0.01)):
        pts.append(pts[0] + rad * np.vstack([np.cos(ang + 0.1 * k), np.sin(ang + 0.1 * k)]))
        rings.append(np.arange(1 + 12 * k, 13 + 12 * k))
    old = np.hstack(pts)
    arms = [np.array([ring[i] for ring in rings]) for i in (0, 4, 7)[:n_arms]]
    rosette = RosetteNodes(0, rings, arms)
    c, s = math.cos(0.3), math.sin(0.3)
    A = 0.7 * np.array([[c, -s], [s, c]])
    shift = np.array([[0.05], [-0.02]])
    exact = A @ (old - old[:, :1]) + old[:, :1] + shift
    new = old + 1.0  # ring nodes anywhere before the move
    held = np.concatenate([[0], *arms])
    new[:, held] = exact[:, held]
    _move_rings(new, old, rosette)
    assert np.abs(new - exact).max() < 1e-14


def _ccw(p, t):
    """Twice the signed areas of triangles t (m, 3) of points p (n, 2)."""
    return orientation(p.T, t.T)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_edge_flips_after_a_move_give_qhulls_delaunay_triangulation(seed):
    """The mesher's flips (skfsi.mesh.kernels.flip_to_delaunay, numpy rounds since issue
    23) repair a triangulation whose 300 points moved, without turning a triangle over
    (the hull's held), into the Delaunay triangulation qhull builds from nothing (points
    in general position: one triangulation), every triangle counter-clockwise, no point
    inside a triangle's circumcircle; a triangulation that a larger move turned over is
    refused."""
    from scipy.spatial import Delaunay

    from skfsi.mesh.kernels import flip_to_delaunay

    rng = np.random.default_rng(seed)
    p = rng.random((300, 2))
    t0 = Delaunay(p).simplices
    t0[_ccw(p, t0) < 0] = t0[_ccw(p, t0) < 0][:, [0, 2, 1]]
    far = p + rng.normal(scale=0.03, size=p.shape)
    assert (_ccw(far, t0) <= 0).any() and flip_to_delaunay(far, t0, 10_000)[1] is False
    step = rng.normal(size=p.shape)
    step[np.unique(Delaunay(p).convex_hull)] = 0.0  # the flips keep the region meshed
    scale = 0.01
    while not (_ccw(p + scale * step, t0) > 0).all():  # the largest move of 0.01 / 2^k
        scale /= 2  # that keeps the triangles turned the same way
    moved = p + scale * step
    t, ok = flip_to_delaunay(moved, t0, 10_000)
    assert ok and (_ccw(moved, t) > 0).all()
    as_set = lambda tri: {tuple(sorted(r)) for r in tri.tolist()}  # noqa: E731
    assert as_set(t) == as_set(Delaunay(moved).simplices) != as_set(t0)  # it flipped
    a, b, c = moved[t[:, 0]], moved[t[:, 1]], moved[t[:, 2]]
    # circumcentres: |x - a|^2 = |x - b|^2 = |x - c|^2
    rhs = np.stack([(b**2 - a**2).sum(1), (c**2 - a**2).sum(1)], axis=1)
    centre = np.linalg.solve(2 * np.stack([b - a, c - a], axis=1), rhs[..., None])[..., 0]
    radius = np.linalg.norm(a - centre, axis=1)
    gap = np.linalg.norm(moved[None, :, :] - centre[:, None, :], axis=2) - radius[:, None]
    assert gap.min() > -1e-9


def test_polyline_arclength_is_the_projections_arclength():
    """The arclength along a polyline of its vertices, its chords' midpoints and points
    off it: that of their nearest point on it (brute force, point by point)."""
    from skfsi.geometry import polyline_arclength

    rng = np.random.default_rng(3)
    pts = np.cumsum(rng.normal(size=(40, 2)), axis=0)
    ab = pts[1:] - pts[:-1]
    s_v = np.concatenate([[0.0], np.cumsum(np.linalg.norm(ab, axis=1))])
    q = np.vstack([pts, 0.5 * (pts[1:] + pts[:-1]), rng.normal(size=(1200, 2)) * 5])
    brute = []
    for x in q:
        tt = np.clip(((x - pts[:-1]) * ab).sum(1) / (ab**2).sum(1), 0.0, 1.0)
        k = np.argmin(np.linalg.norm(pts[:-1] + tt[:, None] * ab - x, axis=1))
        brute.append(s_v[k] + tt[k] * (s_v[k + 1] - s_v[k]))
    got = polyline_arclength(pts, q)
    assert np.allclose(got, brute, rtol=0.0, atol=1e-12)
    assert np.allclose(got[:40], s_v, rtol=0.0, atol=1e-12)

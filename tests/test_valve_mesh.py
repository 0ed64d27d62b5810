"""The graded mesher's sealed valve with a flap: the cap on the lip by its face (T-junction).

The inverted cap's rim lies beyond the inner tube's radius, so the lip touches its face:
the cap up to the lip and the tube are one wall whose inside (the closed tube) is not
meshed, the cap beyond the lip is a flap in the annulus.
"""

import logging
import math

import numpy as np
import pytest
from scipy.integrate import trapezoid  # numpy < 2 has no np.trapezoid

from skfsi.flow import FlowDomain, solve_stokes
from skfsi.geometry import polyline
from skfsi.mesh import MAX_ANGLE_DEG, MIN_ANGLE_DEG, GradedSpec, InnerWall, TubeContact
from skfsi.mesh.quality import orientation

logging.getLogger("skfem").setLevel(logging.ERROR)


def sealed_by_face(delta=0.64, xi=0.6, theta_deg=40.0, L=4.0, n=300, tilt=0.0):
    """The rigid inverted cap of rim radius ``delta`` resting on a lip of radius ``xi``.

    The lip is placed on the face (a vertex there); ``tilt`` bends the flap downstream
    (its x grows by ``tilt`` times its radial extent beyond the lip).
    """
    theta = math.radians(theta_deg)
    R = delta / math.sin(theta)
    s_i = math.asin(xi / R)
    s = np.unique(np.concatenate([np.linspace(0.0, theta, n), [s_i]]))
    x, r = R * (1.0 - np.cos(s)), R * np.sin(s)
    x = x + tilt * np.maximum(r - xi, 0.0)
    x_lip = R * (1.0 - math.cos(s_i))
    return polyline(np.column_stack([x, r])), InnerWall(xi, x_lip, x_lip + L)


def closed_tube(tm, inner):
    """Which mesh vertices lie strictly inside the closed tube (they should not exist)."""
    x, r = tm.mesh.p
    curve = tm.curve.points
    k = inner.junction(tm.curve)
    # inside: r < Ri, downstream of the cap's part up to the lip
    x_cap = np.interp(r, curve[: k + 1, 1], curve[: k + 1, 0])
    return (r < inner.Ri - 1e-9) & (x > x_cap + 1e-9) & (x < inner.x_end - 1e-9) & (r > 1e-9)


@pytest.mark.parametrize(
    "delta,theta_deg,tilt",
    [(0.64, 40.0, 0.0), (0.7, 53.0, 0.0), (0.64, 40.0, 0.5), (0.7, 53.0, 0.5)],
)
def test_junction_mesh_quality_and_boundaries(delta, theta_deg, tilt):
    curve, inner = sealed_by_face(delta=delta, theta_deg=theta_deg, tilt=tilt)
    k = inner.junction(curve)
    assert k is not None and 0 < k < len(curve.points) - 1
    tm = FlowDomain(inner).mesh(curve)
    q = tm.quality()
    # the wedge between the flap and the tube bounds the angles of the triangles in it
    d = curve.points[k + 1] - curve.points[k]
    wedge = math.degrees(math.atan2(d[1], d[0]))
    assert q["min_angle_deg"] >= min(MIN_ANGLE_DEG, 0.5 * wedge)
    assert q["max_angle_deg"] <= MAX_ANGLE_DEG
    assert np.all(orientation(tm.mesh.p, tm.mesh.t) != 0.0)
    # nothing meshed inside the closed tube; the fluid's area is the tube less it
    assert not closed_tube(tm, inner).any()
    area = 0.5 * np.abs(orientation(tm.mesh.p, tm.mesh.t)).sum()
    pts = curve.points[: k + 1]
    cap_area = trapezoid(inner.x_start - pts[:, 0], pts[:, 1])  # between cap and lip plane
    closed = inner.Ri * (inner.x_end - inner.x_start) + cap_area
    full = 1.0 * (tm.x_out - tm.x_in)
    # (the mesh's wall is the chords between its boundary nodes: O(h^2 kappa) off the curve)
    assert area == pytest.approx(full - closed, rel=1e-5)
    b = tm.mesh.boundaries
    up, down, tube = (
        tm.mesh.facets[:, b[n]] for n in ("obstacle_up", "obstacle_down", "inner_tube")
    )
    P = inner.lip
    # obstacle_up runs from the pole to the rim, obstacle_down is the flap only
    s_up = tm.curve.locate(tm.mesh.p[:, up.ravel()].T)
    s_down = tm.curve.locate(tm.mesh.p[:, down.ravel()].T)
    s_lip = tm.curve.locate(P[None])[0]
    assert s_up.min() == pytest.approx(0.0, abs=1e-12)
    assert s_up.max() == pytest.approx(tm.curve.length, rel=1e-12)
    assert s_down.min() == pytest.approx(s_lip, abs=1e-12)
    assert s_down.max() == pytest.approx(tm.curve.length, rel=1e-12)
    # the tube's wall starts at the lip, seen from the annulus only
    xt, rt = tm.mesh.p[:, tube.ravel()]
    assert np.allclose(rt, inner.Ri) and xt.min() == pytest.approx(inner.x_start, abs=1e-12)
    # the lip is one node per side of the flap: two copies, both on the lip
    at_lip = np.flatnonzero(np.hypot(*(tm.mesh.p - P[:, None])) < 1e-12)
    assert len(at_lip) == 2
    # the rim: one node, both faces
    at_rim = np.flatnonzero(np.hypot(*(tm.mesh.p - tm.curve.rim[:, None])) < 1e-12)
    assert len(at_rim) == 1


def test_junction_flow_conserves_mass_and_matches_the_rim_sealed_valve():
    """Stokes in the annulus only: all the flow leaves through the annulus, and the
    pressure drop is that of the rigid valve sealed at its rim (the same closed tube) to
    within the entrance loss of a cap whose rim reaches 0.04 Rc further out."""
    curve, inner = sealed_by_face(delta=0.62, xi=0.6, L=4.0)
    sol = solve_stokes(FlowDomain(inner).mesh(curve))
    from skfem import FacetBasis

    tm = sol.tube
    out = tm.mesh.boundaries["outlet"]
    fb = FacetBasis(tm.mesh, sol.basis_u.elem, facets=out, intorder=6)
    u = fb.interpolate(sol.u)
    r = np.asarray(fb.global_coordinates())[1]
    flux = float(np.sum(u[0] * r * fb.dx)) * 2 * np.pi
    assert flux == pytest.approx(math.pi / 2, rel=1e-8)  # the inlet's Poiseuille flux
    assert np.all(r > inner.Ri - 1e-12)  # the outlet is the annulus only
    # the jump of the pressure drop over L against eq. 4's annulus (L-differenced)
    drops = []
    for L in (4.0, 8.0):
        c, inn = sealed_by_face(delta=0.62, xi=0.6, L=L)
        drops.append(solve_stokes(FlowDomain(inn).mesh(c)).pressure_drop())
    xi = 0.6
    A = 1 - xi**4 - (1 - xi**2) ** 2 / math.log(1 / xi)
    per_length = 8 * (math.pi / 2) / (math.pi * A)  # annular Poiseuille gradient at Q = pi/2
    assert (drops[1] - drops[0]) / 4.0 == pytest.approx(per_length, rel=1e-4)


def test_junction_mesh_moves_with_the_lip_fixed():
    curve, inner = sealed_by_face(delta=0.64, theta_deg=40.0)
    domain = FlowDomain(inner)
    tm = domain.mesh(curve)
    k = inner.junction(curve)
    # the flap bends downstream, the inner part deepens a little: the lip stays a vertex
    pts = curve.points.copy()
    r = pts[:, 1]
    pts[:k, 0] += 0.01 * np.sin(np.pi * r[:k] / inner.Ri)
    pts[k + 1 :, 0] += 0.3 * (r[k + 1 :] - inner.Ri)
    moved = domain.move(tm, polyline(pts))
    assert not moved.remeshed
    assert np.array_equal(moved.mesh.t, tm.mesh.t)
    P = inner.lip
    assert np.sum(np.hypot(*(moved.mesh.p - P[:, None])) < 1e-12) == 2
    fresh = domain.mesh(polyline(pts))
    a, b = solve_stokes(moved), solve_stokes(fresh)
    assert a.drag == pytest.approx(b.drag, rel=2e-4)
    # opening the seal (the face off the lip) changes the topology: a fresh mesh
    off = polyline(curve.points - np.array([0.05, 0.0]))
    opened = domain.move(tm, off)
    assert opened.remeshed and "obstacle_down" in opened.mesh.boundaries


def test_junction_refuses_a_flap_or_cap_in_the_tube():
    curve, inner = sealed_by_face(delta=0.64, theta_deg=40.0)
    k = inner.junction(curve)
    pts = curve.points.copy()
    # the flap turned back into the tube: downstream of the lip and below r = Ri
    pts[k + 1 :, 1] = inner.Ri - 0.5 * (pts[k + 1 :, 1] - inner.Ri)
    pts[k + 1 :, 0] = inner.x_start + (np.arange(len(pts) - k - 1) + 1) * 1e-3
    with pytest.raises(TubeContact, match="flap"):
        FlowDomain(inner).mesh(polyline(pts))
    # the flap bent back down onto the tube's wall
    x0, Ri = inner.x_start, inner.Ri
    flap = np.array([[x0, Ri + 0.02], [x0 + 0.1, Ri + 0.02], [x0 + 0.2, Ri + 0.004]])
    pts = np.vstack([curve.points[: k + 1], flap])
    with pytest.raises(TubeContact, match="flap"):
        FlowDomain(inner).mesh(polyline(pts))
    # the cap's part before the lip lies along the tube's wall inside it
    loop = np.array([[0.0, 0.0], [0.1, 0.2], [x0 + 0.3, 0.3], [x0 + 0.25, Ri - 0.01]])
    pts = np.vstack([loop, curve.points[k:]])
    with pytest.raises(TubeContact, match="before the lip meets the inner tube's wall"):
        FlowDomain(inner).mesh(polyline(pts))
    # ... which it may enter at a wider angle: the face resting on the lip's edge
    loop[-1] = [x0 + 0.05, Ri - 0.05]
    tm = FlowDomain(inner).mesh(polyline(np.vstack([loop, curve.points[k:]])))
    assert not closed_tube(tm, inner).any() and tm.quality()["min_angle_deg"] > 10.0


def test_junction_on_the_default_lip_of_a_coarser_size():
    """A size factor 2 mesh of the same sealed cap keeps the bounds and the topology."""
    curve, inner = sealed_by_face(delta=0.64, theta_deg=40.0)
    tm = FlowDomain(inner, GradedSpec(size=2.0)).mesh(curve)
    q = tm.quality()
    assert q["min_angle_deg"] >= MIN_ANGLE_DEG and q["max_angle_deg"] <= MAX_ANGLE_DEG
    assert not closed_tube(tm, inner).any()


def _window(a, size=1.0):
    """The flow of the rigid inverted cap of ``sealed_by_face`` moved ``a`` (Rc) upstream,
    off its lip: a window between its face and the lip. Returns the solution, the domain
    and the window's throat (the lip and the face's nearest point)."""
    from skfsi.geometry import Curve

    curve, inner = sealed_by_face(delta=0.64, xi=0.6, L=4.0)
    moved = Curve(curve.points - np.array([a, 0.0]))
    domain = FlowDomain(inner, GradedSpec(size=size)).with_window()
    sol = solve_stokes(domain.mesh(moved, keep=False))
    p = moved.points
    seg_a, seg_b = p[:-1], p[1:]
    ab = seg_b - seg_a
    t = np.clip(np.sum((inner.lip - seg_a) * ab, axis=1) / np.sum(ab * ab, axis=1), 0.0, 1.0)
    foot = seg_a + t[:, None] * ab
    k = int(np.argmin(np.hypot(*(foot - inner.lip).T)))
    return sol, domain, inner.lip, foot[k]


def test_the_window_conserves_its_flow_and_its_leak_falls_like_the_gap_squared():
    """The lifted valve's window (the gap g between the cap's face and the inner tube's
    zero-thickness lip), meshed far below GAP_MIN: (i) what enters the window leaves it,
    the flux through its throat equals the inner tube's at the outlet; (ii) the window's
    resistance grows like g^-2 (the knife-edge lip: the only length near it is g, so
    dp = C mu q / g^2; the lubrication law g^-3 is a seat of length >> g), in series with
    the tube and in parallel with the annulus: the leak share tends to A g^2, measured
    here to converge as g closes (share / g^2 within 0.5 % between g = 5e-4 and 2.5e-4
    Rc) and under mesh refinement (size 1 within 0.5 % of 0.71)."""
    from skfsi.coupling.valve import tube_share

    shares, gaps = [], []
    for a in (2e-3, 1e-3, 5e-4, 2.5e-4):
        sol, domain, lip, foot = _window(a)
        g = float(np.hypot(*(foot - lip)))
        assert g == pytest.approx(domain.lip_gap(sol.tube.curve), rel=1e-12)
        share = tube_share(sol, domain.inner)
        # the throat: the flux of u . nu r across the segment lip -> face
        d = (foot - lip) / g
        nu = np.array([d[1], -d[0]])
        ell = np.linspace(1e-3 * g, (1 - 1e-3) * g, 801)
        pts = lip[:, None] + d[:, None] * ell[None]
        bases, idx = sol.basis_u.split_bases(), sol.basis_u.split_indices()
        ux, ur = (b.probes(pts) @ sol.u[i] for b, i in zip(bases, idx, strict=True))
        throat = -float(trapezoid((ux * nu[0] + ur * nu[1]) * pts[1], ell))
        # per radian at unit speed the inlet carries 1/4: the tube's share of it; to
        # Taylor-Hood's discrete mass balance, a fraction of the window's flow
        assert throat == pytest.approx(0.25 * share, rel=1e-2)
        shares.append(share)
        gaps.append(g)
    gaps, shares = np.array(gaps), np.array(shares)
    slopes = np.diff(np.log(shares)) / np.diff(np.log(gaps))
    assert slopes == pytest.approx(2.0, abs=5e-3)  # measured 2.0007, 2.0017, 1.9985
    A = shares / gaps**2  # measured 28.90, 28.89, 28.85, 28.89 Rc^-2
    assert abs(A[-1] - A[-2]) < 5e-3 * A[-1]

    # the window's mesh converges (measured A at g = 4e-4 Rc for size 2, 1.41, 1, 0.71,
    # 0.5: 30.06, 28.95, 28.85, 28.92, 28.95): within 0.5 % from size 1.41 on
    def A_at(size):
        sol, domain, lip, foot = _window(5e-4, size=size)
        return tube_share(sol, domain.inner) / float(np.hypot(*(foot - lip))) ** 2

    coarse, fine = A_at(2.0), A_at(0.71)
    assert fine == pytest.approx(A[2], rel=5e-3)
    assert abs(coarse - fine) > abs(A[2] - fine)  # the coarse mesh is further off


def test_a_fresh_mesh_beyond_the_angle_bounds_is_moved_while_it_keeps_its_angles():
    """A fresh mesh whose own worst angle is below MOVE_MIN_ANGLE_DEG (the coupled sealed
    valve's junction meshes come out at 10-12 deg) is moved, not remeshed, while the move
    loses less than MOVE_SLACK_DEG of it (before, every move of it was refused and the
    junction was remeshed at ~1 s a state)."""
    from skfsi.mesh.motion import MOVE_MIN_ANGLE_DEG, MOVE_SLACK_DEG
    from skfsi.mesh.quality import angles

    curve, inner = sealed_by_face(delta=0.64, theta_deg=40.0)
    domain = FlowDomain(inner)
    tm = domain.mesh(curve, keep=False)
    m = tm.mesh
    # one interior vertex far from the obstacle pulled towards a neighbour: a flat triangle
    on_boundary = np.unique(m.facets[:, m.boundary_facets()])
    far = np.hypot(*(m.p - np.array([[3.0], [0.3]])))
    far[on_boundary] = np.inf
    i = int(np.argmin(far))
    j = next(v for v in m.t[:, np.flatnonzero((m.t == i).any(axis=0))[0]] if v != i)
    m.p[:, i] += 0.55 * (m.p[:, j] - m.p[:, i])
    worst = float(np.degrees(angles(m.p, m.t)).min())
    assert worst < MOVE_MIN_ANGLE_DEG - 2 * MOVE_SLACK_DEG
    k = inner.junction(curve)
    pts = curve.points.copy()
    pts[k + 1 :, 0] += 1e-3 * (pts[k + 1 :, 1] - inner.Ri)  # the flap bends a little
    moved = domain.move(tm, polyline(pts))
    assert not moved.remeshed
    assert float(np.degrees(angles(moved.mesh.p, moved.mesh.t)).min()) > worst - MOVE_SLACK_DEG

"""Unilateral contact of the shell with the valve's lip (skfsi.shell.contact)."""

import math

import numpy as np
import pytest

from skfsi.scene import fig1c_scene
from skfsi.shell import PRESSURE, CapModel, is_bistable
from skfsi.shell.contact import ContactCap, Lip, closest_point, contact_equilibrium


@pytest.fixture(scope="module")
def inverted():
    """The Fig. 1c cap, its zero-load inverted state and the default lip (mirror of the
    undeformed rim): the inverted rim lies 0.02 R upstream of it, the face crosses
    r = Ri just short of it."""
    model = CapModel.from_shell(fig1c_scene().shell)
    ok, inv = is_bistable(model)
    assert ok
    th = model.theta
    return model, inv.q, Lip(1.0 - math.cos(th), math.sin(th))


def test_closest_point_and_the_gap_derivatives_match_finite_differences(inverted):
    model, q, lip = inverted
    cp = closest_point(model, q, lip)
    assert not cp.at_rim and model.s[0] < cp.s < model.theta
    # the gap is the normal distance: the lip lies on the -n (downstream) side
    X = np.array(model.position(q, np.array([cp.s]))).ravel()
    assert cp.gap == pytest.approx(np.hypot(*(X - lip.point)), rel=1e-10)
    assert cp.gap > 0.0
    b, H, dofs = cp.gap_gradient(), cp.gap_hessian(), cp.dofs()
    eps = 1e-6
    for k, i in enumerate(dofs):
        e = np.zeros_like(q)
        e[i] = eps
        plus, minus = closest_point(model, q + e, lip, cp.s), closest_point(model, q - e, lip, cp.s)
        assert (plus.gap - minus.gap) / (2 * eps) == pytest.approx(b[k], rel=1e-6, abs=1e-10)
        fd = (plus.gap_gradient() - minus.gap_gradient()) / (2 * eps)
        # the closest point moves with q: the Hessian carries that (and the curvature)
        assert np.max(np.abs(fd - H[:, k])) < 1e-5 * max(1.0, np.max(np.abs(H)))


def test_pressed_on_the_lip_the_contact_is_exact_and_complementary(inverted):
    """A uniform pressure pushes the inverted cap onto the lip: below the touching load
    the set stays open (f = 0, g > 0), above it the lip holds the shell (g = 0 to
    round-off, f > 0, growing with the load), and the point slides along the face."""
    model, q, lip = inverted
    loaded = model.loaded(PRESSURE)
    states = []
    force, lam0 = 0.0, 0.0
    for lam in (0.02, 0.05, 0.2, 0.5, 0.2, 0.02):
        st = contact_equilibrium(loaded, lip, q, lam, force0=force, lam0=lam0)
        states.append(st)
        q, force, lam0 = st.q, st.force, lam
        assert st.force >= 0.0 and st.gap >= -1e-12
        assert st.force * st.gap == pytest.approx(0.0, abs=1e-14)  # complementarity
        if st.active:
            assert abs(st.gap) < 1e-12  # no penetration beyond round-off
    assert [s.active for s in states] == [False, False, True, True, True, False]
    assert states[3].force > states[2].force > 0.0
    assert states[3].s < states[2].s  # the contact slides towards the pole as it presses
    # the same load from either side gives the same state (the path is reversible)
    assert states[4].force == pytest.approx(states[2].force, rel=1e-8)
    assert states[5].gap == pytest.approx(states[0].gap, rel=1e-8)


def test_the_pole_holds_the_pressure_and_the_lip_forces(inverted):
    """Axial balance: the pole's reaction equals the axial resultant of the pressure and
    the lip's ring force, to round-off; the lip's force is normal to the face."""
    model, q, lip = inverted
    loaded = model.loaded(PRESSURE)
    st = contact_equilibrium(loaded, lip, q, 0.5)
    cap = ContactCap(loaded, lip, True, st.s)
    r, g, _ = cap.evaluate(st.x, 0.5, tangent=False)
    assert np.max(np.abs(r[cap.free])) < 1e-10  # equilibrium with the multiplier
    reaction = cap.reactions(st.x, 0.5)[0]  # the pole's axial reaction
    # the external axial forces: the pressure's (load vector on the u_x value dofs) and
    # the lip's ring force f n (times the load scale c_p, as every force on the shell)
    # the pressure's axial resultant on the deformed cap: its virtual work on a unit
    # axial translation, c_p lam int phi phi' ds = c_p lam r_rim^2 / 2 (downstream)
    r_rim = math.sin(model.theta) + st.q[-2]
    pressure_axial = model.scale_of(PRESSURE) * 0.5 * r_rim**2 / 2.0
    lip_axial = cap.c_p * st.force * st.point.n[0]
    assert reaction == pytest.approx(-(pressure_axial + lip_axial), rel=1e-9)
    assert lip_axial < 0.0  # the lip pushes the cap upstream (-x)
    assert abs(st.point.n @ st.point.t) < 1e-14


def test_the_contact_refuses_a_lip_beyond_the_rim(inverted):
    model, q, _ = inverted
    far = Lip(0.5, 0.9)  # outside the rim's radius: the closest point is the rim
    cp = closest_point(model, q, far)
    assert cp.at_rim
    with pytest.raises(Exception, match="reached the rim"):
        ContactCap(model.loaded(PRESSURE), far, True).evaluate(np.append(q, 0.0), 0.1)
    with pytest.raises(ValueError, match="off the axis"):
        Lip(0.1, 0.0)


def test_the_rim_held_on_the_lip_balances_the_pole(inverted):
    """The rim's edge on the lip (RimPinCap): held there exactly, the pole's reaction the
    pressure's axial resultant plus the lip's force, and under a pressure pushing the cap
    downstream the lip pushes the rim back (f . n > 0)."""
    from skfsi.shell import newton_to_load
    from skfsi.shell.contact import RimPinCap

    model, q, _ = inverted
    x_rim, r_rim = np.array(model.position(q, np.array([model.theta]))).ravel()
    lip = Lip(x_rim + 0.005, r_rim)  # just downstream of the rim at rest
    loaded = model.loaded(PRESSURE)
    cap = RimPinCap(loaded, lip)
    x = newton_to_load(cap, np.concatenate([q, [0.0, 0.0]]), 0.0, 0.3)
    n = model.ndof
    X = np.array(model.position(x[:n], np.array([model.theta]))).ravel()
    assert np.hypot(*(X - lip.point)) < 1e-12
    f_n, f_t = cap.frame_force(x)
    assert f_n > 0.0
    r_rim_def = math.sin(model.theta) + x[n - 2]
    pressure_axial = model.scale_of(PRESSURE) * 0.3 * r_rim_def**2 / 2.0
    reaction = cap.reactions(x, 0.3)[0]
    assert reaction == pytest.approx(-(pressure_axial + cap.c_p * x[n]), rel=1e-7)


def test_the_face_contact_tends_to_the_mid_surface_contact_as_the_offset_vanishes(inverted):
    """The face's contact (the mid-surface offset by eps towards the lip) is the
    mid-surface's at eps = 0 and departs from it linearly in eps (the offset alone, the
    shell's stiffness held): the force and the shape converge at first order."""
    model, q, lip = inverted
    loaded = model.loaded(PRESSURE)
    ref = contact_equilibrium(loaded, lip, q, 0.5)
    assert ref.active
    diffs = []
    for eps in (4e-3, 2e-3, 1e-3):
        st = contact_equilibrium(loaded, lip, q, 0.5, offset=eps)
        assert st.active and abs(st.gap) < 1e-12  # the face on the lip
        assert st.point.gap == pytest.approx(eps, abs=1e-12)  # the mid-surface eps off it
        diffs.append((abs(st.force - ref.force), np.max(np.abs(st.q - ref.q))))
    for k in (0, 1):
        r1, r2 = diffs[0][k] / diffs[1][k], diffs[1][k] / diffs[2][k]
        assert r1 == pytest.approx(2.0, rel=0.05) and r2 == pytest.approx(2.0, rel=0.05)
    # the face touches the lip earlier: the lip holds more of the load
    assert contact_equilibrium(loaded, lip, q, 0.5, offset=4e-3).force > ref.force


def test_the_face_does_not_penetrate_the_lip_and_the_pole_balances(inverted):
    """Face contact (h/2 of the Fig. 1c shell) against a lip with a round edge: the
    mid-surface nowhere nearer the edge's centre than h/2 + rho, and the pole's axial
    reaction the pressure's plus the lip's, the force along the face's normal."""
    model, q, lip0 = inverted
    off = 0.5 * model.h_over_R
    lip = Lip(lip0.x + 0.004, lip0.r, 0.004)  # a 0.008 R wall, its front where lip0 was
    assert lip.front == pytest.approx(lip0.point)
    loaded = model.loaded(PRESSURE)
    st = contact_equilibrium(loaded, lip, q, 0.5, offset=off)
    assert st.active and abs(st.gap) < 1e-12
    s = np.linspace(model.s[0], model.theta, 4000)
    X = model.position(st.q, s)
    assert np.hypot(X[0] - lip.x, X[1] - lip.r).min() > off + lip.radius - 1e-10
    cap = ContactCap(loaded, lip, True, st.s, off)
    r, _, _ = cap.evaluate(st.x, 0.5, tangent=False)
    assert np.max(np.abs(r[cap.free])) < 1e-10
    r_rim = math.sin(model.theta) + st.q[-2]
    pressure_axial = model.scale_of(PRESSURE) * 0.5 * r_rim**2 / 2.0
    lip_axial = cap.c_p * st.force * st.point.n[0]
    assert cap.reactions(st.x, 0.5)[0] == pytest.approx(-(pressure_axial + lip_axial), rel=1e-9)


def _fd_check(cap, x, lam):
    """The bordered tangent of ``cap`` against central differences of its residual."""
    from skfsi.shell.banded import BW

    r0, _, K = cap.evaluate(x, lam)
    n = cap.problem.ndof
    dofs = list(range(n - 8, n)) + list(range(n, len(x)))
    eps = 1e-7
    worst = 0.0
    for j in dofs:
        e = np.zeros_like(x)
        e[j] = eps
        fd = (cap.evaluate(x + e, lam, False)[0] - cap.evaluate(x - e, lam, False)[0]) / (2 * eps)
        col = np.zeros(len(x))
        if j < n:
            lo, hi = max(0, j - BW), min(n, j + BW + 1)
            col[lo:hi] = K.K[BW + np.arange(lo, hi) - j, j]
            col[n:] = K.rows[:, j]
        else:
            col[:n] = K.cols[:, j - n]
            col[n:] = K.corner[:, j - n]
        free = np.concatenate([cap.problem.free, np.arange(n, len(x))])
        worst = max(worst, np.max(np.abs((fd - col)[free])) / max(1.0, np.max(np.abs(col))))
    return worst


def test_the_rim_corner_caps_have_consistent_tangents(inverted):
    """The rim's corner (offset h/2 along the normal, which turns with the slope dofs)
    on a sharp lip (RimPinCap) and on a round edge (RimRoundCap): residual derivatives
    by central differences match the bordered tangent."""
    from skfsi.shell.contact import RimPinCap, RimRoundCap, rim_corner

    model, q, _ = inverted
    off = 0.5 * model.h_over_R
    loaded = model.loaded(PRESSURE)
    c, dc, d2c, n_rim, t_rim, dofs = rim_corner(model, q, off)
    X = np.array(model.position(q, np.array([model.theta]))).ravel()
    assert c == pytest.approx(X - off * n_rim, abs=1e-14)
    assert abs(n_rim @ t_rim) < 1e-15
    pin = RimPinCap(loaded, Lip(c[0] + 1e-3, c[1]), off)
    assert _fd_check(pin, np.concatenate([q, [0.3, -0.1]]), 0.2) < 1e-6
    edge = Lip(c[0] + 0.01, c[1] - 0.002, 0.004)
    rnd = RimRoundCap(loaded, edge, off)
    assert _fd_check(rnd, np.append(q, 0.4), 0.2) < 1e-6


def test_the_rim_on_the_round_edge_balances_the_pole(inverted):
    """The corner held on the round edge: on its circle to round-off, the force along
    the edge's normal, the pole's reaction the pressure's plus the lip's."""
    from skfsi.shell import newton_to_load
    from skfsi.shell.contact import RimRoundCap, rim_corner

    model, q, _ = inverted
    off = 0.5 * model.h_over_R
    c = rim_corner(model, q, off)[0]
    rho = 0.004
    lip = Lip(c[0] + rho + 0.002, c[1], rho)  # the edge just downstream of the corner
    loaded = model.loaded(PRESSURE)
    cap = RimRoundCap(loaded, lip, off)
    lam = 0.02  # (under more the corner climbs the edge's outer side, e . t > 0: the
    # face would touch it there, out of the corner's cone)
    x = newton_to_load(cap, np.append(q, 0.0), 0.0, lam)
    n = model.ndof
    c1 = rim_corner(model, x[:n], off)[0]
    assert np.hypot(*(c1 - lip.point)) == pytest.approx(rho, abs=1e-10)  # Newton's tolerance
    assert x[n] > 0.0  # the edge pushes the rim back upstream
    e = cap.direction(x[:n])
    f_n, f_t = cap.frame_force(x)
    assert f_n > 0.0 and f_t < 0.0  # in the corner's normal cone
    r_rim = math.sin(model.theta) + x[n - 2]
    pressure_axial = model.scale_of(PRESSURE) * lam * r_rim**2 / 2.0
    reaction = cap.reactions(x, lam)[0]
    assert reaction == pytest.approx(-(pressure_axial + cap.c_p * x[n] * e[0]), rel=1e-7)

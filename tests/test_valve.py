"""The valve as one coupled system: the threshold with the inner tube, the sealed state,
the loop (skfsi.coupling.valve, skfsi loop). Coarse flow meshes (size factor 2) keep it
fast; the converged numbers are validation/valve_threshold.py's and valve_loop.py's."""

import json
import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from skfsi import InnerTube, fig1c_scene
from skfsi.cli import main
from skfsi.coupling import CouplingOptions, predict_threshold
from skfsi.coupling.valve import SealedCap, lip_of, predict_loop, valve_pressures
from skfsi.flow import FlowDomain, valve
from skfsi.mesh import GradedSpec
from skfsi.shell import CapModel, is_bistable

COARSE = GradedSpec(size=2.0)


def valve_scene(xi=0.6, gap=None, L=10.0, E_factor=1.0):
    sc = fig1c_scene()
    sc = replace(sc, shell=replace(sc.shell, E=sc.shell.E * E_factor))
    Rc = sc.channel.Rc
    return replace(sc, inner_tube=InnerTube.from_xi(xi, sc.channel, L * Rc, gap))


def _quiet(fn, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **kw)


@pytest.fixture(scope="module")
def sealed_fig1c():
    """The Fig. 1c cap sealed on the default lip (xi = delta) at 40 mL/min, level 3."""
    sc = valve_scene()
    S = sc.scales
    model = CapModel.from_shell(sc.shell)
    domain = FlowDomain.from_scene(sc, COARSE)
    sealed = SealedCap(model, S.R_over_Rc, CouplingOptions(), domain)
    inv = is_bistable(model)[1]
    x0, cp0, mode = sealed.pressed(inv.q)
    T0 = sealed.unit_traction(x0[: model.ndof], cp0)
    umax = 2 * 40e-6 / 60 / sc.channel.area
    lam = umax * S.lam_per_umax
    st = sealed.solve_at_load(lam, x0, T0, cp0.s, lam0=0.0, mode=mode)
    return sc, model, sealed, st


def test_the_sealed_valve_rests_on_the_lip_without_penetrating(sealed_fig1c):
    sc, model, sealed, st = sealed_fig1c
    lip = lip_of(sealed.domain.inner, sc.scales.R_over_Rc)
    assert st.force > 0.0  # the flow presses the snapped cap onto the lip
    # its face on it (the mid-surface h/2 from the lip), to Newton's tolerance (R)
    assert sealed.offset == pytest.approx(0.5 * model.h_over_R, rel=1e-15)
    assert abs(st.point.gap - sealed.offset) < 1e-10
    assert model.s[0] < st.point.s < model.theta  # on the face: a flap beyond the seal
    # no point of the face penetrates the lip (the mid-surface nowhere nearer than h/2),
    # and none but the contact point's neighbourhood touches it
    s = np.linspace(model.s[0], model.theta, 2000)
    X = model.position(st.q, s)
    d = np.hypot(X[0] - lip.x, X[1] - lip.r)
    assert d.min() > sealed.offset - 1e-10
    far = np.abs(s - st.point.s) > 0.02
    assert d[far].min() > sealed.offset + 1e-4
    # the flow meshes the annulus only: the outlet is the annulus'
    mesh = st.solution.tube.mesh
    r_out = mesh.p[1, mesh.facets[:, mesh.boundaries["outlet"]].ravel()]
    assert r_out.min() >= sealed.domain.inner.Ri - 1e-12


def test_the_pole_holds_the_flow_and_the_lip(sealed_fig1c):
    """Axial balance of the coupled sealed state: the pole's reaction equals the fluid's
    axial force plus the lip's, both transferred exactly (shell units)."""
    sc, model, sealed, st = sealed_fig1c
    from skfsi.shell.contact import ContactCap

    cap = ContactCap(model.loaded(st.traction), sealed.lip, True, st.point.s, sealed.offset)
    r, _, _ = cap.evaluate(st.x, st.lam, tangent=False)
    assert np.max(np.abs(r[cap.free])) < 1e-9  # the shell pass converged
    reaction = cap.reactions(st.x, st.lam)[0]
    c_p = cap.c_p
    fluid = st.lam * c_p * st.solution.drag / (2 * math.pi) / sc.scales.R_over_Rc**2
    lip = c_p * st.force * st.point.n[0]
    # the traction is the fixed point's input (converged to tol = 1e-4): the fluid's force
    # of that traction is the last flow solve's drag to that tolerance
    assert reaction == pytest.approx(-(fluid + lip), rel=5e-4)
    assert lip < 0.0 < fluid  # the lip pushes upstream, the flow downstream


def test_the_sealed_jump_tends_to_the_rigid_valve_as_the_shell_stiffens():
    """S of the deformable valve held on the lip (open and sealed states at the same
    flow) tends to the rigid valve's (flow.valve: the undeformed and the mirrored cap)
    as E grows: the open shape tends to the undeformed cap, the sealed one to the cap
    held on the lip at rest, whose face differs from the mirror image only near the rim.
    (The Fig. 1c cap at rest stops 0.02 R short of the lip: a stiffer shell at the same
    flow is held on it, pulled rather than pressed, so this is the seal's limit, not a
    sealed valve's: the lift-off flow grows like E.)"""
    jumps = []
    for factor in (1.0, 10.0, 100.0):
        sc = valve_scene(E_factor=factor)
        S = sc.scales
        model = CapModel.from_shell(sc.shell)
        domain = FlowDomain.from_scene(sc, COARSE)
        opts = CouplingOptions()
        from skfsi.coupling import CoupledCap

        open_cap = CoupledCap(model, S.R_over_Rc, opts, domain)
        umax = 2 * 12e-6 / 60 / sc.channel.area  # 12 mL/min: well below the snap
        lam = umax * S.lam_per_umax
        rest = open_cap.unit_traction(np.zeros(model.ndof))
        o = open_cap.solve_at_load(lam, np.zeros(model.ndof), rest, 0.0)
        sealed = SealedCap(model, S.R_over_Rc, opts, domain)
        x0, cp0, mode = sealed.pressed(is_bistable(model)[1].q)
        T0 = sealed.unit_traction(x0[: model.ndof], cp0)
        st = sealed.solve_at_load(lam, x0, T0, cp0.s, 0.0, mode=mode)
        inner = domain.inner
        jumps.append(
            (valve_pressures(st.solution, inner)[0] - valve_pressures(o.solution, inner)[0]) / 10
        )
    rigid = valve(0.6, math.radians(30.0), 10.0, COARSE).S_bar
    assert abs(jumps[2] / rigid - 1.0) < 1e-3
    # the approach is like 1/E: the last step a tenth of the one before, to the residue
    # of the shapes' difference at rest (below 1e-3)
    assert abs(jumps[2] - jumps[1]) < 0.2 * abs(jumps[1] - jumps[0])


@pytest.mark.slow
def test_the_threshold_tends_to_the_open_tube_as_the_lip_recedes_and_falls_as_it_nears():
    opts = CouplingOptions(mesh=COARSE)
    q_open = _quiet(predict_threshold, fig1c_scene(), 2, options=opts).Q_cr_ml_min
    Rc = fig1c_scene().channel.Rc
    d0 = valve_scene().gap  # the default: 4.02 mm, the mirror image of the rim
    qs = []
    for gap in (0.75 * d0, d0, 1.5 * d0, 6.0 * Rc):
        th = _quiet(predict_threshold, valve_scene(gap=gap), 2, options=opts)
        assert th.rim_reaches_lip is False
        qs.append(th.Q_cr_ml_min)
    assert qs[0] < qs[1] < qs[2] < qs[3]
    assert qs[2] < q_open
    # the lip far away: the open tube's (two meshes of size 2, each ~2e-3 off the
    # converged threshold; at size 1 a lip 3.2 Rc away gives it to 8e-5). Its own
    # effect at 6 Rc is below the two meshes' difference: the tube cut 3 Rc past the lip
    # (VALVE_CUT) gives 117.7905 against the open tube's 117.7520, uncut 117.7490
    assert qs[3] == pytest.approx(q_open, rel=5e-3)


def test_the_march_stops_where_the_rim_reaches_the_lip():
    th = _quiet(predict_threshold, valve_scene(gap=1.0e-3), 2, options=CouplingOptions(mesh=COARSE))
    assert th.rim_reaches_lip is True
    assert th.lip_gap < 0.02 * fig1c_scene().channel.Rc  # GAP_MIN + one step of the march
    assert any("closes without snapping" in w for w in th.warnings)


@pytest.mark.slow
def test_the_loop_snaps_seals_lifts_and_resets():
    res = _quiet(predict_loop, valve_scene(), 2, CouplingOptions(mesh=COARSE))
    br = list(res.branch)
    # the branches in the loop's order, each once
    order = [b for i, b in enumerate(br) if i == 0 or br[i - 1] != b]
    assert order == ["open", "sealed", "lifted", "reset"]
    q = res.Q_ml_min
    assert res.snap_Q_ml_min > res.lift_Q_ml_min > 0.0 > res.reset_Q_ml_min
    assert not res.rim_reaches_lip
    sealed = np.array(br) == "sealed"
    assert np.all(res.seal_force_N[sealed][:-1] > 0.0)
    assert res.seal_force_N[sealed][-1] == pytest.approx(0.0, abs=1e-3 * res.seal_force_N.max())
    assert np.all(res.seal_force_N[~sealed] == 0.0)
    # the seal force and the sealed pressure grow with the flow (Stokes: nearly linearly)
    qs, at = np.unique(q[sealed], return_index=True)  # (the snap's state is met twice)
    assert np.all(np.diff(res.seal_force_N[sealed][at]) > 0.0)
    assert np.all(np.diff(res.dp_inner_Pa[sealed][at]) > 0.0)
    # closing the tube raises the pressure drop at the same flow: the jump at the snap
    i = br.index("sealed")
    assert q[i] == pytest.approx(q[i - 1]) and res.dp_total_Pa[i] > 1.5 * res.dp_total_Pa[i - 1]
    assert res.S_Pa_per_m > 0.0
    # the reset: the inverted cap under reverse flow, then its original shape again
    lifted = np.array(br) == "lifted"
    assert q[lifted].min() == pytest.approx(res.reset_Q_ml_min)
    assert res.w_over_R[-2] < 0.0 < res.w_over_R[lifted].min()
    # the leak: none sealed; lifted, the window passes a part of the flow into the tube,
    # along it (reversed with a reversed flow), the smaller the nearer the lip
    assert np.all(res.leak_ml_min[sealed] == 0.0)
    lq, ll, lw = q[lifted], res.leak_ml_min[lifted], res.w_over_R[lifted]
    moving = lq != 0.0
    assert np.all(ll[moving] * lq[moving] > 0.0)
    assert np.all(np.abs(ll[moving]) < np.abs(lq[moving]))
    share = ll[moving] / lq[moving]
    assert np.all(np.diff(share[np.argsort(lw[moving])]) < 0.0)
    # no hole between the lift-off and the lifted branch: the window closes on it (the
    # flow sees the face, meshed down to a leak below LEAK_RTOL of the flow), and the
    # branch's last two states extrapolate (linearly in w) to the lift-off's flow rate
    # (measured 0.11 %; the mid-surface's window, h/2 wide at the lift-off, left 0.25 of
    # the Q range uncomputed)
    from skfsi.coupling.valve import LEAK_RTOL

    assert not [n for n in res.notes if "not computed" in n]
    top = np.argsort(-lw)[:2]
    assert share[np.argsort(-lw[moving])[0]] < LEAK_RTOL
    w_lift = res.w_over_R[np.flatnonzero(sealed)[-1]]
    slope = (lq[top[0]] - lq[top[1]]) / (lw[top[0]] - lw[top[1]])
    assert lq[top[0]] + slope * (w_lift - lw[top[0]]) == pytest.approx(res.lift_Q_ml_min, rel=5e-3)
    assert res.contact == "face" and res.lip_mm == 0.0 and res.seal_mode == "face"
    assert res.seal_force_snap_N == pytest.approx(res.seal_force_N[i])
    json.dumps(res.as_dict(), allow_nan=False)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([], "xi = None"),
        (["--xi", "0.7"], "xi = 0.7 is outside"),  # wider than the cap's rim (delta 0.6)
        (["--xi", "1.2"], "xi = 1.2 is outside"),  # Ri >= Rc
        (["--xi", "0.6", "--gap-mm", "0"], "gap = 0"),
        (["--xi", "0.5", "--gap-mm", "0.01"], "gap = 0.01 mm is outside"),  # lip in the shell
        (["--xi", "0.6", "--level", "1"], "level"),
        # a 1e-9 mm tube once hung the mesher; lengths in mm, L_VALVE_MIN/MAX in Rc
        (["--xi", "0.5", "--L-mm", "1e-9"], "L = 1e-09 mm is outside the allowed range [31.25"),
        (["--xi", "0.5", "--L-mm", "1e9"], "L = 1e+09 mm is outside the allowed range"),
        (["--xi", "1e-12"], "xi = 1e-12 is outside the allowed range [0.1"),  # not 'gap'
        (["--xi", "0.6", "--lip-mm", "-1"], "lip = -1 mm is outside the allowed range [0, "),
        (["--xi", "0.6", "--lip-mm", "9"], "lip = 9 mm is outside the allowed range [0, "),
        (["--xi", "0.6", "--contact", "edge"], "--contact"),
    ],
)
def test_loop_bad_inputs_get_one_named_line(capsys, args, message):
    assert main(["loop", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("skfsi: error:") and message in err[0], err


def test_loop_takes_the_coupling_flags(monkeypatch):
    """--omega, --tol and --flow-size reach the loop's coupling (they were once dropped)."""
    import skfsi.coupling.valve as valve_module

    seen = {}

    def fake(scene, level, options, progress=None, contact="face", lip=0.0):
        seen.update(options=options, contact=contact, wall=lip)
        raise KeyboardInterrupt  # stop before the loop's work; the CLI says "interrupted"

    monkeypatch.setattr(valve_module, "predict_loop", fake)
    argv = ["loop", "--xi", "0.6", "--omega", "0.4", "--tol", "1e-4", "--flow-size", "0.7"]
    assert main(argv) == 130
    opts = seen["options"]
    assert (opts.omega, opts.tol, opts.mesh.size) == (0.4, 1e-4, 0.7)
    assert (seen["contact"], seen["wall"]) == ("face", 0.0)  # the default seat
    assert main([*argv, "--contact", "mid-surface", "--lip-mm", "0.5"]) == 130
    assert (seen["contact"], seen["wall"]) == ("mid-surface", pytest.approx(0.5e-3))


@pytest.mark.parametrize("level", [0, 1])
def test_levels_0_and_1_say_they_give_the_open_tube(level):
    """Below level 2 the inner tube is not modelled: the same number as the open tube's,
    and a warning that says so (a user once got 148.9 mL/min with --xi and no word)."""
    from skfsi import SkfsiWarning

    with pytest.warns(SkfsiWarning, match=rf"level {level}: the inner tube \(xi = 0.6\)"):
        with_tube = predict_threshold(valve_scene(), level)
    assert with_tube.Q_cr == _quiet(predict_threshold, fig1c_scene(), level).Q_cr


def test_the_tube_share_conserves_the_flow_and_converges():
    """The flow through the window into the inner tube (tube_share, the lifted cap's leak
    in skfsi loop's leak_ml_min) of the rigid Fig. 1c cap in the valve (L = 10 Rc): the
    whole outlet carries the inlet's flow (1/4 per radian at unit speed) to round-off,
    the tube's share at the outlet is the share through a section 2 Rc past the lip, and
    it converges under mesh refinement (results/valve_rigid.csv: 0.6076)."""
    from scipy.integrate import trapezoid  # numpy < 2 has no np.trapezoid
    from skfem import FacetBasis

    from skfsi.coupling.valve import tube_share
    from skfsi.flow import solve_stokes
    from skfsi.geometry import cap

    R, th = 15.0 / 12.5, math.radians(30.0)
    depth, xi = R * (1 - math.cos(th)), R * math.sin(th)
    shares = []
    for size in (2.0, 1.0, 0.71):
        domain = FlowDomain.valve(xi, depth, 10.0, GradedSpec(size=size))
        sol = solve_stokes(domain.mesh(cap(R, th)))
        mesh = sol.tube.mesh
        fb = FacetBasis(mesh, sol.basis_u.elem, facets=mesh.boundaries["outlet"])
        r = np.asarray(fb.global_coordinates())[1]
        outlet = float(np.sum(np.asarray(fb.interpolate(sol.u))[0] * r * fb.dx))
        assert outlet == pytest.approx(0.25, rel=1e-9)  # mass: what enters leaves
        share = tube_share(sol, domain.inner)
        # the share through a section 2 Rc past the lip (the tube's flow is conserved)
        bx, ix = sol.basis_u.split_bases()[0], sol.basis_u.split_indices()[0]
        rr = np.linspace(1e-6, 1 - 1e-6, 4001)
        ux = bx.probes(np.vstack([np.full_like(rr, depth + 2.0), rr])) @ sol.u[ix]
        section = trapezoid(np.where(rr < xi, ux * rr, 0.0), rr) / trapezoid(ux * rr, rr)
        assert share == pytest.approx(section, abs=2e-3)
        shares.append(share)
    assert abs(shares[2] - shares[1]) < abs(shares[1] - shares[0])
    assert shares[2] == pytest.approx(0.6076, abs=1e-3)


@pytest.mark.parametrize(
    "shell",
    [
        # validation/design_valve.py's 120 mL/min design (bistability margin 0.043)
        ["--R-mm", "17.434467956210984", "--h-mm", "0.5461943105213612", "--theta-deg", "35"],
        # and its theta 25 deg, 20 mL/min design (margin 0.094)
        ["--R-mm", "23.66201583152499", "--h-mm", "0.3432837416387498", "--theta-deg", "25"],
    ],
)
def test_the_reset_of_a_design_near_the_bistability_limit_is_found(shell):
    """Near the bistability limit the shell's inverted branch is short (its guide spans
    0.036 and 0.047 in w/R) and the coupled minimum lies 0.2 of it below the uniform
    pressure's: the reset's search used to stop 2 tenths short ("no minimum of lam(w)"),
    and the loop found no reset for 2 of the 6 designs. The minimum is bracketed: states
    of the path on either side of it lie higher."""
    from skfsi.cli import build_parser, scene_from_arguments
    from skfsi.coupling.coupled import coupled_minimum
    from skfsi.coupling.valve import LiftedCap, contact_offset
    from skfsi.shell.reset import shell_reset

    argv = ["loop", *shell, "--xi", "0.76", "--Rc-mm", "12.5", "--E-MPa", "1.1"]
    sc = scene_from_arguments(build_parser().parse_args(argv))
    model = CapModel.from_shell(sc.shell)
    domain = FlowDomain.from_scene(sc, COARSE)
    k = sc.scales.R_over_Rc
    cap = LiftedCap(
        model, k, CouplingOptions(shear=True), domain, contact_offset(model, "face"),
        lip_of(domain.inner, k),
    )  # fmt: skip
    rs = shell_reset(model)
    cm = _quiet(coupled_minimum, model, k, rs.segment, rs.state_min, problem=cap)
    guide = [st.w for st in rs.segment]
    assert cm.w < min(guide) - 0.15 * (max(guide) - min(guide))  # beyond the old reach
    below = [st.lam for st in cm.path if st.w < cm.w - 1e-9]
    above = [st.lam for st in cm.path if st.w > cm.w + 1e-9]
    assert cm.lam < 0.0 and below and above
    assert min(below) > cm.lam and min(above) > cm.lam


@pytest.mark.parametrize(
    ("contact", "wall_mm"), [("face", 0.0), ("face", 0.5), ("mid-surface", 0.5)]
)
def test_the_lifted_flow_sees_the_seat_s_window(contact, wall_mm):
    """The lifted cap's flow obstacle (LiftedCap): the mid-surface's point nearest the lip
    is placed as far from the flow's (zero-thickness) lip as the seat's gap, the face (h/2
    off the mid-surface, or 0) to the lip wall's round edge (radius t/2): the window the
    flow sees is the contact's, and it closes on the sealed flow's vertex on the lip (a
    window on a round edge once came out wider by the edge's radius)."""
    from skfsi.coupling.valve import LiftedCap, contact_offset
    from skfsi.shell.contact import closest_point

    sc = valve_scene()
    model = CapModel.from_shell(sc.shell)
    domain = FlowDomain.from_scene(sc, COARSE)
    k = sc.scales.R_over_Rc
    rho = 0.5 * wall_mm * 1e-3 / sc.channel.Rc
    lip = lip_of(domain.inner, k, rho)
    offset = contact_offset(model, contact)
    cap = LiftedCap(model, k, CouplingOptions(), domain, offset, lip)
    q = is_bistable(model)[1].q  # the inverted cap at rest, off the lip
    s, vertex, gap = cap.window(q)
    cp = closest_point(model, q, lip)
    assert s == pytest.approx(cp.s, abs=1e-12)
    assert gap == pytest.approx((cp.distance - offset - lip.radius) * k, rel=1e-12)
    assert 0.0 < gap < 0.05
    assert float(np.hypot(*(vertex - domain.inner.lip))) == pytest.approx(gap, rel=1e-12)
    # the point moved towards the edge's centre by the parts' thickness, and with the
    # edge onto the flow's lip (as the sealed cap's vertex, which this is at gap 0)
    X = model.position(q, np.array([s]))[:, 0]
    e = (X - lip.point) / np.hypot(*(X - lip.point))
    shift = (lip.point - lip.front) + (offset + lip.radius) * e
    assert np.allclose(X * k - vertex, shift * k, rtol=0.0, atol=1e-12)
    assert domain.with_window().lip_gap_min < 1e-4 < domain.lip_gap_min

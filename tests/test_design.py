"""skfsi design: the valve engineer's inverse problem (issue 10, section 3).

One test runs the confirming level 2 (the acceptance command's design); the others
use level 1 (milliseconds per threshold) so that each takes a few seconds.
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from skfsi import Channel, Flow, Fluid, InnerTube, Scene, Shell, theory
from skfsi.checks import ConvergenceError
from skfsi.cli import COMMANDS, build_parser, main
from skfsi.coupling import CouplingOptions, predict_threshold
from skfsi.design import DesignSpec, design_valve
from skfsi.flow import FlowDomain
from skfsi.limits import (
    DESIGN_OVERLAP,
    DESIGN_THETA_DEG,
    DESIGN_XI,
    STOKES_RE_LIMIT,
    THIN_SHELL_LIMIT,
    VALVE_L,
)
from skfsi.scales import ML_PER_MIN
from skfsi.shell import CapModel, default_elements, inverted_state, newton
from skfsi.shell.reset import shell_reset

# level 1 on the fold: milliseconds per threshold (the real path costs seconds per shell)
FAST = {"level": 1, "reset_level": 1, "axisymmetric": True}


def _scene(d) -> Scene:
    spec = d.spec
    channel = Channel(spec.Rc)
    return Scene(
        Shell(R=d.R, h=d.h, theta=d.theta, E=spec.E, nu=spec.nu),
        channel,
        Fluid(spec.mu, spec.rho),
        Flow.from_Q(spec.Q, channel),
    )


def _quiet(fn, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **kw)


def _valve_of(d, options=None):
    """A fresh valve scene of the design's shell from its reported keys (full precision):
    the inner tube xi, the default lip, L = VALVE_L Rc."""
    from dataclasses import replace

    v = d.as_dict()
    scene = _scene(d)
    tube = InnerTube.from_xi(v["xi"], scene.channel, VALVE_L * scene.channel.Rc)
    return replace(scene, inner_tube=tube)


def replace_h(d, h: float):
    """The design ``d`` with its shell's h replaced (for a scene of another candidate)."""
    from dataclasses import replace

    return replace(d, h=h)


def test_the_level_1_walk_finds_the_grids_first_crossing():
    """The level-1 bracket walked from the closed form's crossing is the full grid's first
    crossing (the grid of GRID_POINTS level-1 thresholds the search evaluated before)."""
    from skfsi.design.evaluate import _q_level
    from skfsi.design.geometry import _geometry
    from skfsi.design.search import _bracket
    from skfsi.design.spec import GRID_POINTS

    for fixed in ({}, {"theta_deg": 25.0}, {"h_mm": 0.2}):
        spec = DesignSpec.from_lab(50.0, 12.5, 1.1, delta=0.8, **fixed, **FAST)
        free = _geometry(spec)
        calls = []

        def logq(p, free=free, spec=spec, calls=calls):
            calls.append(p)
            return math.log(_quiet(_q_level, spec, *free.shape(p), 1).Q_cr)

        (pa, fa), (pb, fb) = _bracket(spec, free, logq)
        grid = np.exp(np.linspace(math.log(free.lo), math.log(free.hi), GRID_POINTS))
        grid[0], grid[-1] = free.lo * (1 + 1e-9), free.hi * (1 - 1e-9)
        g = [logq(p) - math.log(spec.Q) for p in grid]
        k = next(i for i in range(len(g) - 1) if g[i] * g[i + 1] <= 0.0)
        assert (pa, pb) == (grid[k], grid[k + 1]), fixed
        assert len(calls) - GRID_POINTS <= 4, fixed  # the walk: a few thresholds


@pytest.mark.slow
def test_the_default_design_closes_seals_and_resets_in_the_valve():
    """The acceptance design (in the valve, level 3, the designer's overlap), on a coarse
    flow mesh (the test's cost, not its claim; validation/design_valve.py runs the
    default mesh): the valve's closing flow rate meets the target, and an independent
    loop of a fresh valve scene of the returned shell seals at the snap, presses on the
    lip, has an S, lifts off and resets where the design says."""
    from skfsi.coupling.valve import predict_loop
    from skfsi.limits import DESIGN_OVERLAP
    from skfsi.mesh import GradedSpec

    coarse = CouplingOptions(mesh=GradedSpec(size=2.0))
    d = _quiet(design_valve, DesignSpec.from_lab(50.0, 12.5, 1.1), coarse)
    v = d.as_dict()
    assert v["level"] == 3 and v["in_valve"] is True and v["free"] == "h"
    assert abs(v["Q_cr_ml_min"] / 50.0 - 1.0) <= d.spec.rtol
    assert v["Q_cr_valve_ml_min"] == v["Q_cr_ml_min"] == v["Q_cr_level3_ml_min"]
    # the inner tube lowers the threshold: the open channel's is higher (x1.40 here)
    assert v["open_channel_Q_cr_ml_min"] > 1.2 * v["Q_cr_ml_min"]
    # the rim overlaps the lip by the designer's first step: it seals there
    assert v["delta"] == pytest.approx(DESIGN_XI + DESIGN_OVERLAP)
    assert v["rim_overlap"] == pytest.approx(DESIGN_OVERLAP)
    assert v["seals"] is True and v["seal_force_N"] > 0.0 and v["seal_mode"] == "face"
    assert v["S_Pa_per_m"] > 0.0 and v["S_bar"] > 0.0
    assert 0.0 < v["lift_Q_ml_min"] < v["Q_cr_ml_min"]
    assert v["seal_margin"] == pytest.approx(1.0 - v["lift_Q_ml_min"] / v["Q_cr_ml_min"])
    assert v["stays_inverted"] is True and v["reset_Q_ml_min"] < 0.0 and v["reset_level"] == 3
    assert v["hysteresis_ml_min"] == pytest.approx(v["Q_cr_ml_min"] - v["reset_Q_ml_min"])
    assert v["loop_snap_Q_ml_min"] == pytest.approx(v["Q_cr_ml_min"], rel=1e-9)
    assert not any("did not seal" in w for w in d.warnings)
    # independent: a fresh scene through predict_threshold and predict_loop
    valve = _valve_of(d)
    again = _quiet(predict_threshold, valve, 3, options=coarse)
    assert again.Q_cr_ml_min == pytest.approx(v["Q_cr_ml_min"], rel=1e-6)
    loop = _quiet(predict_loop, valve, 3, coarse)
    assert loop.snap_Q_ml_min == pytest.approx(v["Q_cr_ml_min"], rel=1e-6)
    assert "sealed" in loop.branch and loop.seal_force_snap_N > 0.0
    for key, mine in (
        ("seal_force_snap_N", "seal_force_N"),
        ("S_Pa_per_m", "S_Pa_per_m"),
        ("lift_Q_ml_min", "lift_Q_ml_min"),
        ("reset_Q_ml_min", "reset_Q_ml_min"),
    ):
        assert getattr(loop, key) == pytest.approx(v[mine], rel=1e-5), key
    # it is a valve: bistable, thin, Stokes, with positive margins; level 1 high, level 0
    # higher (README: the simpler models are high), the open channel's even more so
    assert v["bistable"] is True
    for key in ("thin_margin", "Re_margin", "bistability_margin", "delta_margin"):
        assert v[key] > 0.0, key
    assert v["h_over_R"] < THIN_SHELL_LIMIT and v["Re"] < STOKES_RE_LIMIT
    assert v["Q_cr_level0_ml_min"] > v["Q_cr_level1_ml_min"] > v["Q_cr_ml_min"]
    assert v["theta_deg"] == pytest.approx(DESIGN_THETA_DEG)
    # the reset, checked independently: the coupled valve's states (w-controlled, a fresh
    # problem from the shell's own inverted branch) either side of the reported w lie
    # above the reset's reverse flow, and on the stable side (larger w) the reverse flow
    # falls towards it as w falls: a minimum of lam(w), the last stable state under
    # flow-rate control
    S = valve.scales
    lam_reset = S.lam_per_umax * v["reset_Q_ml_min"] * ML_PER_MIN / S.Q_per_umax
    model = CapModel(
        theta=d.theta, h_over_R=d.h / d.R, nu=0.5, elements=default_elements(d.theta, d.h / d.R)
    )
    # the loop's flow model of the inverted branch: the face in the window to the lip
    from skfsi.coupling.valve import LiftedCap, contact_offset, lip_of

    domain = FlowDomain.from_scene(valve, coarse.mesh)
    lip = lip_of(domain.inner, S.R_over_Rc)
    offset = contact_offset(model, "face")
    problem = LiftedCap(model, S.R_over_Rc, CouplingOptions(shear=True), domain, offset, lip)
    w_r = v["reset_w_over_R"]
    lam = []
    for dw in (0.01, 0.005, -0.005):
        guide = min(shell_reset(model).segment, key=lambda st: abs(st.w - w_r - dw))
        T0 = problem.unit_traction(guide.q)
        st = problem.solve_at(w_r + dw, guide.q, guide.lam / abs(np.mean(T0.tn)), T0)
        lam.append(st.lam)
    assert all(lam_reset < x for x in lam), (lam_reset, lam)
    assert lam[0] > lam[1] and lam[1] < 0.9 * lam_reset  # falling towards the minimum
    json.dumps(v, allow_nan=False)


@pytest.mark.slow
def test_a_delta_below_xi_is_refused_and_an_unsealed_one_too():
    """delta < xi cannot seal (the rim inside the tube's radius): refused by name; a given
    delta = xi (the rim on the lip's radius) slips off a sharp frictionless lip in the
    loop: not a design, refused with what would seal it."""
    from skfsi.mesh import GradedSpec

    with pytest.raises(ValueError, match=r"^delta = 0\.7 is below xi = 0\.76"):
        DesignSpec.from_lab(50.0, 12.5, 1.1, delta=0.7)
    coarse = CouplingOptions(mesh=GradedSpec(size=2.0))
    spec = DesignSpec.from_lab(50.0, 12.5, 1.1, delta=DESIGN_XI, level=2)
    with pytest.raises(ValueError, match=r"does not seal in its loop at delta = 0\.76") as exc:
        _quiet(design_valve, spec, coarse)
    msg = str(exc.value)
    assert "slips off the lip" in msg and "friction mu >=" in msg and "--delta" in msg


@pytest.mark.parametrize(
    ("fixed", "free"),
    [
        ({"R_mm": 20.0}, "h"),
        ({"theta_deg": 45.0}, "h"),
        ({"h_mm": 0.2}, "theta"),
        ({"h_mm": 0.2, "theta_deg": 40.0}, "R"),
    ],
)
def test_fixed_parameters_are_respected(fixed, free):
    d = _quiet(design_valve, DesignSpec.from_lab(50.0, 12.5, 1.1, **fixed, **FAST))
    v = d.as_dict()
    assert v["free"] == free
    for key, value in fixed.items():
        assert v[key] == pytest.approx(value, rel=1e-12), key
    if "R_mm" not in fixed and free != "R":  # the rim over the lip by the first step
        assert v["delta"] == pytest.approx(DESIGN_XI + DESIGN_OVERLAP)
    assert v["Q_cr_ml_min"] == pytest.approx(50.0, rel=1e-3)
    # level 1 of a fresh scene agrees
    assert _quiet(predict_threshold, _scene(d), 1).Q_cr_ml_min == pytest.approx(50.0, rel=1e-3)


def test_reset_at_level_1_is_the_inverted_branch_minimum():
    """The reset equals the limit load of the inverted branch, found independently.

    Independent path: load control (Newton at prescribed reverse pressures, not the
    designer's displacement control) from the inverted equilibrium, the reverse load
    raised until no nearby equilibrium exists, the last step bisected.
    """
    d = _quiet(design_valve, DesignSpec.from_lab(50.0, 12.5, 1.1, **FAST))
    v = d.as_dict()
    assert v["reset_level"] == 1 and v["bistable"]
    model = CapModel(
        theta=d.theta, h_over_R=d.h / d.R, nu=0.5, elements=default_elements(d.theta, d.h / d.R)
    )
    inv = inverted_state(model)
    assert v["w_inverted_zero_over_R"] == pytest.approx(inv.w, rel=1e-8)
    q, lam, step = inv.q, 0.0, -0.004
    w_prev = inv.w
    while abs(step) > 1e-7:
        try:
            q_new = newton(model, q, lam + step, where="test")
            if abs(model.w(q_new) - w_prev) > 0.05:  # jumped: treat as no nearby equilibrium
                raise ConvergenceError("test", "jump", lam + step)
        except ConvergenceError:
            step *= 0.5
            continue
        q, lam, w_prev = q_new, lam + step, model.w(q_new)
    assert lam < 0.0
    # the designer's level-1 reset in the same units (dp / dp_b)
    scene = _scene(d)
    sh = scene.shell
    dp_per_umax = 16.0 * scene.fluid.mu * theory.gamma_fe(scene.delta) / (math.pi * sh.R_p)
    q_per_lam = scene.scales.Q_ml_min(sh.dp_b / dp_per_umax)
    lam_reset = v["reset_Q_ml_min"] / q_per_lam
    assert lam_reset == pytest.approx(lam, rel=2e-3)
    assert v["reset_w_over_R"] == pytest.approx(model.w(q), abs=0.02)
    assert v["reset_stability"] > 0.0  # the branch before the reset is the stable one


@pytest.mark.parametrize(
    "fixed",
    [dict(h_mm=0.25, theta_deg=40.0), dict(R_mm=18.0, h_mm=0.25)],
)
def test_a_delta_that_the_solved_parameter_decides_is_refused(fixed):
    with pytest.raises(ValueError, match=r"delta = 0\.5 cannot be set here"):
        DesignSpec.from_lab(50.0, 12.5, 1.1, delta=0.5, **fixed)


def test_infeasible_targets_are_named_errors(capsys):
    with pytest.raises(ValueError, match=r"Q = 800 mL/min is infeasible.*bistability"):
        _quiet(design_valve, DesignSpec.from_lab(800.0, 12.5, 1.1, **FAST))
    with pytest.raises(ValueError, match=r"Q = 5000 mL/min is infeasible.*Stokes limit"):
        design_valve(DesignSpec.from_lab(5000.0, 12.5, 1.1))
    with pytest.raises(ValueError, match=r"infeasible.*most compliant.*h/R >= 0.002"):
        _quiet(design_valve, DesignSpec.from_lab(0.01, 12.5, 1.1, **FAST))
    with pytest.raises(ValueError, match="all fixed"):
        DesignSpec.from_lab(50.0, 12.5, 1.1, R_mm=18.0, h_mm=0.2, theta_deg=30.0)
    with pytest.raises(ValueError, match=r"^R = 5 mm is below the rim radius"):
        design_valve(DesignSpec.from_lab(50.0, 12.5, 1.1, R_mm=5.0))
    # the command: exit 2, one line naming the target and the constraint
    code = main(["design", "--Q-ml-min", "800", "--level", "1"])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("skfsi: error: Q = 800 mL/min is infeasible")
    assert "bistability" in lines[0] and "Traceback" not in err


def test_json_keys_help_and_report(capsys):
    code = main(["design", "--json", "--level", "1", "--reset-level", "1"])
    out, err = capsys.readouterr()
    assert code == 0, err
    r = json.loads(out)
    for key in (
        "R_mm",
        "h_mm",
        "theta_deg",
        "R",
        "h",
        "theta",
        "Q_cr_ml_min",
        "bistable",
        "reset_Q_ml_min",
        "reset_level",
        "thin_margin",
        "Re_margin",
        "bistability_margin",
        "delta_margin",
        "sensitivity",
        "Q_cr_h_plus_3pct_ml_min",
        "S_bar",
        "S_Pa_per_m",
    ):
        assert key in r, key
    # sensitivities: Q_cr ~ h^(1.5-2) (dp_s ~ (h/R)^n with n < 2), E and mu exact
    s = r["sensitivity"]
    assert 1.5 < s["h"] < 2.2 and s["E"] == 1.0 and s["mu"] == -1.0
    assert r["Q_cr_h_plus_3pct_ml_min"] > r["Q_cr_ml_min"] > r["Q_cr_h_minus_3pct_ml_min"]
    ratio = r["Q_cr_h_plus_3pct_ml_min"] / r["Q_cr_ml_min"]
    assert ratio == pytest.approx(1.03 ** s["h"], rel=2e-3)
    # every key documented in --help and reported, one line each
    (entry,) = [e for e in COMMANDS if e.name == "design"]
    documented = {k for k, _, _ in entry.output_list()}
    keys = set(r) - {"warnings"}
    assert keys <= documented, keys - documented
    with pytest.raises(SystemExit):
        build_parser().parse_args(["design", "--help"])
    helptext = capsys.readouterr().out
    for key in keys:
        assert f"\n  {key} " in helptext, key
    code = main(["design", "--level", "1", "--reset-level", "1"])
    out, _ = capsys.readouterr()
    lines = out.strip().splitlines()
    assert code == 0 and lines[0].startswith("skfsi design: ")
    for key in keys:
        assert len([ln for ln in lines[1:] if ln.split()[0] == key]) == 1, key
    assert "{" not in out  # the history and the level-1 solution are formatted


def test_level_1_design_is_consistent_with_the_scene_checks():
    """The designed shell is an admissible scene: no validity warning from Shell/Scene."""
    d = _quiet(design_valve, DesignSpec.from_lab(50.0, 12.5, 1.1, **FAST))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _scene(d)
    assert d.bistability == pytest.approx(d.theta / np.sqrt(d.h / d.R))


def test_a_level_2_design_in_the_valve_meets_its_target_in_the_valve():
    """--level 2: the secant solves with the inner tube (the default); an independent
    level-2 solve of the returned shell in the valve meets the target; level 3, the
    hierarchy's prediction, is then lower and warned."""
    from skfsi.mesh import GradedSpec

    spec = DesignSpec.from_lab(50.0, 12.5, 1.1, level=2, reset_level=1)
    coarse = CouplingOptions(mesh=GradedSpec(size=2.0))  # the test's cost, not its claim
    d = _quiet(design_valve, spec, coarse)
    v = d.as_dict()
    assert v["in_valve"] is True and v["Q_cr_valve_ml_min"] == v["Q_cr_ml_min"]
    assert abs(v["Q_cr_rel_error"]) <= spec.rtol
    assert v["open_channel_Q_cr_ml_min"] > v["Q_cr_ml_min"]
    assert v["Q_cr_level3_ml_min"] < v["Q_cr_ml_min"]
    assert any("level 3" in w and "closes this valve" in w for w in d.warnings)
    # reset_level 1: no loop, no seal claimed, said so
    assert v["seals"] is None and v["S_Pa_per_m"] is None and v["reset_level"] == 1
    assert any("loop was not run" in w for w in d.warnings)
    again = _quiet(predict_threshold, _valve_of(d), 2, options=coarse)
    assert again.Q_cr_ml_min == pytest.approx(v["Q_cr_ml_min"], rel=1e-6)
    # the fold's correction on the predictor mesh (twice as coarse), then the design's own:
    # the predictor's last shell meets the target there to its tolerance, and the rows on
    # the design's mesh (the real path's) end on the design
    from skfsi.design.confirm import PREDICTOR_FTOL

    hist = v["confirm_history"]
    pred = [r for r in hist if "flow_size" in r]
    assert pred and all(r["flow_size"] == 4.0 for r in pred)
    assert hist.index(pred[-1]) == len(pred) - 1  # the predictor's rows first
    assert abs(pred[-1]["Q_cr_ml_min"] / 50.0 - 1.0) <= PREDICTOR_FTOL * spec.rtol
    assert hist[len(pred)]["h"] == pred[-1]["h"] and hist[-1]["h"] == v["h"]
    assert "flow_size" not in hist[-1] and hist[-1]["Q_cr_ml_min"] == v["Q_cr_ml_min"]
    on_pred = CouplingOptions(mesh=GradedSpec(size=4.0))
    pr = _quiet(predict_threshold, _valve_of(replace_h(d, pred[-1]["h"])), 2, options=on_pred)
    assert pr.Q_cr_ml_min == pytest.approx(pred[-1]["Q_cr_ml_min"], rel=1e-6)
    with pytest.raises(ValueError, match=r"^in_valve at level = 1"):
        DesignSpec.from_lab(50.0, 12.5, 1.1, in_valve=True, level=1)


def test_the_designer_resolves_its_level_delta_and_seat():
    """The defaults: level 3 in the valve; --within picks the cheapest of 2, 3 for the
    valve (levels 0, 1 have no tube); delta from xi + DESIGN_OVERLAP in steps within the
    flow models' range unless given or decided by a fixed R and theta; the seat checked."""
    from skfsi.design.designer import _delta_candidates, _resolved
    from skfsi.design.geometry import _geometry
    from skfsi.limits import DESIGN_DELTA_RANGE

    spec = DesignSpec.from_lab(50.0, 12.5, 1.1)
    assert (spec.confirming_level, spec.valve) == (3, True)
    assert DesignSpec.from_lab(50.0, 12.5, 1.1, level=1).valve is False
    deltas = _delta_candidates(spec)
    assert deltas[0] == pytest.approx(DESIGN_XI + DESIGN_OVERLAP)
    assert np.allclose(np.diff(deltas), DESIGN_OVERLAP) and deltas[-1] <= DESIGN_DELTA_RANGE[1]
    assert _delta_candidates(DesignSpec.from_lab(50.0, 12.5, 1.1, delta=0.85)) == [0.85]
    fixed = DesignSpec.from_lab(50.0, 12.5, 1.1, R_mm=18.0, theta_deg=40.0)
    assert _delta_candidates(fixed) == [None]
    loose = DesignSpec.from_lab(50.0, 12.5, 1.1, within=0.5, delta=0.8)
    free = _geometry(loose)
    r = _resolved(loose, free, 0.5 * (free.lo + free.hi))
    assert r.level == 2 and r.in_valve is True  # level 2 within 50 %: not 0 or 1
    assert r.within is None  # spent
    # where R or theta decides delta, the admissible range keeps the rim over the tube
    fr = _geometry(DesignSpec.from_lab(50.0, 12.5, 1.1, h_mm=0.2, theta_deg=40.0))
    assert fr.name == "R" and fr.lo == pytest.approx(DESIGN_XI * 12.5e-3 / math.sin(0.698132))
    ft = _geometry(DesignSpec.from_lab(50.0, 12.5, 1.1, h_mm=0.2, R_mm=14.0))
    assert 14.0e-3 * math.sin(ft.lo) == pytest.approx(DESIGN_XI * 12.5e-3)
    with pytest.raises(ValueError, match="alternatives"):
        DesignSpec.from_lab(50.0, 12.5, 1.1, within=0.1, level=2)
    with pytest.raises(ValueError, match=r"lip = 20 mm is outside the allowed range \[0, Ri"):
        DesignSpec.from_lab(50.0, 12.5, 1.1, lip=20e-3)
    with pytest.raises(ValueError, match="contact"):
        DesignSpec.from_lab(50.0, 12.5, 1.1, contact="edge")


def test_the_command_takes_the_valve_flags(monkeypatch, capsys):
    """--in-valve is accepted (the default), --no-in-valve, --within, --contact and
    --lip-mm reach the spec; --delta below xi is one named line."""
    import skfsi.design as design_module

    seen = {}

    def fake(spec, options=None, progress=None):
        seen["spec"] = spec
        raise KeyboardInterrupt

    monkeypatch.setattr(design_module, "design_valve", fake)
    assert main(["design", "--in-valve"]) == 130
    assert seen["spec"].in_valve is True and seen["spec"].level is None
    assert seen["spec"].axisymmetric is False  # the real path by default
    assert main(["design", "--axisymmetric"]) == 130
    assert seen["spec"].axisymmetric is True
    argv = ["design", "--no-in-valve", "--within", "0.1", "--contact", "mid-surface"]
    assert main([*argv, "--lip-mm", "0.5"]) == 130
    sp = seen["spec"]
    assert (sp.in_valve, sp.within, sp.contact, sp.lip) == (False, 0.1, "mid-surface", 0.5e-3)
    capsys.readouterr()
    assert main(["design", "--delta", "0.7"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert (
        len(err) == 1 and "delta = 0.7 is outside the allowed range [max(0.1, xi = 0.76)" in err[0]
    )


@pytest.mark.slow
def test_the_design_snaps_at_the_target_along_the_path_the_shell_takes():
    """A deep cap (theta 55 deg, level 1: uniform pressure, the open channel) ovalises
    long before its fold: the shell designed on the fold (--axisymmetric, today's design
    before the real path) snaps along its ovalised branch at a quarter of the target. The
    default design corrects it by secant steps on the real threshold: an independent
    predict_threshold along the real path of the returned shell meets the target within
    the design's rtol, its fold is far above, and both are reported (~26 s CPU)."""
    spec = DesignSpec.from_lab(50.0, 12.5, 1.1, theta_deg=55.0, level=1, reset_level=1)
    d = _quiet(design_valve, spec)
    v = d.as_dict()
    assert v["axisymmetric"] is False and v["snap_n"] >= 1 and v["axisymmetric_holds"] is False
    assert abs(v["Q_cr_ml_min"] / 50.0 - 1.0) <= spec.rtol
    real = _quiet(predict_threshold, _scene(d), 1, axisymmetric=False)
    assert real.snap_n == v["snap_n"]
    assert abs(real.Q_cr_ml_min / 50.0 - 1.0) <= spec.rtol  # the design's claim, checked
    assert real.axisymmetric_Q_cr_ml_min == pytest.approx(v["axisymmetric_Q_cr_ml_min"], rel=1e-9)
    assert v["axisymmetric_Q_cr_ml_min"] > 1.5 * 50.0  # the fold: far above the snap
    # the shell designed on the fold (the first real evaluation is its check): it meets
    # the target on the fold and snaps at a quarter of it along the real path
    fold_design = [r for r in v["confirm_history"] if "snap_n" not in r][-1]
    first_real = [r for r in v["confirm_history"] if "snap_n" in r][0]
    assert fold_design["h"] == first_real["h"]
    assert abs(fold_design["Q_cr_ml_min"] / 50.0 - 1.0) <= spec.rtol
    assert first_real["Q_cr_ml_min"] < 0.5 * 50.0
    assert any("the design is on that snap" in w for w in d.warnings)
    # --axisymmetric restores the design on the fold
    old = _quiet(design_valve, DesignSpec.from_lab(50.0, 12.5, 1.1, theta_deg=55.0, **FAST))
    assert old.h == pytest.approx(fold_design["h"], rel=1e-12)
    assert old.snap_n is None and old.axisymmetric_Q_cr_ml_min == pytest.approx(old.Q_cr_ml_min)

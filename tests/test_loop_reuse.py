"""What the valve's loop reuses (issue 23, 5): a design's coupled threshold in its valve,
kept (skfsi.coupling.coupled.keep_thresholds) and taken over by the loop's open branch,
and the sealed branch at rest, which brackets the lift-off's seal force."""

import warnings
from dataclasses import replace

import numpy as np
import pytest

from skfsi import InnerTube, fig1c_scene
from skfsi.coupling import CouplingOptions
from skfsi.coupling.coupled import coupled_threshold, keep_thresholds, kept_threshold
from skfsi.coupling.levels import coupled_setup
from skfsi.coupling.loop import _rest_state
from skfsi.coupling.valve import SealedCap, predict_loop
from skfsi.mesh import GradedSpec
from skfsi.shell import CapModel, is_bistable

COARSE = GradedSpec(size=2.0)


def _valve():
    sc = fig1c_scene()
    return replace(sc, inner_tube=InnerTube.from_xi(0.6, sc.channel, 10 * sc.channel.Rc))


def _setup():
    sc = _valve()
    opts, domain = coupled_setup(sc, 3, CouplingOptions(mesh=COARSE))
    return sc, CapModel.from_shell(sc.shell), sc.scales.R_over_Rc, opts, domain


def test_a_kept_threshold_is_the_one_computed_and_taken_once():
    sc, model, R, opts, domain = _setup()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert kept_threshold(model, R, opts, domain) is None  # no scope: nothing kept
        with keep_thresholds():
            res = coupled_threshold(model, R, opts, domain)
            # equal inputs built anew find it (the loop's own set-up of the same scene)
            opts2, domain2 = coupled_setup(_valve(), 3, CouplingOptions(mesh=COARSE))
            kept = kept_threshold(CapModel.from_shell(sc.shell), float(R), opts2, domain2)
            assert kept is not None and kept[0] is res
            assert kept[1].flow_solves == res.flow_solves  # its problem, as it left it
            assert kept_threshold(model, R, opts, domain) is None  # taken out
            # another mesh is another threshold
            other = replace(domain, spec=GradedSpec(size=2.5))
            assert kept_threshold(model, R, opts, other) is None
        assert kept_threshold(model, R, opts, domain) is None  # the scope ended


def test_the_sealed_branch_at_rest_is_the_cap_pressed_on_the_lip():
    """The lift-off's secant starts from the branch at zero flow: the cap held on the lip
    at rest, its seal force that of the contact solve (negative: the Fig. 1c cap at rest
    stops short of the lip, which pulls it), the state at a small flow rate near it."""
    sc, model, R, opts, domain = _setup()
    cap = SealedCap(model, R, opts, domain)
    inv = is_bistable(model)[1]
    x0, cp0, mode = cap.pressed(inv.q)
    T0 = cap.unit_traction(x0[: model.ndof], cp0)
    rest = _rest_state(cap, x0, cp0, mode, T0)
    assert rest.lam == 0.0 and rest.mode == "face"
    assert rest.force == x0[model.ndof] < 0.0
    assert rest.w == pytest.approx(model.w(x0[: model.ndof]), rel=1e-15)
    # the sealed state at a flow rate 1.5e-4 of the snap's (lam 1e-7) from it: its force
    # differs from the rest state's by the load's share, linear in lam (slope ~45 dp_b R^2
    # per unit lam, measured along the branch)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        st = cap.solve_at_load(1e-7, rest.x, rest.traction, rest.point.s, 0.0, mode=mode)
    assert abs(st.force - rest.force) < 1e-2 * abs(rest.force)
    assert np.linalg.norm(st.q - rest.q) < 1e-2 * np.linalg.norm(rest.q)


@pytest.mark.slow
def test_the_loop_on_a_kept_threshold_is_the_loop_on_its_own():
    """The loop inside keep_thresholds, after the same threshold (a design's), gives the
    loop computed alone: the same events to round-off, its threshold not recomputed."""
    sc = _valve()
    opts = CouplingOptions(mesh=COARSE)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        alone = predict_loop(sc, 3, opts)
        with keep_thresholds():
            _, domain = coupled_setup(sc, 3, opts)
            o3, _ = coupled_setup(sc, 3, opts)
            model = CapModel.from_shell(sc.shell)
            res = coupled_threshold(model, sc.scales.R_over_Rc, o3, domain)
            solves = res.flow_solves
            reused = predict_loop(sc, 3, opts)
    assert reused.snap_Q_ml_min == pytest.approx(alone.snap_Q_ml_min, rel=1e-9)
    assert reused.S_bar == pytest.approx(alone.S_bar, rel=1e-9)
    for key in ("lift_Q_ml_min", "reset_Q_ml_min"):
        # the states after the threshold start from its problem's quasi-Newton history
        # as the loop alone does: the same to the coupling's tolerance or better
        assert getattr(reused, key) == pytest.approx(getattr(alone, key), rel=1e-4)
    # the loop's count includes the kept threshold's solves (its data), as alone
    assert reused.flow_solves == alone.flow_solves
    assert solves > 0

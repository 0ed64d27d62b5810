"""Levels 2 and 3 along the path the shell takes: the coupled ovalised branch (issue 21)."""

import contextlib
import io
import json
import math
import warnings

import meshio
import numpy as np
import pytest
import scipy.sparse as sp

from skfsi.cli import main
from skfsi.coupling.coupled import CoupledCap, CouplingOptions
from skfsi.coupling.ovalised import axisymmetric_part, coupled_branch_snap
from skfsi.shell import CapModel, snap
from skfsi.shell import harmonic as hm
from skfsi.shell import ovalised as ov
from skfsi.shell.harmonic_element import COS
from skfsi.shell.loads import Traction


class UniformFlow(CoupledCap):
    """A coupled problem whose 'flow' is a uniform pressure on every shape: its coupled
    ovalised branch is the level-1 branch, its fixed point converged in one pass."""

    def unit_traction(self, q, lam=math.nan, same=False, seal=None):
        self.flow_solves += 1
        shape = self.model.gauss_s.shape
        return Traction(-np.ones(shape), np.zeros(shape))


@pytest.fixture(scope="module")
def uniform():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = CapModel(theta=math.radians(60), h_over_R=0.02, nu=0.5, elements=24)
    T = Traction(-np.ones(m.gauss_s.shape), np.zeros(m.gauss_s.shape))
    chk = hm.shell_harmonics(snap(m.loaded(T)), 3)
    return m, chk


@pytest.mark.slow
@pytest.mark.parametrize("watch", [False, True])
def test_a_uniform_flow_gives_the_level_one_snap(uniform, watch):
    """Under a 'flow' that is a uniform pressure the coupled ovalised snap is the level-1
    branch's: its limit point (K = 4, the classes not watched) to the maximum's lam_rtol,
    or (watched) K = 4's secondary bifurcation in the odd class to the bisection's 1e-3;
    each coupled state converges in one pass. A uniform pressure does not answer the
    shape: the flow's response is left out (flow_response=False)."""
    m, chk = uniform
    assert chk.first is not None and chk.first.n == 2
    br = ov.ovalised_branch(chk.first.crossing, 2, 4, watch=watch, lam_stop=2 * chk.fold.lam)
    problem = UniformFlow(m, 1.0, CouplingOptions(lam_rtol=1e-6))
    res = coupled_branch_snap(problem, chk, 4, branch=br, watch=watch, flow_response=False)
    assert res.response is None and res.lam_held is None
    assert res.n == 2
    if watch:
        assert br.end == "secondary bifurcation" and res.end.startswith("secondary")
        assert res.lam == pytest.approx(br.lam_snap, rel=2e-3)
    else:
        assert br.end == res.end == "limit point"
        # the coupled maximum stops once its parabola predicts a gain below lam_rtol
        # (1e-6), the branch's limit point is refined to 1e-7 in arc length: a few lam_rtol
        assert res.lam == pytest.approx(br.lam_snap, rel=4e-6)
        assert res.w == pytest.approx(br.w_snap, rel=2e-3)  # lam is flat there, w is not
    assert all(s.iterations == 1 and s.residuals == [0.0] for s in res.states)
    # the snap's coupled state is the m = 0 part of its ovalised state
    assert np.array_equal(res.state.q, axisymmetric_part(res.problem, res.q))
    assert res.lam_follower == br.lam_snap


def test_the_n_block_is_half_the_harmonic_tangent(uniform):
    """FourierShell's wave-number-n block at an axisymmetric state is half the harmonic
    check's K_n (the mean of cos^2 n phi): the factor flow_response_shift gives A_n."""
    m, chk = uniform
    p = chk.first.crossing
    prob = ov.FourierShell(m, 2, 3, p.load)
    N = prob.harmonics * prob.nd
    K = prob._forms(
        prob.from_axisymmetric(p.q), p.lam, prob.ms, COS, False, True, sp.identity(N, format="csc")
    )[3].K.toarray()
    f = hm.forms(m, p.q, p.lam, p.load)
    Kn, _, Kg = hm.mode_matrices(f, 2, constrained=False)
    Kh = hm.dense(Kn) - f.lam_cp * hm.dense(Kg)
    nd = prob.nd
    assert np.abs(K[nd : 2 * nd, nd : 2 * nd] - 0.5 * Kh).max() < 1e-13 * np.abs(Kh).max()
    # and the m = 0 part of an axisymmetric state is that state
    assert np.allclose(axisymmetric_part(prob, prob.from_axisymmetric(p.q)), p.q, atol=1e-15)


def test_a_watched_class_carries_the_flow_response_of_its_wave_numbers(uniform):
    """FlowLoadedShell's class tangent at an axisymmetric state: each wave number's block
    is half the harmonic check's K_m - lam c_p A_m (mode_matrices with the flow's
    stiffness ``A_m``; here seeded dense matrices of K_m's size), in the class's
    constrained basis, to round-off; without ``class_response`` it is FourierShell's
    to the bit, and a class whose ``A_m`` is missing is refused."""
    from skfsi.coupling.flow_response import FlowLoadedShell
    from skfsi.shell.fourier_algebra import constraint_basis

    m, chk = uniform
    p = chk.first.crossing
    base = ov.FourierShell(m, 2, 3, p.load)
    rng = np.random.default_rng(1)
    nd = base.nd
    scale = np.abs(hm.dense(hm.mode_matrices(hm.forms(m, p.q, p.lam, p.load), 1,
                                             constrained=False)[2])).max()  # fmt: skip
    A = {k: scale * rng.standard_normal((nd, nd)) for k in range(1, 7)}
    prob = FlowLoadedShell(m, 2, 3, p.load, class_response=A)
    off = FlowLoadedShell(m, 2, 3, p.load)
    q = prob.from_axisymmetric(p.q)
    f = hm.forms(m, p.q, p.lam, p.load, lambda k: A[k])
    for c in prob.watched_classes:
        K = prob.class_tangent(q, p.lam, c).K.toarray()
        blocks = []
        for k in c.ps:
            Kn, _, Kg = hm.mode_matrices(f, k, constrained=False)  # dense with the flow's
            blocks.append(0.5 * (Kn - f.lam_cp * Kg))
        P = constraint_basis(m, c.ps, c.fam, None, None)[0]
        ref = (P.T @ sp.block_diag(blocks) @ P).toarray()
        assert np.abs(K - ref).max() < 1e-12 * np.abs(ref).max()
        K0 = off.class_tangent(q, p.lam, c).K
        assert (K0 != base.class_tangent(q, p.lam, c).K).nnz == 0
        assert np.abs(K - K0.toarray()).max() > 0.1 * f.lam_cp * scale  # it is there
    short = FlowLoadedShell(m, 2, 3, p.load, class_response={1: A[1]})
    with pytest.raises(ValueError, match="no A_m for m = \\[3"):
        short.class_tangent(q, p.lam, prob.watched_classes[0])


@pytest.mark.slow
def test_level_three_follows_the_coupled_ovalised_branch(tmp_path):
    """Issue 21's acceptance at level 3 (theta = 60 deg, R/h = 50, delta = 0.7): n = 2
    crosses at 0.43 of the coupled fold, the coupled ovalised branch's first instability
    (a secondary bifurcation into the odd class, validation/coupled_ovalised.py) is the
    threshold, between the crossing and the fold, which stays as axisymmetric_Q_cr_ml_min
    (today's Q_cr, 656.03 mL/min to the coupling's tolerance); --vtu writes the ovalised
    shell at its snap in 3-D, readable by meshio, its rim out of round."""
    out = tmp_path / "out"
    args = ["snap", "--level", "3", "--R-mm", "15", "--h-mm", "0.3", "--theta-deg", "60"]
    args += ["--Rc-mm", "18.55769", "--vtu", str(out), "--json"]
    buf = io.StringIO()
    with warnings.catch_warnings(), contextlib.redirect_stdout(buf):
        warnings.simplefilter("ignore")
        assert main(args) == 0
    r = json.loads(buf.getvalue())
    lv = r["levels"]["3"]
    assert lv["snap_n"] == 2 and lv["asymmetric_n"] == 2
    assert lv["axisymmetric_Q_cr_ml_min"] == pytest.approx(656.03, rel=1e-4)
    assert lv["asymmetric_Q_cr_ml_min"] < lv["Q_cr_ml_min"] < lv["axisymmetric_Q_cr_ml_min"]
    assert lv["snap_end"].startswith(("secondary bifurcation", "limit point"))
    assert abs(lv["snap_flow_shift"]) < 0.05  # the flow's m = n response, measured
    shell = next(f for f in r["vtu"] if f.endswith("-shell3d.vtu"))
    m = meshio.read(shell)
    P, d = m.points, m.point_data["displacement"]
    R, h = 15e-3, 0.3e-3
    assert "quad" in m.cells_dict and d.shape == P.shape
    assert np.abs(np.linalg.norm(P + [0.0, 0.0, R], axis=1) - R).max() < 1e-9 * R
    rim = np.isclose(P[:, 2], P[:, 2].min(), atol=1e-12)  # the reference rim's ring
    radius = np.hypot(*(P[rim] + d[rim])[:, :2].T)
    # n = 2: out of round (0.59 h at the secondary bifurcation; a revolved state's rim is
    # round to round-off, tests/test_ovalised.py)
    assert np.ptp(radius) > 0.2 * h


#: theta 45 deg, R/h 50, delta 0.7: a Fig. 4 cap whose n = 2 crossing lies below the
#: coupled march (on the path's estimated part) and whose level-1 snap is an ovalised
#: limit point (validation/results/ovalised_map.csv)
_CAP45 = {"R-mm": 15.0, "h-mm": 0.3, "theta-deg": 45.0, "E-MPa": 1.1, "nu": 0.5,
          "Rc-mm": 15.0 * math.sin(math.radians(45.0)) / 0.7}  # fmt: skip


def _level_one_ratio(theta_deg: float, R_over_h: float) -> float:
    import csv
    from pathlib import Path

    path = Path(__file__).parents[1] / "validation" / "results" / "ovalised_map.csv"
    for r in csv.DictReader(path.open()):
        if (float(r["theta_deg"]), float(r["R_over_h"])) == (theta_deg, R_over_h):
            assert r["snap_end"] == "limit point" and int(r["snap_n"]) == 2
            return float(r["snap_over_fold"])
    raise AssertionError(f"no row theta {theta_deg}, R/h {R_over_h} in {path}")


@pytest.mark.slow
@pytest.mark.parametrize("level", [2, 3])
def test_the_45_degree_cap_snaps_on_its_coupled_ovalised_branch(level):
    """theta 45 deg, R/h 50, delta 0.7 along the real path: the coupled ovalised branch's
    limit point (n = 2) is the threshold, above the crossing (a stable branch: b > 0) and
    below the fold, its ratio to the fold within 0.1 of level 1's (0.913; the coupled
    levels' ratios lie 0.01-0.13 above level 1's at lambda 10-13, ovalised_map*.csv).
    Before: the march's first coupled state was the branch's best and the maximum's
    search stepped below the predictor's start, or (level 3) the secondary bifurcation
    found in the same step past the maximum was reported; either way snap_n null, the
    fold reported."""
    from skfsi.coupling import predict_threshold
    from skfsi.scene import Scene

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        th = predict_threshold(Scene.from_lab(_CAP45), level, axisymmetric=False)
    assert th.asymmetric_n == 2 and th.snap_n == 2 and th.snap_end == "limit point"
    assert th.asymmetric_Q_cr_ml_min < th.Q_cr_ml_min < th.axisymmetric_Q_cr_ml_min
    ratio = th.Q_cr_ml_min / th.axisymmetric_Q_cr_ml_min
    assert ratio == pytest.approx(_level_one_ratio(45.0, 50.0), abs=0.1)


@pytest.mark.slow
def test_a_crossing_on_the_estimated_path_is_corrected_on_coupled_states():
    """theta 45 deg, R/h 50, delta 0.7, level 3: the n = 2 crossing lies below the coupled
    march; its correction by two coupled states next to it agrees with the crossing of
    mu_2 between converged coupled states 0.005 apart in w around it (1e-3 in lam; the
    two agree to 1e-4). Before: the second coupled solve, started 0.015 up in w from the
    first state's own shape, failed (and at level 2 converged to another equilibrium at
    0.28 of the fold), so the estimate, 1.5 % low, was reported."""
    from skfsi.coupling.coupled import coupled_threshold
    from skfsi.coupling.levels import coupled_setup
    from skfsi.scene import Scene

    scene = Scene.from_lab(_CAP45)
    S = scene.scales
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = CapModel.from_shell(scene.shell)
        opts, domain = coupled_setup(scene, 3)
        res = coupled_threshold(model, S.R_over_Rc, opts, domain)
        problem = CoupledCap(model, S.R_over_Rc, opts, domain)
        rest = problem.unit_traction(np.zeros(model.ndof), 0.0)
        chk = hm.coupled_harmonics(model, res.path, res.state, 4, problem.solve_at, rest)
    f = chk.first
    assert f.n == 2 and f.crossing.exact and f.crossing.w < res.path[0].w
    assert any("corrected by two coupled solves" in s for s in chk.notes)
    # mu_2 on converged coupled states: down the path from the march's first state
    prev, mus = res.path[0], []
    for w in (0.32, 0.31, 0.305, 0.30):
        st = problem.solve_at(w, prev.q + prev.dq_dw * (w - prev.w),
                              prev.lam + prev.slope * (w - prev.w), prev.traction)  # fmt: skip
        p = hm.PathPoint(model, st.q, st.lam, st.w, st.traction)
        mus.append((st, hm.mode_eigenvalue(p.forms(), 2)))
        prev = st
    (a, mu_a), (b, mu_b) = mus[-1], mus[-2]
    assert mu_a > 0.0 > mu_b  # the crossing lies between w = 0.300 and 0.305
    t = mu_a / (mu_a - mu_b)
    lam = a.lam + t * (b.lam - a.lam)
    assert f.crossing.w == pytest.approx(a.w + t * (b.w - a.w), abs=2e-4)
    assert f.crossing.lam == pytest.approx(lam, rel=1e-3)


@pytest.mark.slow
def test_the_flow_response_moves_the_limit_point_by_the_load_it_adds_there():
    """theta 45 deg, R/h 50, delta 0.7, level 2 (a limit point, n = 2), the coupling to
    1e-6: the snap with the flow's response to its m = n part less the held branch's is
    the load the response adds at the snap's w (snap_flow_shift: at a maximum of lam(w)
    the two agree to second order, ~5e-7, and to the flow meshes' history, 5e-5 of the
    load measured between two problems without the response). Measured: +6.3e-4 of the
    load; the held branch is today's (flow_response_shift's estimate there 4.3e-4).
    Switched off, coupled_branch_snap is today's to the last digit (validation:
    ovalised_map_coupled.csv's held rows)."""
    from skfsi.coupling.coupled import coupled_threshold
    from skfsi.coupling.flow_response import flow_response_shift
    from skfsi.coupling.levels import coupled_setup
    from skfsi.scene import Scene

    scene = Scene.from_lab(_CAP45)
    S = scene.scales
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = CapModel.from_shell(scene.shell)
        opts, domain = coupled_setup(scene, 2, CouplingOptions(tol=1e-6, lam_rtol=1e-7))
        res = coupled_threshold(model, S.R_over_Rc, opts, domain)
        problem = CoupledCap(model, S.R_over_Rc, opts, domain)
        rest = problem.unit_traction(np.zeros(model.ndof), 0.0)
        chk = hm.coupled_harmonics(model, res.path, res.state, 4, problem.solve_at, rest)
        on = coupled_branch_snap(problem, chk)
        off = coupled_branch_snap(problem, chk, flow_response=False)
    assert on.n == off.n == 2 and on.end == off.end == "limit point"
    assert len(on.response.ws) >= 1 and on.response.ws[0] == chk.first.crossing.w
    shift = flow_response_shift(on, S.R_over_Rc, False)["dlam_over_lam"]
    effect = on.lam / off.lam - 1.0
    assert shift > 2e-4  # the response stiffens the ovalised cap at level 2
    assert effect == pytest.approx(shift, abs=1.5e-4)


#: theta 90 deg, R/h 33, delta 0.7 (a Fig. 4 cap): the level-2 branch whose predictor
#: without the flow's response ended far past the coupled branch's own end
_CAP90 = {"R-mm": 15.0, "h-mm": 15.0 / 33.0, "theta-deg": 90.0, "E-MPa": 1.1, "nu": 0.5,
          "Rc-mm": 15.0 / 0.7}  # fmt: skip


@pytest.mark.slow
def test_the_predictor_carries_the_flow_response_the_coupled_march_does():
    """theta 90 deg, R/h 33, delta 0.7, level 2, on coarse meshes (16 shell elements, the
    flow mesh at size 2; 7 s): the predictor is followed under the crossing's traction
    and A_n, as the coupled states are; it ends at a secondary bifurcation of the tilt
    class (its eigenvalue 1e-2 of the next one's, so where it crosses moves with any
    load), and the coupled branch's, bisected on coupled states, lies within 3 % of it in
    w (the coupled traction's effect: w/R 0.689 against 0.679; 0.5664 against 0.5659 on
    the default meshes). Before: the predictor, without the response, ended at w/R 1.11
    (1.18 on the default meshes), the march started 4 of its states below, at w/R 1.03, where the
    coupled fixed point with the response diverged (lam 3e-3, then 0.4): the fold was
    reported (snap_n null)."""
    from skfsi.coupling.coupled import coupled_threshold
    from skfsi.coupling.levels import coupled_setup
    from skfsi.mesh import GradedSpec
    from skfsi.scene import Scene

    scene = Scene.from_lab(_CAP90)
    S = scene.scales
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = CapModel.from_shell(scene.shell, 16)
        opts, domain = coupled_setup(scene, 2, CouplingOptions(mesh=GradedSpec(size=2.0)))
        res = coupled_threshold(model, S.R_over_Rc, opts, domain)
        problem = CoupledCap(model, S.R_over_Rc, opts, domain)
        rest = problem.unit_traction(np.zeros(model.ndof), 0.0)
        chk = hm.coupled_harmonics(model, res.path, res.state, 8, problem.solve_at, rest)
        on = coupled_branch_snap(problem, chk)
    assert chk.first.n == 2 and on.n == 2
    br = on.branch
    assert br.problem.response is on.response.matrices[0]  # the crossing's A_n
    assert br.end == "secondary bifurcation" and on.end.startswith("secondary bifurcation")
    assert on.w == pytest.approx(br.w_snap, rel=0.03)
    assert chk.first.crossing.lam < on.lam < res.lam

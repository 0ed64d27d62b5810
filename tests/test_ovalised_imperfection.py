"""The imperfect cap: a stress-free imperfection of the critical mode's shape, to its snap."""

import math

import numpy as np
import pytest

from skfsi.shell import CapModel, snap
from skfsi.shell import harmonic as hm
from skfsi.shell import ovalised as ov
from skfsi.shell.imperfect import (
    check_imperfection,
    imperfect_branch,
    imperfect_snap,
    imperfection_fields,
)


@pytest.fixture(scope="module")
def clamped_lambda8():
    """Huang's clamped cap, lambda = 8, R/h = 100, nu = 1/3: bifurcation into n = 4, b < 0."""
    nu, hr, lam = 1 / 3, 0.01, 8.0
    theta = math.acos(1 - lam**2 / (4 * math.sqrt(3 * (1 - nu**2))) * hr)
    m = CapModel(theta=theta, h_over_R=hr, nu=nu, elements=16, rim="clamped")
    chk = hm.shell_harmonics(snap(m), 4)
    p = chk.first.crossing
    return m, chk, p, hm.koiter(p, chk.first.n)


def _koiter_knockdown(k, xi_bar: float) -> float:
    """Koiter's 2/3-power law (:attr:`Koiter.knockdown`) at amplitude ``xi_bar``."""
    return 1.0 - 3.0 / 2.0 ** (2 / 3) * abs(k.alpha * xi_bar) ** (2 / 3) * (-k.b) ** (1 / 3)


def test_the_unloaded_imperfect_cap_is_stress_free(clamped_lambda8):
    """Unloaded and undisplaced, the imperfect cap stores no energy and carries no force
    (its strains are measured from those of its own shape); displaced, it stores energy,
    whose gradient is its internal force (central differences) and whose stress is not
    that of the perfect cap displaced by imperfection and displacement together."""
    m, _, p, k = clamped_lambda8
    perfect = ov.FourierShell(m, k.n, 3)
    A0 = imperfection_fields(perfect, k, 0.5)
    prob = ov.FourierShell(m, k.n, 3, imperfection=A0)
    q0 = np.zeros(prob.ndof)
    r, g, _ = prob.evaluate(q0, 0.0)
    r_p = perfect.evaluate(perfect.from_fields(A0), 0.0)[0]
    # round-off of the strains (~1e-16) against the perfect cap's force at the same shape
    assert np.abs(r).max() < 1e-10 * np.abs(r_p).max()
    assert abs(prob.energy(q0)) < 1e-20
    dq = np.random.default_rng(3).standard_normal(prob.ndof) * m.h_over_R
    q = 0.3 * dq
    eps = 1e-4
    dE = (prob.energy(q + eps * dq) - prob.energy(q - eps * dq)) / (2 * eps)
    assert dE == pytest.approx(float(prob.evaluate(q, 0.0)[0] @ dq), rel=1e-6)
    # the load acts on the imperfect surface: its load vector is the perfect cap's there
    g_p = perfect.evaluate(perfect.from_fields(A0) + q, 0.0)[1]
    assert np.abs(prob.evaluate(q, 0.0)[1] - g_p).max() < 1e-12 * np.abs(g_p).max()


def test_the_imperfect_tangent_matches_finite_differences(clamped_lambda8):
    m, _, p, k = clamped_lambda8
    perfect = ov.FourierShell(m, k.n, 3)
    prob = ov.FourierShell(m, k.n, 3, imperfection=imperfection_fields(perfect, k, 0.3))
    A, _ = ov._koiter_fields(p, k, 1.0, 3, prob.nd)
    q, lam = prob.from_fields(A), k.lam_c
    _, _, K = prob.evaluate(q, lam)
    dq = np.random.default_rng(0).standard_normal(prob.ndof) * m.h_over_R
    e = 1e-5
    fd = (prob.evaluate(q + e * dq, lam, False)[0] - prob.evaluate(q - e * dq, lam, False)[0]) / (
        2 * e
    )
    # as the perfect cap's (test_ovalised.py): truncation ~eps^2, measured ~1e-9 relative
    assert np.abs(fd - K @ dq).max() < 1e-7 * np.abs(K @ dq).max()


def test_the_imperfect_snap_follows_koiters_two_thirds_law(clamped_lambda8):
    """b < 0: the imperfect cap's limit point tends to Koiter's asymptotic knock-down
    ``1 - (3 / 2^(2/3)) (alpha xi_bar)^(2/3) (-b)^(1/3)`` as xi_bar -> 0. The law's next
    term is relatively O(xi_bar^(2/3)): measured (K = 6) 8.9e-4 of 1 - lam/lam_c at
    xi_bar = 1e-3 and 6.9e-3 at 1e-2, 0.079 at 0.1 (0.730 against Koiter's 0.707)."""
    m, chk, p, k = clamped_lambda8
    errors = []
    for xi_bar in (1e-3, 1e-2):
        br = imperfect_branch(p, k.n, xi_bar, 4, koiter_result=k)
        assert br.end == "limit point" and br.imperfection == xi_bar
        rho, rho_k = br.lam_snap / k.lam_c, _koiter_knockdown(k, xi_bar)
        err = abs((1 - rho) - (1 - rho_k)) / (1 - rho_k)
        assert err < xi_bar ** (2 / 3)
        errors.append(err)
        # the path leaves the axisymmetric one smoothly: no bifurcation, the mode grows
        # all along it (its first state, load-controlled below the turn, has some already)
        assert np.all(np.diff(br.xi) > 0) and br.xi[0] > 0.0
    # converging at least at the law's rate (10^(2/3) = 4.6 per decade; measured 7.8)
    assert errors[0] * 3.0 < errors[1]


def test_work_of_the_pressure_is_the_strain_energy(clamped_lambda8):
    """Along the imperfect cap's path the work of the follower pressure, int lam g . dq
    (trapezoidal rule over the states), equals the change of the strain energy, to the
    rule's error (estimated by Richardson from every other state: second order; measured
    7.8e-5 of the energy on the 37 states to the limit point, 3.1e-4 on every other)."""
    m, chk, p, k = clamped_lambda8
    ds = 0.01 * k.lam_c
    br = imperfect_branch(p, k.n, 0.1, 3, koiter_result=k, ds=ds, ds_max=ds, watch=False)
    prob = br.problem
    states = br.states
    assert len(states) > 20
    f = [st.lam * prob.evaluate(st.q, st.lam, False)[1] for st in states]

    def work(idx):
        return sum(0.5 * (f[i] + f[j]) @ (states[j].q - states[i].q)
                   for i, j in zip(idx[:-1], idx[1:], strict=True))  # fmt: skip

    idx = list(range(len(states)))
    if len(idx) % 2 == 0:
        idx = idx[1:]  # an odd count: the coarse rule on the same ends
    W_h, W_2h = work(idx), work(idx[::2])
    dE = prob.energy(states[idx[-1]].q) - prob.energy(states[idx[0]].q)
    assert dE > 0.0
    assert abs(W_h - dE) < abs(W_h - W_2h)
    assert abs(W_h - dE) < 1e-3 * dE


def test_imperfection_amplitude_is_checked():
    for bad in (0.0, -0.1, 6.0, float("nan")):
        with pytest.raises(ValueError, match="imperfection"):
            check_imperfection(bad)
    assert check_imperfection(0.1) == 0.1


def test_an_axisymmetric_fold_is_knocked_down_linearly():
    """Where no wave number crosses before the fold the critical mode is the fold's own
    (axisymmetric, oriented as the cap deforms): the imperfect cap's limit point lies below
    the fold by an amount linear in xi_bar (a regular limit point: O(xi_bar^2) next;
    measured 4.32e-4 at 1e-3, 4.32e-3 at 1e-2, 0.043 at 0.1), and no wave number crosses
    before it (the check's n = 1 .. 6 watched; mu_1 at the fold is 1.2e-3 E h / R^2)."""
    m = CapModel(theta=math.radians(30), h_over_R=1 / 65.22, nu=0.5, elements=16)
    chk = hm.shell_harmonics(snap(m), 6)
    assert chk.first is None
    gaps = []
    for xi_bar in (1e-3, 1e-2):
        ps = imperfect_snap(chk, xi_bar)
        assert ps.n == 0 and ps.end == "limit point" and ps.branch.imperfection == xi_bar
        gaps.append(1.0 - ps.ratio)
    assert gaps[0] > 0.0
    assert gaps[1] / gaps[0] == pytest.approx(10.0, rel=0.05)


def _cli(*args):
    import subprocess
    import sys

    p = subprocess.run(
        [sys.executable, "-m", "skfsi", "shell", *args, "--json"], capture_output=True, text=True
    )
    return p


@pytest.mark.slow
def test_cli_imperfection_keys():
    """``skfsi shell --modes 4 --imperfection 0.01`` on Huang's clamped cap (lambda = 8, 16
    elements): the imperfect_snap_* keys next to every key --modes gave; the knock-down
    of the snap (here the bifurcation itself, b < 0) measured 0.93735 at K = 8 (0.93735
    at K = 4 and 6), within Koiter's asymptotic error of his 0.93692."""
    import json

    base = ("--rim", "clamped", "--theta-deg", "25.575", "--R-over-h", "100", "--nu",
            "0.3333333", "--elements", "16", "--modes", "4")  # fmt: skip
    p = _cli(*base, "--imperfection", "0.01")
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    for key in ("snap_n", "snap_dp_over_dp_s", "koiter_b", "imperfect_dp_over_dp_s",
                "eigenvalues_at_fold", "asymmetric_n"):  # fmt: skip
        assert key in d
    assert d["imperfection_over_h"] == 0.01 and d["imperfect_snap_n"] == 4
    assert d["imperfect_snap_end"] == "limit point"
    ratio = d["imperfect_snap_over_snap"]
    assert ratio == pytest.approx(d["imperfect_snap_dp_over_dp_s"] / d["snap_dp_over_dp_s"])
    assert ratio == pytest.approx(0.93735, abs=2e-4)
    koiter = d["imperfect_dp_over_dp_s"] / d["snap_dp_over_dp_s"]
    assert abs((1 - ratio) - (1 - koiter)) < 0.01 ** (2 / 3) * (1 - koiter)


def test_cli_refuses_bad_imperfections():
    for bad, why in ((("--imperfection", "0.1"), "needs --modes"),
                     (("--modes", "4", "--imperfection", "-1"), "imperfection = -1")):  # fmt: skip
        p = _cli(*bad)
        assert p.returncode == 2 and why in p.stderr


@pytest.mark.slow
def test_the_imperfect_snap_tends_to_the_perfect_one_where_b_is_positive():
    """theta = 45 deg, R/h = 50, point-held (b = +0.031, n = 2): the perfect cap snaps at
    the ovalised branch's limit point (0.9127 of its fold); the imperfect one's limit point
    tends to it as xi_bar -> 0, about linearly (a regular perturbation of the branch far
    from the bifurcation; validation/ovalised_imperfection.csv: 0.9982 of it at 0.01,
    0.9887 at 0.1), at least at Koiter's 2/3 power."""
    from skfsi.scene import Shell
    from skfsi.shell import shell_snap

    shell = Shell(R=15e-3, h=15e-3 / 50, theta=math.radians(45), E=1.1e6, nu=0.5)
    chk = hm.shell_harmonics(shell_snap(shell).snapping, 4)
    k = hm.koiter(chk.first.crossing, chk.first.n)
    perfect = ov.path_snap(chk, koiter_result=k)
    assert perfect.end == "limit point" and k.b > 0
    gaps = []
    for xi_bar in (1e-3, 1e-2):
        ps = imperfect_snap(chk, xi_bar, koiter_result=k)
        assert ps.n == 2 and ps.end == "limit point"
        gaps.append(1.0 - ps.ratio / perfect.ratio)
    assert 0.0 < gaps[0] < 10 ** (-2 / 3) * gaps[1]
    assert gaps[1] < 5e-3

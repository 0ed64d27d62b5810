"""The flow's own load stiffness of wave number n (skfsi.coupling.flow_stiffness): n = 0
against finite differences of the axisymmetric coupled residual, the coupled threshold's
singular tangent, the split from the follower load, the extension, and the dense path."""

from dataclasses import replace

import numpy as np
import pytest

from skfsi.coupling import CouplingOptions
from skfsi.coupling.coupled import CoupledCap
from skfsi.coupling.flow_stiffness import FlowStiffness
from skfsi.shell import harmonic as hm


def _smooth(model, n):
    """A smooth mode of 6 dofs per node (zero at the pole's held dofs)."""
    s = model.s
    x = np.zeros(6 * (model.elements + 1))
    x[0::6], x[1::6] = s**2, 2 * s
    x[2::6], x[3::6] = np.sin(3 * s) * s, np.sin(3 * s) + 3 * s * np.cos(3 * s)
    x[4::6], x[5::6] = (s**2, 2 * s) if n else (0 * s, 0 * s)
    return x


def _stiffness(scene, model, st, shear=True, kind="harmonic"):
    return FlowStiffness(model, st.q, st.solution, scene.scales.R_over_Rc, shear, kind)


@pytest.mark.parametrize("shear", [True, False])
def test_mode_zero_is_the_tangent_of_the_coupled_residual(coupled, shear):
    """K_0 - lam c_p A_0 is d/dq of the shell's residual under the flow's traction of the
    shape itself: the central difference of two flow solves on perturbed shapes."""
    scene, model, domain, res = coupled
    st = res.state
    opts = CouplingOptions(shear=shear)
    problem = CoupledCap(model, scene.scales.R_over_Rc, opts, domain)
    T0 = problem.unit_traction(st.q, st.lam)
    base = problem.kept_solution()
    fs = FlowStiffness(model, st.q, base, scene.scales.R_over_Rc, shear)
    f = hm.forms(model, st.q, st.lam, T0)
    K_int, _, K_g = hm.mode_matrices(f, 0, constrained=False)
    K_int, K_g = hm.dense(K_int), hm.dense(K_g)
    ax = np.array([6 * k + i for k in range(model.elements + 1) for i in range(4)])
    load_flow = -f.lam_cp * (K_g + fs(0))[np.ix_(ax, ax)]
    load_held = -f.lam_cp * K_g[np.ix_(ax, ax)]
    free = model.free
    for v in (st.dq_dw, _smooth(model, 0)[ax]):
        v = 0.01 * v / np.abs(v).max()
        h = 1e-4
        r = []
        for sign in (1.0, -1.0):
            q = st.q + sign * h * v
            T = problem.unit_traction(q, st.lam, same=True)
            r.append(model.evaluate(q, st.lam, tangent=False, load=T)[0])
        fd = (r[0] - r[1]) / (2 * h) - K_int[np.ix_(ax, ax)] @ v  # its load part
        err = np.linalg.norm((load_flow @ v - fd)[free]) / np.linalg.norm(fd[free])
        held = np.linalg.norm((load_held @ v - fd)[free]) / np.linalg.norm(fd[free])
        # measured (32 elements, size 1): 0.6-1.4 % with the flow, 24-53 % held
        assert err < 0.03 and held > 0.15
    assert problem.remeshes == 0


def test_the_coupled_threshold_is_where_the_mode_zero_tangent_is_singular(coupled):
    """The threshold is the maximum of lam(w), a limit point of the coupled problem: there
    its tangent K_0 - lam c_p A_0 is singular; the follower load alone misses it."""
    scene, model, _, res = coupled
    st = res.state
    f_held = hm.forms(model, st.q, st.lam, st.traction)
    f_flow = hm.forms(model, st.q, st.lam, st.traction, _stiffness(scene, model, st))
    mu_held, mu_flow = hm.mode_eigenvalue(f_held, 0), hm.mode_eigenvalue(f_flow, 0)
    # measured (32 elements, size 1): 7.0e-5 against 1.37e-3 E h / R^2
    assert abs(mu_flow) < 0.1 * abs(mu_held)


def test_a_rotation_about_the_axis_adds_nothing(coupled):
    """A rigid rotation about the axis turns the flow with the shell: the flow's Piola
    traction perturbation is all follower (the base traction turned), the rest vanishes."""
    scene, model, _, res = coupled
    st = res.state
    fs = _stiffness(scene, model, st)
    fs.torsion = True
    total, follower = fs.parts(0)
    s = model.s
    x = np.zeros(total.shape[0])
    _, tan, J = model.frame(st.q, s)
    x[4::6], x[5::6] = model.position(st.q, s)[1], J * tan[1]  # V = phi (the radius)
    # measured 9e-5 of the turned traction's work
    assert np.linalg.norm((total - follower) @ x) < 1e-3 * np.linalg.norm(follower @ x)


@pytest.mark.parametrize("n", [0, 1, 2, 3])
def test_the_follower_part_is_the_shells_load_stiffness(coupled, n):
    """The follower part subtracted on the flow's nodes is the shell's own K_g (its
    kinematics of wave number n: area change, turning of the normal and the tangent)."""
    scene, model, _, res = coupled
    st = res.state
    _, follower = _stiffness(scene, model, st).parts(n)
    f = hm.forms(model, st.q, st.lam, st.traction)
    K_g = hm.dense(hm.mode_matrices(f, n, constrained=False)[2])
    x = _smooth(model, n)
    # measured 3-7e-4 (32 elements); a wrong n-dependence or parity is O(1)
    assert np.linalg.norm(follower @ x - K_g @ x) < 5e-3 * np.linalg.norm(K_g @ x)


@pytest.mark.parametrize("n", [1, 2])
def test_the_flow_stiffness_does_not_depend_on_the_extension(coupled, n):
    scene, model, _, res = coupled
    st = res.state
    A = {k: _stiffness(scene, model, st, kind=k)(n) for k in ("harmonic", "stiffened")}
    x = _smooth(model, n)
    diff = np.linalg.norm((A["harmonic"] - A["stiffened"]) @ x)
    # the extensions agree in the continuum; on this coarse flow mesh (size 1.5) they
    # differ by its discretisation error: measured 0.76-0.77 % on the fixture's mesh made
    # at rest (87f6b7d), 1.3-1.4 % on the one made at the first state's shape (the coarse
    # rest traction's search), 2.3-2.5 % with the oldest dependencies (scikit-fem 10,
    # numpy 1.24); a wrong extension or shape derivative is O(1)
    assert diff < 5e-2 * np.linalg.norm(A["harmonic"] @ x)


def test_the_dense_path_with_no_flow_is_the_banded_one(coupled):
    """The flow's hook (dense K_n, LU, QZ) with A_n = 0 gives the held traction's mu_n and
    signs: switched off, the check is today's."""
    scene, model, _, res = coupled
    st = res.state
    zero = np.zeros((6 * (model.elements + 1),) * 2)
    f_band = hm.forms(model, st.q, st.lam, st.traction)
    f_dense = hm.forms(model, st.q, st.lam, st.traction, lambda n: zero)
    for n in range(4):
        K, _, _ = hm.mode_matrices(f_dense, n)
        assert K.shape[0] == K.shape[1]  # the dense path was taken
        mu_b, mu_d = hm.mode_eigenvalue(f_band, n), hm.mode_eigenvalue(f_dense, n)
        assert mu_d == pytest.approx(mu_b, rel=1e-7, abs=1e-10)
        assert hm.mode_sign(f_dense, n) == hm.mode_sign(f_band, n)


def _loaded_shells(scene, model, st, n=2, harmonics=3):
    """The FourierShell at the coupled state's traction, without and with the flow's
    response to its m = n part (A_n about the state)."""
    from skfsi.coupling.flow_response import FlowLoadedShell
    from skfsi.shell.ovalised import FourierShell

    A = _stiffness(scene, model, st)(n)
    held = FourierShell(model, n, harmonics, st.traction)
    return held, FlowLoadedShell(model, n, harmonics, st.traction, response=A), A


def test_the_flow_loaded_shell_at_an_axisymmetric_state_is_the_harmonic_check(coupled):
    """At the coupled threshold (an axisymmetric state) the n-block of the ovalised shell
    with the flow's response is half the harmonic check's K_n - lam c_p (K_g + A_n) (the
    mean of cos^2 n phi): the coupled branch bifurcates where the check with the flow's
    response crosses. The other blocks and the residual (no m = n part) are the held
    shell's; switched off (response None) it is the FourierShell exactly."""
    from skfsi.coupling.flow_response import FlowLoadedShell

    scene, model, _, res = coupled
    st = res.state
    held, flow, A = _loaded_shells(scene, model, st)
    q = held.from_axisymmetric(st.q)
    r0, g0, K0 = held.evaluate(q, st.lam)
    r1, g1, K1 = flow.evaluate(q, st.lam)
    assert np.array_equal(r0, r1) and np.array_equal(g0, g1)
    off = FlowLoadedShell(model, 2, 3, st.traction).evaluate(q, st.lam)
    assert np.array_equal(off[0], r0) and (off[2].K != K0.K).nnz == 0
    f = hm.forms(model, st.q, st.lam, st.traction, lambda n: A)
    Kn, _, Kg = hm.mode_matrices(f, 2, constrained=False)
    Kh = Kn - f.lam_cp * Kg  # the dense path: Kg holds K_g + A_n
    nd = held.nd
    idx = np.arange(held._offsets[1], held._offsets[2])
    Pn = held.P[nd : 2 * nd][:, idx].toarray()
    block = K1.dense()[np.ix_(idx, idx)]
    assert np.abs(block - 0.5 * Pn.T @ Kh @ Pn).max() < 1e-12 * np.abs(Kh).max()
    rest = np.setdiff1d(np.arange(held.ndof), idx)
    assert np.array_equal(K1.dense()[np.ix_(rest, rest)], K0.dense()[np.ix_(rest, rest)])
    # and the response is felt: A_n moves the block by more than round-off
    assert np.abs(block - K0.dense()[np.ix_(idx, idx)]).max() > 1e-6 * np.abs(Kh).max()


def test_the_flow_loaded_tangent_is_the_derivative_of_its_residual(coupled):
    """The displacement-dependent load's tangent and g = -dr/dlam against central
    differences at an ovalised state (the m = n part of a smooth field, 0.02 R)."""
    scene, model, _, res = coupled
    st = res.state
    _, flow, _ = _loaded_shells(scene, model, st)
    A = np.zeros((flow.harmonics, flow.nd))
    A[1] = 0.02 * _smooth(model, 2) / np.abs(_smooth(model, 2)).max()
    q = flow.from_axisymmetric(st.q) + flow.from_fields(A)
    r, g, K = flow.evaluate(q, st.lam)
    v = flow.from_fields(np.roll(A, 1, axis=0)) + q  # every wave number moved
    h = 1e-6
    fd = flow.evaluate(q + h * v, st.lam, False)[0] - flow.evaluate(q - h * v, st.lam, False)[0]
    assert np.linalg.norm(fd / (2 * h) - K @ v) < 1e-6 * np.linalg.norm(K @ v)
    dl = 1e-3 * st.lam
    fd = flow.evaluate(q, st.lam + dl, False)[0] - flow.evaluate(q, st.lam - dl, False)[0]
    assert np.linalg.norm(-fd / (2 * dl) - g) < 1e-9 * np.linalg.norm(g)


def test_every_state_of_the_threshold_gives_its_flow_on_its_own_shape(coupled):
    """A state whose fixed point the contraction's bound ended keeps its last pass's flow
    (not on ``st.q``: FlowStiffness refuses it); ``CoupledCap.state_solution`` gives the
    flow on the state's shape, so the flow's response about any state can be formed
    (``skfsi snap --flow-response`` failed on it)."""
    scene, model, domain, res = coupled
    problem = CoupledCap(model, scene.scales.R_over_Rc, CouplingOptions(), domain)
    ended = [s for s in res.path if not np.isnan(s.error_bound)]
    assert ended  # the Fig. 1c coarse threshold: 2 of its 3 states
    for s in res.path:
        sol = problem.state_solution(s)
        assert _stiffness(scene, model, replace(s, solution=sol))(2).shape[0] > 0
        if np.isnan(s.error_bound):
            assert sol is s.solution

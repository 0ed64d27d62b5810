"""The exact slope dlam/dw of the coupled path (skfsi.coupling.coupled_slope) against a
central difference of converged coupled states, and its zero at the coupled threshold."""


from skfsi.coupling import CouplingOptions
from skfsi.coupling.coupled import CoupledCap
from skfsi.coupling.coupled_slope import coupled_slope
from skfsi.coupling.problem import _along_tangent


def test_the_slope_is_the_difference_of_two_coupled_states(coupled):
    """At 0.9 w_cr: dlam/dw against the central difference of the coupled states at
    w +- h (h = 0.3 % and 1 % of w: the difference's own error from their change). The
    frozen traction's slope (the shell's, A_0 left out) is 13 % off: the test fails
    without the flow's shape derivative."""
    scene, model, domain, res = coupled
    problem = CoupledCap(model, scene.scales.R_over_Rc, CouplingOptions(tol=1e-7), domain)
    w0 = 0.9 * res.w
    st = problem.solve_at(w0, *_along_tangent(res.state, w0), res.state.traction)
    slope = coupled_slope(problem, st)
    fd = {}
    for f in (1e-2, 3e-3):
        h = f * w0
        lam = [
            problem.solve_at(w0 + s * h, *_along_tangent(st, w0 + s * h), st.traction).lam
            for s in (1.0, -1.0)
        ]
        fd[f] = (lam[0] - lam[1]) / (2.0 * h)
    fd_err = abs(fd[1e-2] - fd[3e-3])  # O(h^2): the larger step's error, bounding the smaller's
    # measured: slope 5.8704e-3, differences 5.8717e-3 and 5.8746e-3 (their change 3e-6),
    # the slope 7.2e-4 relative from the finer one: the shape derivative's discretisation
    # error on this mesh (the extension's), the coupling's tol 1e-7 below it
    assert abs(slope - fd[3e-3]) < max(3.0 * fd_err, 2e-3 * abs(fd[3e-3]))
    assert abs(st.slope - fd[3e-3]) > 0.05 * abs(fd[3e-3])
    assert problem.remeshes == 0


def test_the_slope_vanishes_at_the_coupled_threshold(coupled):
    """The march's maximum of lam(w) is a zero of the coupled slope (to the march's
    resolution), not of the frozen traction's (measured: 2.7e-5 against 1.0e-3)."""
    scene, model, domain, res = coupled
    problem = CoupledCap(model, scene.scales.R_over_Rc, CouplingOptions(), domain)
    slope = coupled_slope(problem, res.state)
    assert abs(slope) < 0.05 * abs(res.state.slope)

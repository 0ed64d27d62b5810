r"""The exact slope ``dlam/dw`` of the coupled path at a converged coupled state.

At a coupled equilibrium ``r(q, lam) = f_int(q) - lam c_p g(q; T(q)) = 0``, the traction
``T(q)`` the flow's on the shape ``q`` itself. Along the path,

.. math::

    (K_T - \lambda c_p A_0)\,\delta q = c_p g\,\delta\lambda, \qquad
    \frac{d\lambda}{dw} = \frac{1}{c\cdot(K_T - \lambda c_p A_0)^{-1} c_p g},

with ``K_T`` the shell's tangent under the traction held (follower), ``A_0`` the flow's
own load stiffness of wave number 0 (:mod:`skfsi.coupling.flow_stiffness`: the shape
derivative of the flow's traction) and ``w = c . q``. The maximum of ``lam(w)`` (the
threshold) is a root of this slope: a check of a threshold found otherwise
(``tests/test_coupling_newton.py``).

Cost: the assembly and factorisation of the mode-0 Stokes system's shape derivative and
of the extension, and one back-substitution per axisymmetric shell dof: about 5 flow
solves of the state (Fig. 1c, level 3), more than the coupled state itself (2-3). A
search of the threshold on it (secant steps from the one-way limit point) was measured
and dropped: it needs as many coupled states as the surrogate search on the open tube,
and 14-16 flow solves against the march's 17-25 on the valves, at 3.8-9x the CPU
(issue 23; ``validation/coupling_newton.py`` in commit e8af834).
"""

from __future__ import annotations

import time

import numpy as np

from ..shell import harmonic as hm
from .flow_stiffness import FlowStiffness
from .problem import CoupledCap, CoupledState

__all__ = ["coupled_slope"]

def coupled_slope(problem: CoupledCap, st: CoupledState) -> float:
    """``dlam/dw`` along the coupled path at the converged state ``st`` (dimensionless:
    ``lam`` in ``dp_b``, ``w`` in R), the flow's shape derivative included.

    The state's frozen-traction slope :attr:`CoupledState.slope` is this without ``A_0``.
    Adds the seconds spent to ``problem.slope_seconds`` (created if absent).
    """
    t0 = time.perf_counter()
    model = problem.model
    solution = problem.state_solution(st)
    fs = FlowStiffness(
        model, st.q, solution, problem.length_scale, problem.options.shear, "harmonic"
    )
    f = hm.forms(model, st.q, st.lam, st.traction)
    K_int, _, K_g = hm.mode_matrices(f, 0, constrained=False)
    ax = np.array([6 * k + i for k in range(model.elements + 1) for i in range(4)])
    K = hm.dense(K_int) - f.lam_cp * (hm.dense(K_g) + fs(0))
    K = K[np.ix_(ax, ax)]
    _, cg, _ = model.evaluate(st.q, st.lam, tangent=False, load=st.traction)
    fixed = model.fixed
    K[fixed, :] = 0.0
    K[:, fixed] = 0.0
    K[fixed, fixed] = 1.0
    dq = np.linalg.solve(K, cg)
    slope = 1.0 / (model.load_sign * dq[model.control_dof])
    problem.slope_seconds = getattr(problem, "slope_seconds", 0.0) + time.perf_counter() - t0
    return float(slope)

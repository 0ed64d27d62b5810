r"""The exact slope ``dlam/dw`` of the coupled path at a converged coupled state, and the
threshold's search on it (``CouplingOptions.search = "slope"``).

At a coupled equilibrium ``r(q, lam) = f_int(q) - lam c_p g(q; T(q)) = 0``, the traction
``T(q)`` the flow's on the shape ``q`` itself. Along the path,

.. math::

    (K_T - \lambda c_p A_0)\,\delta q = c_p g\,\delta\lambda, \qquad
    \frac{d\lambda}{dw} = \frac{1}{c\cdot(K_T - \lambda c_p A_0)^{-1} c_p g},

with ``K_T`` the shell's tangent under the traction held (follower), ``A_0`` the flow's
own load stiffness of wave number 0 (:mod:`skfsi.coupling.flow_stiffness`: the shape
derivative of the flow's traction) and ``w = c . q``. The maximum of ``lam(w)`` (the
threshold) is the root of this slope: :func:`_by_slope` finds it by secant steps
(:func:`skfsi.numerics.roots.secant`) from the one-way limit point.

Cost per state: the coupled fixed point (2-3 flow solves) and, for the slope, the
assembly and factorisation of the mode-0 Stokes system's shape derivative and of the
extension, with one back-substitution per axisymmetric shell dof: about 5 flow solves.
An experiment (``validation/coupling_newton.py``): the search needs as many coupled
states as the surrogate on the open tube (6 flow solves) and 15 flow solves against the
march's 17-23 on the valves, at 5-9x the CPU; not the default.
"""

from __future__ import annotations

import time

import numpy as np

from ..checks import ConvergenceError
from ..numerics.roots import Sample, Tolerance, secant
from ..shell import harmonic as hm
from .flow_stiffness import FlowStiffness
from .problem import CoupledCap, CoupledState, CouplingError

__all__ = ["coupled_slope"]

#: The second state's distance below the one-way limit point, relative.
NEWTON_OFFSET = 0.02
#: Coupled states the secant may place after the first two.
NEWTON_STATES = 6


def coupled_slope(problem: CoupledCap, st: CoupledState) -> float:
    """``dlam/dw`` along the coupled path at the converged state ``st`` (dimensionless:
    ``lam`` in ``dp_b``, ``w`` in R), the flow's shape derivative included.

    The state's frozen-traction slope :attr:`CoupledState.slope` is this without ``A_0``.
    Adds the seconds spent to ``problem.slope_seconds`` (created if absent).
    """
    t0 = time.perf_counter()
    model = problem.model
    fs = FlowStiffness(
        model, st.q, st.solution, problem.length_scale, problem.options.shear, "harmonic"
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


def _by_slope(problem: CoupledCap, at, w1: float, rtol: float) -> CoupledState | None:
    """The coupled maximum of ``lam(w)`` as the root of :func:`coupled_slope`: coupled
    states at the one-way limit point ``w1`` and :data:`NEWTON_OFFSET` below it, then
    secant steps on the slope until the gain the secant's curvature predicts from the
    last state to the root, ``slope^2 / (2 |curvature|)``, is below ``rtol`` (relative).
    Returns the last state, or None (the march takes over) where a solve fails or the
    secant does not converge in :data:`NEWTON_STATES` steps.
    """

    def evaluate(w: float, near: Sample):
        st = at(w)
        return coupled_slope(problem, st), st

    def done(a: Sample, b: Sample) -> bool:
        curvature = (b.f - a.f) / (b.x - a.x)
        if not curvature < 0.0:
            return False
        return b.f**2 / (2.0 * abs(curvature)) <= rtol * abs(b.data.lam)

    try:
        a = Sample(w1, *evaluate(w1, None))
        b = Sample((1.0 - NEWTON_OFFSET) * w1, *evaluate((1.0 - NEWTON_OFFSET) * w1, a))
        if done(a, b):
            return b.data
        root = secant(
            evaluate,
            a,
            b,
            Tolerance(max_iter=NEWTON_STATES, done=done),
            lo=0.2 * w1,
            hi=1.5 * w1,
            where="coupled threshold (slope)",
        )
    except (CouplingError, ConvergenceError):
        return None
    return root.sample.data

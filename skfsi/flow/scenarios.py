"""Rigid-obstacle scenarios: the disk or cap in Poiseuille flow, and the coaxial valve."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from ..checks import in_range
from ..geometry import cap, inverted_cap, obstacle_curve
from ..limits import VALVE_XI, flow_delta
from ..mesh import GradedSpec, MeshSpec
from ..result import Result, quantity
from .domain import FlowDomain
from .solver import solve_stokes

__all__ = ["drag", "valve", "ValveResult"]


def drag(delta: float, theta: float | None = None, spec: MeshSpec | GradedSpec | None = None):
    """Mesh and solve the rigid disk (or cap) of confinement ``delta`` in Poiseuille flow.

    ``delta`` in (0, 0.95] (``skfsi.limits.DELTA_FE_MAX``), ``theta`` in (0, pi/2] rad or
    None for the disk. ``spec``: a :class:`~skfsi.mesh.GradedSpec` (the default, the
    graded Delaunay mesh: Gamma to ~1e-4 at ~9k dofs, converging monotonically) or a
    :class:`~skfsi.mesh.MeshSpec` (the structured block mesh). For a tolerance with an
    error estimate use :func:`skfsi.flow.drag_to_tolerance`. A mesh estimated above
    ``skfsi.limits.FLOW_DOFS_MAX`` is refused before it is built.
    Returns a :class:`~skfsi.flow.FlowSolution`.
    """
    t0 = time.perf_counter()
    curve = obstacle_curve(flow_delta(delta), theta)
    tube = FlowDomain(None, GradedSpec() if spec is None else spec).mesh(curve)
    t_mesh = time.perf_counter() - t0
    sol = solve_stokes(tube)
    sol.seconds["mesh"] = t_mesh
    return sol


@dataclass(frozen=True)
class ValveResult(Result):
    """The coaxial valve of Fig. 5 with rigid caps (dimensionless, lengths in Rc).

    Its outputs are the fields declared with :func:`skfsi.result.quantity`
    (``as_dict``; ``skfsi valve`` reports them): ``S_bar`` is ``(dp_a - dp_b) / L`` over
    ``mu Umax / Rc^2``, the inlet-to-outlet pressure drop after snapping (inverted cap
    closing the inner tube) minus before, per tube length; ``dp_before``, ``dp_after``
    the two pressure drops, / (mu Umax / Rc).
    """

    xi: float = quantity("", "inner tube radius ratio Ri / Rc (the cap's rim sits on it)")
    theta: float = quantity("rad", "opening of the rigid cap")
    L: float = quantity("Rc", "inner tube length")
    S_bar: float = quantity(
        "", "jump of the pressure drop per length, snapped minus open / (mu Umax/Rc^2)"
    )
    dp_before: float = quantity("mu Umax/Rc", "inlet-to-outlet pressure drop with the open cap")
    dp_after: float = quantity(
        "mu Umax/Rc", "pressure drop with the inverted cap closing the inner tube"
    )
    dofs: int = quantity("", "velocity and pressure unknowns of the larger solve")
    seconds: float = quantity("s", "time of the two solves")


def valve(
    xi: float, theta: float, L: float = 10.0, spec: MeshSpec | GradedSpec | None = None
) -> ValveResult:
    """Pressure-drop jump of the snapping valve, from two rigid-cap Stokes solves.

    The cap's rim sits on the inner tube's radius (``R_p = Ri``); the tube starts where
    the inverted cap's rim lies, as in the paper's SI, so that the snapped cap closes it,
    and runs to the outlet (``L`` long, in Rc). ``spec``: the structured block mesh
    (default ``MeshSpec()``) or the graded one.
    Compare with :func:`skfsi.theory.valve_S_bar` (eq. 4); the difference times ``L`` is
    the part that does not grow with the tube length (entrance and exit losses).
    """
    t0 = time.perf_counter()
    xi = VALVE_XI.check(xi)
    theta = in_range("theta", theta, 0.0, math.pi / 2, hi_open=False, unit=" rad", hi_text="pi/2")
    R = xi / math.sin(theta)
    depth = R * (1.0 - math.cos(theta))
    # the paper's SI: the tube starts where the inverted cap's rim lies
    domain = FlowDomain.valve(xi, depth, L, MeshSpec() if spec is None else spec)
    drops, dofs = [], 0
    for curve in (cap(R, theta), inverted_cap(R, theta)):
        sol = solve_stokes(domain.mesh(curve))
        drops.append(sol.pressure_drop())
        dofs = max(dofs, sol.dofs)
    return ValveResult(
        xi, theta, L, (drops[1] - drops[0]) / L, drops[0], drops[1], dofs, time.perf_counter() - t0
    )

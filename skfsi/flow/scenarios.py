"""Rigid-obstacle scenarios: the disk or cap in Poiseuille flow, and the coaxial valve."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from ..checks import in_range, positive
from ..geometry import cap, inverted_cap, obstacle_curve
from ..mesh import InnerWall, MeshSpec, tube_mesh
from .solution import FlowSolution
from .solver import solve_stokes

__all__ = ["drag", "valve", "ValveResult"]


def drag(delta: float, theta: float | None = None, spec: MeshSpec | None = None) -> FlowSolution:
    """Mesh and solve the rigid disk (or cap) of confinement ``delta`` in Poiseuille flow."""
    t0 = time.perf_counter()
    tube = tube_mesh(obstacle_curve(delta, theta), spec)
    t_mesh = time.perf_counter() - t0
    sol = solve_stokes(tube)
    sol.seconds["mesh"] = t_mesh
    return sol


@dataclass(frozen=True)
class ValveResult:
    """The coaxial valve of Fig. 5 with rigid caps (dimensionless, lengths in Rc).

    Attributes
    ----------
    S_bar : float
        ``(dp_a - dp_b) / L`` over ``mu Umax / Rc^2``: the inlet-to-outlet pressure drop
        after snapping (inverted cap closing the inner tube) minus before, per tube length.
    dp_before, dp_after : float
        The two pressure drops, / (mu Umax / Rc).
    """

    xi: float
    theta: float
    L: float
    S_bar: float
    dp_before: float
    dp_after: float
    dofs: int
    seconds: float

    def as_dict(self) -> dict[str, float]:
        return dict(self.__dict__)


def valve(xi: float, theta: float, L: float = 10.0, spec: MeshSpec | None = None) -> ValveResult:
    """Pressure-drop jump of the snapping valve, from two rigid-cap Stokes solves.

    The cap's rim sits on the inner tube's radius (``R_p = Ri``); the tube starts where
    the inverted cap's rim lies, as in the paper's SI, so that the snapped cap closes it.
    Compare with :func:`skfsi.theory.valve_S_bar` (eq. 4); the difference times ``L`` is
    the part that does not grow with the tube length (entrance and exit losses).
    """
    t0 = time.perf_counter()
    xi = in_range("xi", xi, 0.0, 1.0, why="the inner tube must fit inside the channel")
    theta = in_range("theta", theta, 0.0, math.pi / 2, hi_open=False, unit=" rad", hi_text="pi/2")
    L = positive("L", L)
    R = xi / math.sin(theta)
    depth = R * (1.0 - math.cos(theta))
    wall = InnerWall(xi, depth, depth + L)
    drops, dofs = [], 0
    for curve in (cap(R, theta), inverted_cap(R, theta)):
        sol = solve_stokes(tube_mesh(curve, spec, wall))
        drops.append(sol.pressure_drop())
        dofs = max(dofs, sol.dofs)
    return ValveResult(
        xi, theta, L, (drops[1] - drops[0]) / L, drops[0], drops[1], dofs, time.perf_counter() - t0
    )

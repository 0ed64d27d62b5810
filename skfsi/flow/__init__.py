"""Axisymmetric Stokes flow around zero-thickness obstacles, Taylor-Hood P2-P1 on scikit-fem.

Dimensionless variables: lengths in ``Rc``, velocity in ``Umax``, pressure and stress in
``mu Umax / Rc``; forces in ``mu Umax Rc``.

* :mod:`~skfsi.flow.domain` :class:`FlowDomain`: the tube and the valve's inner tube,
  meshed and moved around any obstacle,
* :mod:`~skfsi.flow.forms` the weak forms,
* :mod:`~skfsi.flow.solver` :func:`solve_stokes` and the re-solving :class:`StokesSolver`,
* :mod:`~skfsi.flow.solution` :class:`FlowSolution`: drag, traction, nodal forces,
* :mod:`~skfsi.flow.scenarios` the rigid disk or cap (:func:`drag`) and the valve,
* :mod:`~skfsi.flow.accuracy` the drag to a tolerance with an error estimate, and its
  pressure and shear parts,
* :mod:`~skfsi.flow.fourier` :class:`FourierStokes`: Stokes flow of circumferential wave
  number m on the same meshes (rigid motions across the axis, forces, torques, traction),
* :mod:`~skfsi.flow.shape_derivative` :func:`traction_response`: the traction of wave
  number m caused by a shape perturbation of wave number m, by domain mapping.

The last two (and :mod:`~skfsi.flow.wall_traction`) are imported when one of their names
is first asked for.
"""

import importlib

from ..geometry import obstacle_curve
from .accuracy import DragEstimate, drag_parts, drag_to_tolerance
from .domain import FlowDomain
from .scenarios import ValveResult, drag, valve
from .solution import OBSTACLE_FACES, FlowSolution
from .solver import KrylovReport, StokesSolver, solve_stokes

#: The flow of wave number m and its shape derivative, imported on first use (the
#: axisymmetric drag and the coupling's levels use none of them: ~10 ms of the drag's
#: new process).
_ON_DEMAND = {
    "RIGID_MOTIONS": "fourier",
    "FourierSolution": "fourier",
    "FourierStokes": "fourier",
    "ShapeDerivative": "shape_derivative",
    "TractionResponse": "wall_traction",
    "traction_response": "wall_traction",
}


def __getattr__(name: str):
    if name not in _ON_DEMAND:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_ON_DEMAND[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_ON_DEMAND))


__all__ = [
    "DragEstimate",
    "FlowDomain",
    "drag_parts",
    "drag_to_tolerance",
    "FlowSolution",
    "FourierSolution",
    "FourierStokes",
    "KrylovReport",
    "OBSTACLE_FACES",
    "RIGID_MOTIONS",
    "ShapeDerivative",
    "StokesSolver",
    "TractionResponse",
    "ValveResult",
    "drag",
    "obstacle_curve",
    "solve_stokes",
    "traction_response",
    "valve",
]

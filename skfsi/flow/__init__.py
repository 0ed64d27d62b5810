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
"""

from ..geometry import obstacle_curve
from .accuracy import DragEstimate, drag_parts, drag_to_tolerance
from .domain import FlowDomain
from .fourier import RIGID_MOTIONS, FourierSolution, FourierStokes
from .scenarios import ValveResult, drag, valve
from .shape_derivative import ShapeDerivative
from .solution import OBSTACLE_FACES, FlowSolution
from .solver import KrylovReport, StokesSolver, solve_stokes
from .wall_traction import TractionResponse, traction_response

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

"""Axisymmetric Koiter shell on cubic Hermite elements (numba), with path following.

:class:`CapModel` discretises a cap (dimensionless: lengths in R, pressure in Zoelly's
``dp_b``); :func:`snap` finds the limit point, :func:`is_bistable` the inverted state;
:mod:`~skfsi.numerics.continuation` holds load control, displacement control and arc
length.
"""

from ..numerics.continuation import (
    Path,
    Problem,
    State,
    arc_length,
    arc_tangent,
    displacement_control,
    equilibrium_at_w,
    follow,
    limit_point,
    limit_points,
    load_control,
    min_eigenvalue,
    newton,
    newton_to_load,
)
from .loads import PRESSURE, Load, Pressure, Traction, VolumePressure
from .model import CapModel, LoadedCap
from .snapping import (
    LimitPoint,
    ShellSnap,
    Snapping,
    default_elements,
    full_path,
    inverted_state,
    is_bistable,
    past_fold,
    shell_snap,
    snap,
)

__all__ = [
    "CapModel",
    "Load",
    "LoadedCap",
    "PRESSURE",
    "Pressure",
    "Traction",
    "VolumePressure",
    "LimitPoint",
    "Path",
    "Problem",
    "ShellSnap",
    "Snapping",
    "State",
    "arc_length",
    "arc_tangent",
    "default_elements",
    "displacement_control",
    "equilibrium_at_w",
    "follow",
    "full_path",
    "inverted_state",
    "is_bistable",
    "limit_point",
    "limit_points",
    "load_control",
    "min_eigenvalue",
    "newton",
    "newton_to_load",
    "past_fold",
    "shell_snap",
    "snap",
]

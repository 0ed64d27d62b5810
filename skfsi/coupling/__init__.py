"""Two-way coupling of the shell and the Stokes flow: the snapping threshold.

* :mod:`~skfsi.coupling.transfer` the interface (deformed meridian <-> nodal forces),
* :mod:`~skfsi.coupling.acceleration` constant, Aitken and IQN-ILS relaxation,
* :mod:`~skfsi.coupling.coupled` the coupled problem under rim-displacement control and
  its threshold.
"""

from .acceleration import IQNILS, SCHEMES, Aitken, Constant, make_acceleration
from .coupled import (
    CoupledCap,
    CoupledState,
    CoupledThreshold,
    CouplingError,
    CouplingOptions,
    coupled_threshold,
)
from .transfer import material_coordinates, meridian, traction_from_forces

__all__ = [
    "Aitken",
    "Constant",
    "CoupledCap",
    "CoupledState",
    "CoupledThreshold",
    "CouplingError",
    "CouplingOptions",
    "IQNILS",
    "SCHEMES",
    "coupled_threshold",
    "make_acceleration",
    "material_coordinates",
    "meridian",
    "traction_from_forces",
]

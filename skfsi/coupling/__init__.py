"""Two-way coupling of the shell and the Stokes flow: the snapping threshold.

* :mod:`~skfsi.coupling.transfer` the interface (deformed meridian <-> nodal forces),
* :mod:`~skfsi.coupling.acceleration` constant, Aitken and IQN-ILS relaxation,
* :mod:`~skfsi.coupling.coupled` the coupled problem under rim-displacement control and
  its threshold,
* :mod:`~skfsi.coupling.levels` the model hierarchy, :func:`predict_threshold`,
* :mod:`~skfsi.coupling.valve` the valve as one system: the cap sealed on the inner
  tube's lip, the pressure-flow loop (:func:`predict_loop`).
"""

from .acceleration import IQNILS, SCHEMES, Aitken, Constant, make_acceleration
from .coupled import (
    CoupledCap,
    CoupledExtremum,
    CoupledState,
    CouplingError,
    CouplingOptions,
    LipContact,
    RampResult,
    coupled_minimum,
    coupled_threshold,
    ramp_threshold,
)
from .levels import LEVEL_NAMES, LEVELS, Threshold, cheapest_level, predict_threshold
from .transfer import material_coordinates, meridian, traction_from_forces

#: Loaded on first use (PEP 562): the valve's module pulls in scipy.integrate and the
#: shell's contact, which ``skfsi snap`` of an open tube never uses ("import skfsi.coupling"
#: in a new process 4.32 -> 3.78 s, medians of 5 at load ~6.5 on 2 cores).
_VALVE = ("LoopResult", "SealedCap", "predict_loop")


def __getattr__(name: str):
    if name in _VALVE:
        from . import valve

        return getattr(valve, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Aitken",
    "Constant",
    "CoupledCap",
    "CoupledState",
    "CoupledExtremum",
    "CouplingError",
    "CouplingOptions",
    "IQNILS",
    "LEVELS",
    "LEVEL_NAMES",
    "LipContact",
    "LoopResult",
    "RampResult",
    "SealedCap",
    "Threshold",
    "predict_loop",
    "predict_threshold",
    "ramp_threshold",
    "SCHEMES",
    "cheapest_level",
    "coupled_minimum",
    "coupled_threshold",
    "make_acceleration",
    "material_coordinates",
    "meridian",
    "traction_from_forces",
]

"""Loads on the cap, given with each evaluation rather than built into the model.

All loads are follower loads per unit ``lam``: they act on the *deformed* shell, and the
tangent of :meth:`~skfsi.shell.model.CapModel.evaluate` carries their consistent
(non-symmetric) load stiffness.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Load", "Pressure", "Traction", "VolumePressure", "PRESSURE"]


@dataclass(frozen=True)
class Pressure:
    """A uniform live pressure ``lam dp_b``.

    On the concave side of a free-rim cap (it pushes downstream, the paper's case), on
    the convex side of a clamped one (the classical benchmark).
    """


@dataclass(frozen=True)
class VolumePressure:
    """The SI's enclosed-volume potential of the pressure, as printed.

    At a free rim its first variation adds a spurious rim force (see
    :mod:`skfsi.shell.element`); kept only to measure that error.
    """


@dataclass(frozen=True, eq=False)
class Traction:
    """A traction field ``lam (tn n + tt t)`` per unit *deformed* area, in units of ``dp_b``.

    Attributes
    ----------
    tn, tt : (elements, 4) arrays
        The normal and tangential components at the Gauss points
        (:attr:`~skfsi.shell.model.CapModel.gauss_s`), functions of the material
        coordinate: they follow the shell. ``n`` is the deformed unit normal pointing to
        the centre of the undeformed sphere (upstream), ``t`` the meridian's unit tangent
        towards the rim. A uniform pressure on the concave side is ``tn = -1, tt = 0``.
    """

    tn: np.ndarray
    tt: np.ndarray

    def __post_init__(self) -> None:
        # copies, C-ordered and writable: the element kernel compiles once per array type
        # (a readonly or Fortran-ordered field would be a second cold compile)
        tn, tt = (np.array(a, dtype=float, order="C") for a in (self.tn, self.tt))
        if tn.ndim != 2 or tn.shape != tt.shape:
            raise ValueError(
                f"tn and tt must be arrays of the same shape (elements, 4), got "
                f"{np.shape(self.tn)} and {np.shape(self.tt)}"
            )
        if not (np.all(np.isfinite(tn)) and np.all(np.isfinite(tt))):
            raise ValueError("traction must be finite")
        object.__setattr__(self, "tn", tn)
        object.__setattr__(self, "tt", tt)


Load = Pressure | Traction | VolumePressure

#: The uniform live pressure, the default load.
PRESSURE = Pressure()

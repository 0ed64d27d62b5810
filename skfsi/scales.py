"""Unit factors and the scales of a scene: the one place where SI meets dimensionless.

skfsi solves in dimensionless variables and takes and gives SI. Each solver has its
own natural scales:

* flow (:mod:`skfsi.flow`): lengths in ``Rc``, velocity in ``Umax``, stress in
  ``mu Umax / Rc``;
* shell (:mod:`skfsi.shell`): lengths in ``R``, pressure and traction in Zoelly's
  ``dp_b = 2 E (h/R)^2 / sqrt(3 (1 - nu^2))``, the load multiplier ``lam = dp / dp_b``.

Stokes flow is linear in ``Umax``, so every flow-side stress is ``Umax`` times a
per-unit-speed scale; :class:`Scales` holds those factors for one scene, and every
conversion between mL/min, m/s, the Cauchy number and the shell's ``lam`` goes
through it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["MM", "MPA", "ML_PER_MIN", "Scales", "poiseuille_Q", "poiseuille_umax", "reynolds"]

#: One millimetre, m.
MM = 1e-3
#: One megapascal, Pa.
MPA = 1e6
#: One millilitre per minute, m^3/s.
ML_PER_MIN = 1e-6 / 60.0


def poiseuille_Q(Umax: float, Rc: float) -> float:
    """Flow rate of Poiseuille flow of centreline speed ``Umax`` in a tube of radius
    ``Rc``, ``Q = pi Rc^2 Umax / 2`` (SI): the one place it is written."""
    return 0.5 * math.pi * Rc**2 * Umax


def poiseuille_umax(Q: float, Rc: float) -> float:
    """Centreline speed of Poiseuille flow of flow rate ``Q``, ``2 Q / (pi Rc^2)`` (SI;
    these float operations: a sweep's keys hold the ``Umax`` they give)."""
    return 2.0 * Q / (math.pi * Rc**2)


def reynolds(rho: float, Umax: float, Rc: float, mu: float) -> float:
    """Reynolds number on the tube diameter, ``Re = 2 rho Umax Rc / mu``."""
    return 2.0 * rho * Umax * Rc / mu


@dataclass(frozen=True)
class Scales:
    """The scales of a scene (SI), built by :attr:`skfsi.scene.Scene.scales`.

    Attributes
    ----------
    R, h, Rc : float
        Shell radius, thickness and tube radius, m.
    mu : float
        Viscosity, Pa s.
    dp_b : float
        Zoelly's pressure ``Bbar / (h R^2)``, Pa: the shell's pressure unit.
    """

    R: float
    h: float
    Rc: float
    mu: float
    dp_b: float

    @property
    def stress_per_umax(self) -> float:
        """Flow stress scale per unit centreline speed, ``mu / Rc``, Pa per (m/s)."""
        return self.mu / self.Rc

    @property
    def lam_per_umax(self) -> float:
        """Shell load multiplier per unit speed: ``(mu / Rc) / dp_b``, per (m/s).

        A flow traction ``T`` (in ``mu Umax / Rc``) is ``lam T`` in units of ``dp_b``.
        """
        return self.stress_per_umax / self.dp_b

    @property
    def cauchy_per_umax(self) -> float:
        """Cauchy number per unit speed, ``mu R^2 / Bbar = mu / (h dp_b)``, per (m/s)."""
        return self.mu / (self.h * self.dp_b)

    @property
    def Q_per_umax(self) -> float:
        """Flow rate per unit centreline speed of Poiseuille flow, ``pi Rc^2 / 2``, m^2."""
        return poiseuille_Q(1.0, self.Rc)

    def Q(self, Umax: float) -> float:
        """Flow rate at centreline speed ``Umax``, m^3/s."""
        return self.Q_per_umax * Umax

    def Q_ml_min(self, Umax: float) -> float:
        """Flow rate at centreline speed ``Umax``, mL/min."""
        return self.Q(Umax) / ML_PER_MIN

    def umax_from_lam(self, lam: float) -> float:
        """Centreline speed at which the flow's load multiplier is ``lam``, m/s."""
        return lam / self.lam_per_umax

    def cauchy(self, Umax: float) -> float:
        """Cauchy number ``mu Umax R^2 / Bbar``."""
        return self.cauchy_per_umax * Umax

    @property
    def R_over_Rc(self) -> float:
        """Shell radius in the flow's length unit."""
        return self.R / self.Rc

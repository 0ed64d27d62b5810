"""The valve's coaxial inner tube in the meshes: a zero-thickness wall from its lip to the
outlet, and the unmeshed rest of it that the outlet's resistance stands for.

Lengths in units of the tube radius ``Rc`` (:mod:`skfsi.mesh`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..checks import in_range
from ..geometry import Curve

__all__ = ["InnerWall"]


@dataclass(frozen=True)
class InnerWall:
    """A coaxial zero-thickness inner tube of radius ``Ri`` from its lip at ``x_start`` to the
    outlet at ``x_end`` (in Rc): inner tube and annulus discharge at the same pressure.

    ``beyond`` (Rc, default 0): the tube and the annulus go on that far past ``x_end``
    unmeshed, fully developed there: each passage's outlet then carries the Poiseuille
    pressure drop of that length as a resistance (:meth:`outlet_resistances`, applied
    by :func:`skfsi.flow.solve_stokes`), and the outlet of the whole is at its end.

    An obstacle whose rim lies on the lip closes the tube (the snapped valve,
    :meth:`seals`); any other obstacle must keep clear of it.
    """

    Ri: float
    x_start: float
    x_end: float
    beyond: float = 0.0

    def __post_init__(self) -> None:
        in_range("xi", self.Ri, 0.0, 1.0, why="the inner tube must fit inside the channel")
        if not self.x_end > self.x_start:
            raise ValueError(f"x_end = {self.x_end} must be downstream of x_start = {self.x_start}")
        if not (np.isfinite(self.beyond) and self.beyond >= 0.0):
            raise ValueError(f"beyond = {self.beyond!r} Rc must be finite and >= 0")

    @property
    def length(self) -> float:
        """The whole inner tube's length (Rc): the meshed part and ``beyond``."""
        return self.x_end - self.x_start + self.beyond

    def outlet_resistances(self) -> tuple[float, float]:
        """``(R_tube, R_annulus)``: the pressure drop over ``beyond`` of fully developed
        flow in the inner tube ``r < Ri`` and in the annulus ``Ri < r < 1`` per unit
        ``q = int u_x r dr`` of each (the flux over ``2 pi``), in ``mu Umax / Rc``.

        Hagen-Poiseuille, ``dp/dx = 8 mu Q / (pi a^4)``, and the annulus's,
        ``dp/dx = 8 mu Q / (pi [(1 - a^4) - (1 - a^2)^2 / ln(1/a)])``, with ``Q = 2 pi q``
        (the open tube's ``u = 1 - r^2``: ``q = 1/4``, a drop of 4 per Rc).
        """
        a = self.Ri
        annulus = (1.0 - a**4) - (1.0 - a**2) ** 2 / np.log(1.0 / a)
        return 16.0 * self.beyond / a**4, 16.0 * self.beyond / annulus

    @property
    def lip(self) -> np.ndarray:
        """``(x, r)`` of the lip."""
        return np.array([self.x_start, self.Ri])

    def seals(self, curve: Curve | None) -> bool:
        """Does ``curve`` end on the lip (to 1e-9 Rc), closing the tube?"""
        return curve is not None and bool(np.hypot(*(curve.rim - self.lip)) < 1e-9)

    def junction(self, curve: Curve | None) -> int | None:
        """The vertex of ``curve`` on the lip (to 1e-9 Rc) short of its rim, or None.

        The snapped valve resting on the lip with its face: the cap closes the tube at
        that vertex, and the part beyond it (a flap) reaches into the annulus.
        """
        if curve is None:
            return None
        d = np.hypot(*(curve.points[:-1] - self.lip).T)
        k = int(np.argmin(d))
        return k if d[k] < 1e-9 and k > 0 else None

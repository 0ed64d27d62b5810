"""What the valve's flow shows: its pressures, the inner tube's share, the lifted window.

:func:`valve_pressures` (the whole valve's drop and the annulus's sensor), :func:`tube_share`
(the flow through the window between cap and lip into the inner tube: the lifted cap's
leak) and :class:`LiftedCap`, the open valve whose flow sees the shell's face in that
window. Part of the valve's loop (:mod:`skfsi.coupling.valve`).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import trapezoid  # numpy < 2 has no np.trapezoid

from ..flow import FlowDomain
from ..flow.solver import outlet_fluxes
from ..flow.taylor_hood import element_class
from ..mesh import InnerWall
from ..shell.contact import (
    Lip,
    closest_point,
)
from ..shell.loads import Traction
from ..shell.model import CapModel
from .coupled import (
    CoupledCap,
    CouplingOptions,
)

#: The sensor plane: this far downstream of the lip (Rc), in the annulus, clear of the
#: flap of a sealed cap (at most half the tube's length).
SENSOR_OFFSET = 0.25

def _boundary_mean(sol, name: str) -> float:
    """The pressure's mean over the boundary ``name``, weighted by ``r ds``."""
    mesh = sol.tube.mesh
    facets = mesh.boundaries[name]
    if sol.degree == 2:
        # P1 pressure, its dofs the nodes': int p r ds over a facet in closed form,
        # l (p_a (2 r_a + r_b) + p_b (r_a + 2 r_b)) / 6 (a FacetBasis took ~10 ms a call)
        a, b = mesh.facets[:, facets]
        ra, rb = mesh.p[1, a], mesh.p[1, b]
        pa, pb = sol.p[a], sol.p[b]
        length = np.hypot(*(mesh.p[:, b] - mesh.p[:, a]))
        num = np.sum(length * (pa * (2.0 * ra + rb) + pb * (ra + 2.0 * rb)))
        return float(num / np.sum(3.0 * length * (ra + rb)))
    from skfem import FacetBasis

    fb = FacetBasis(mesh, element_class(sol.degree - 1)(), facets=facets)
    ph = fb.interpolate(sol.p)
    r = np.asarray(fb.global_coordinates())[1]
    return float(np.sum(ph * r * fb.dx) / np.sum(r * fb.dx))


def _resistance_mean(sol) -> float:
    """The outlet resistances' pressure (:func:`~skfsi.flow.solver.outlet_fluxes`: each
    passage's ``R q``) averaged over the meshed outlet as :func:`_boundary_mean`: what a
    cut valve's outlet stands above the whole tube's end (0 uncut)."""
    parts = outlet_fluxes(sol.tube, sol.degree)
    if not parts:
        return 0.0
    mesh = sol.tube.mesh
    facets = mesh.boundaries["outlet"]
    r = mesh.p[1, mesh.facets[:, facets]]
    weight = 0.5 * np.abs(r[1] ** 2 - r[0] ** 2)  # int r dr over each facet
    r_mid = r.mean(axis=0)
    inner = sol.tube.inner
    total = 0.0
    for (R, b), part in zip(parts, _parts(r_mid, inner.Ri), strict=True):
        total += R * float(b @ sol.u) * weight[part].sum()
    return total / weight.sum()


def _parts(r_mid: np.ndarray, Ri: float) -> list[np.ndarray]:
    """The outlet facets of each meshed passage (the inner tube's, the annulus's), as
    :func:`~skfsi.flow.solver.outlet_fluxes` orders them."""
    return [m for m in (r_mid < Ri, r_mid > Ri) if m.any()]


def valve_pressures(sol, inner: InnerWall) -> tuple[float, float]:
    """``(dp_total, dp_inner)`` of a flow solution of the valve, / (mu Umax / Rc).

    ``dp_total``: the mean inlet pressure less the mean outlet pressure (area-weighted; a
    cut valve's, :attr:`~skfsi.mesh.InnerWall.beyond`, at the whole tube's end: its
    meshed outlet's less the resistances' pressure there);
    ``dp_inner``: the mean pressure over the annulus ``Ri < r < 1`` at
    ``x = x_lip + SENSOR_OFFSET`` (at most half the tube's length) less the outlet's.
    """
    from skfem import CellBasis

    outlet = _boundary_mean(sol, "outlet") - _resistance_mean(sol)
    x_s = inner.x_start + min(SENSOR_OFFSET, 0.5 * (inner.x_end - inner.x_start))
    r = inner.Ri + (1.0 - inner.Ri) * (0.5 + 0.5 * np.cos(np.linspace(math.pi, 0.0, 41)))
    r = np.clip(r, inner.Ri + 1e-9, 1.0 - 1e-9)
    # the pressure's own basis for the probes (a kept solution's velocity basis, with its
    # hoop quadrature, would be rebuilt first: ~40 ms a state)
    basis = CellBasis(sol.tube.mesh, element_class(sol.degree - 1)(), intorder=1)
    p = basis.probes(np.vstack([np.full_like(r, x_s), r])) @ sol.p
    sensor = float(trapezoid(p * r, r) / trapezoid(r, r))
    return _boundary_mean(sol, "inlet") - outlet, sensor - outlet


def tube_share(sol, inner: InnerWall) -> float:
    """The share of the flow through the inner tube: its outlet's flux (``r < Ri``) over
    the whole outlet's, of a flow solution of the valve (0 sealed: the tube not meshed).
    Mass is conserved to the solver's round-off (``tests/test_valve.py``), so it is the
    flow through the window between the cap and the lip: the leak of a lifted cap."""
    from skfem import ElementVector, FacetBasis

    mesh = sol.tube.mesh
    element = ElementVector(element_class(sol.degree)())
    fb = FacetBasis(mesh, element, facets=mesh.boundaries["outlet"])
    ux = np.asarray(fb.interpolate(sol.u))[0]
    r = np.asarray(fb.global_coordinates())[1]
    flux = ux * r * fb.dx
    total = float(np.sum(flux))
    return float(np.sum(flux[r < inner.Ri])) / total if total else 0.0


class LiftedCap(CoupledCap):
    """The open valve near its lip: the flow sees the shell's face in the window.

    The window between the cap and the lip is as narrow as the seat's parts leave it:
    the face (the mid-surface offset by ``offset`` towards the lip) to the lip's edge
    (radius ``lip.radius``). The flow's obstacle is the mid-surface with its point
    nearest to the lip (:func:`~skfsi.shell.contact.closest_point`) moved towards the
    flow's (zero-thickness) lip until their distance is that window, the shift fading
    towards the pole as the sealed cap's (:func:`~skfsi.coupling.meridian`'s ``seal``):
    as the window closes the flow's obstacle tends to the sealed one, vertex on the lip.
    The domain meshes windows down to :data:`~skfsi.mesh.delaunay.WINDOW_GAP_MIN`
    (:meth:`~skfsi.flow.FlowDomain.with_window`). With ``offset = 0`` on a sharp lip it
    is :class:`CoupledCap` on that domain.
    """

    def __init__(
        self,
        model: CapModel,
        R_over_Rc: float,
        options: CouplingOptions,
        domain: FlowDomain,
        offset: float,
        lip: Lip,
    ) -> None:
        super().__init__(model, R_over_Rc, options, domain.with_window())
        self.offset = float(offset)
        self.lip = lip
        self._s: float | None = None

    def window(self, q: np.ndarray) -> tuple[float, np.ndarray, float]:
        """``(s, vertex, gap)``: the material point of ``q`` nearest to the lip, where the
        flow's obstacle puts it (Rc), and the window's width (Rc) between face and lip."""
        cp = closest_point(self.model, q, self.lip, self._s)
        self._s = cp.s
        X = self.model.position(q, np.array([cp.s]))[:, 0]
        d = X - self.lip.point
        dist = float(np.hypot(*d))
        gap = dist - self.offset - self.lip.radius
        # the flow's lip is the edge's upstream-most point: the vertex that far from it
        vertex = self.lip.front + gap * d / dist
        return cp.s, vertex * self.length_scale, gap * self.length_scale

    def unit_traction(
        self,
        q: np.ndarray,
        lam: float = math.nan,
        same: bool = False,
        seal: tuple[float, np.ndarray] | None = None,
    ) -> Traction:
        if seal is None and (self.offset > 0.0 or self.lip.radius > 0.0):
            s, vertex, _ = self.window(q)
            seal = (s, vertex)
        return super().unit_traction(q, lam, same, seal)



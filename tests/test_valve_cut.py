"""The valve's inner tube cut short: the outlet's Poiseuille resistances (InnerWall.beyond,
skfsi.flow.solver.outlet_resistance) stand for the unmeshed rest of the tube and the
annulus. validation/valve_bench.py's valve_cut.csv holds the coupled thresholds."""

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest
from skfem import CellBasis

from skfsi import InnerTube, fig1c_scene
from skfsi.coupling.transfer import meridian
from skfsi.coupling.valve import tube_share, valve_pressures
from skfsi.flow import FlowDomain, solve_stokes
from skfsi.flow.taylor_hood import element_class
from skfsi.mesh import GradedSpec, InnerWall
from skfsi.shell import CapModel

COARSE = GradedSpec(size=2.0)


def _pressure(sol, x: float, r: np.ndarray) -> np.ndarray:
    basis = CellBasis(sol.tube.mesh, element_class(sol.degree - 1)(), intorder=1)
    return basis.probes(np.vstack([np.full_like(r, x), r])) @ sol.p


def test_the_outlet_resistances_are_the_fully_developed_pressure_gradients():
    # no obstacle: far from the lip the flow in each passage is fully developed, and the
    # pressure falls along it at the rate per unit flux that the resistances give
    xi = 0.6
    inner = FlowDomain.valve(xi, 0.5, 10.0, COARSE).inner
    sol = solve_stokes(FlowDomain(inner, COARSE).mesh(None))
    share = tube_share(sol, inner)
    q = 0.25  # int (1 - r^2) r dr: the inlet's flux / 2 pi
    per_length = InnerWall(xi, 0.0, 1.0, beyond=1.0).outlet_resistances()
    for r, flux, R in ((0.3, share * q, per_length[0]), (0.8, (1 - share) * q, per_length[1])):
        p = _pressure(sol, 6.0, np.array([r]))[0] - _pressure(sol, 9.0, np.array([r]))[0]
        # Hagen-Poiseuille's profile is P2 (exact); the annulus's log r is not: the
        # coarse mesh's annulus is 1.3e-3 stiffer than the exact resistance
        assert p / 3.0 == pytest.approx(R * flux, rel=1e-9 if r < xi else 3e-3)
    # the open tube's u = 1 - r^2 falls by 4 per Rc: the inner tube's formula as xi -> 1
    assert InnerWall(0.999999, 0.0, 1.0, 1.0).outlet_resistances()[0] * q == pytest.approx(
        4.0, rel=1e-5
    )


def _rest_flow(L: float, cut: float | None):
    sc = fig1c_scene()
    sc = replace(sc, inner_tube=InnerTube.from_xi(0.6, sc.channel, L * sc.channel.Rc))
    domain = FlowDomain.valve(0.6, sc.lip_x / sc.channel.Rc, L, COARSE, 2, cut)
    model = CapModel.from_shell(sc.shell)
    curve = meridian(model, np.zeros(model.ndof), sc.scales.R_over_Rc)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = solve_stokes(domain.mesh(curve))
    return (*valve_pressures(sol, domain.inner), tube_share(sol, domain.inner), sol.drag)


def test_the_cut_valve_has_the_long_tubes_pressures_and_flow():
    long = _rest_flow(10.0, None)
    cut = _rest_flow(10.0, 2.0)
    # the two meshes differ near the cap too, and the long tube's annulus carries its
    # P2 error (above): measured 1.4e-4 on these coarse meshes, 1e-5 at size 1
    # (validation/valve_bench.py's valve_cut.csv)
    for a, b in zip(cut, long, strict=True):
        assert a == pytest.approx(b, rel=5e-4)
    # without the resistances (a 2 Rc tube) the drops are not the long tube's at all
    short = _rest_flow(2.5, None)
    assert abs(short[0] / long[0] - 1.0) > 0.2


def test_a_cut_past_the_tube_meshes_all_of_it_and_a_short_cut_is_refused():
    assert FlowDomain.valve(0.6, 0.5, 5.0, COARSE, cut=8.0).inner.beyond == 0.0
    assert FlowDomain.valve(0.6, 0.5, 5.0, COARSE, cut=2.0).inner.length == pytest.approx(5.0)
    with pytest.raises(ValueError, match="cut = 0.5 Rc"):
        FlowDomain.valve(0.6, 0.5, 5.0, COARSE, cut=0.5)
    with pytest.raises(ValueError, match="beyond"):
        InnerWall(0.6, 0.0, 1.0, beyond=-1.0)
    assert math.isfinite(InnerWall(0.6, 0.0, 1.0).outlet_resistances()[1])


def test_the_p2_outlet_flux_is_the_facet_basis_one():
    from skfsi.flow.solver import _flux_basis, _flux_p2

    sc = fig1c_scene()
    model = CapModel.from_shell(sc.shell)
    domain = FlowDomain.valve(0.6, 0.5, 5.0, COARSE, 2, cut=2.0)
    mesh = domain.mesh(meridian(model, np.zeros(model.ndof), sc.scales.R_over_Rc)[0]).mesh
    facets = mesh.boundaries["outlet"]
    for part in (facets[::2], facets):
        exact = _flux_basis(mesh, part, 2)
        assert np.abs(_flux_p2(mesh, part) - exact).max() < 1e-15
    assert _flux_p2(mesh, facets).sum() == pytest.approx(0.5, rel=1e-14)  # int_0^1 r dr


def test_the_drags_adjoint_on_a_cut_valve_holds_the_outlet_resistance():
    """The adjoint (the obstacle at unit speed) solves the primal's operator, the outlet's
    resistances included, and gives the drag D = -2 pi z^T K_R x with that operator."""
    from skfsi.flow.solver import outlet_fluxes
    from skfsi.flow.taylor_hood import TaylorHood

    sc = fig1c_scene()
    sc = replace(sc, inner_tube=InnerTube.from_xi(0.6, sc.channel, 10.0 * sc.channel.Rc))
    domain = FlowDomain.valve(0.6, sc.lip_x / sc.channel.Rc, 10.0, COARSE, 2, 2.0)
    model = CapModel.from_shell(sc.shell)
    curve = meridian(model, np.zeros(model.ndof), sc.scales.R_over_Rc)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = solve_stokes(domain.mesh(curve))
    z = sol.adjoint()
    K = TaylorHood(sol.tube.mesh, 2).matrix().toarray()
    parts = outlet_fluxes(sol.tube, 2)
    assert len(parts) == 2  # the inner tube and the annulus, both cut
    for R, b in parts:
        bb = np.concatenate([b, np.zeros(K.shape[0] - b.size)])
        K += R * np.outer(bb, bb)
    free = sol.system.free
    r = K @ z
    assert np.abs(r[free]).max() < 1e-9 * np.abs(r).max()
    x = np.concatenate([sol.u, sol.p])
    assert -2 * math.pi * z @ (K @ x) == pytest.approx(sol.drag, rel=1e-9)


def test_what_the_cut_valve_does_not_carry_is_refused():
    """The drag's error estimate and Navier-Stokes leave the outlet's resistances out:
    on a cut valve domain they are refused by name, not computed wrong."""
    from skfsi.flow.estimate import drag_error

    domain = FlowDomain.valve(0.6, 0.5, 5.0, COARSE, 2, cut=2.0)
    tube = domain.mesh(None)
    with pytest.raises(ValueError, match="reynolds = 1 on a cut valve domain"):
        solve_stokes(tube, reynolds=1.0)
    with pytest.raises(ValueError, match="drag_error on a cut valve domain"):
        drag_error(solve_stokes(tube))

"""The flow's response to a shape perturbation of wave number m (skfsi.flow.shape_derivative):
m = 0 against moved meshes, independence of the extension, the tilted disk against Part A."""

import dataclasses
import math

import numpy as np
import pytest
from skfem import MeshTri

from skfsi.flow import FlowDomain, solve_stokes
from skfsi.flow.shape_derivative import Extension, ShapeDerivative, _coupling
from skfsi.flow.wall_traction import _frame, _Trace, traction_response
from skfsi.geometry import disk, obstacle_curve
from skfsi.mesh import GradedSpec
from skfsi.mesh.quality import with_names

#: Published first-order wall coefficients on a tube's axis: moving along it (Haberman &
#: Sayre 1958; Bohlin), across it (Happel & Brenner 1965, Table 7-4.1).
K_AXIAL, K_TRANSVERSE = 2.10444, 1.804


def _base(curve, size=1.0):
    tube = FlowDomain(None, GradedSpec(size=size)).mesh(curve)
    return tube, solve_stokes(tube)


def _moved(tube, V, h):
    p = np.ascontiguousarray(tube.mesh.p + h * V[:2])
    mesh = with_names(MeshTri(p, tube.mesh.t, validate=False), tube.mesh.boundaries, tube.mesh)
    return dataclasses.replace(tube, mesh=mesh)


@pytest.mark.parametrize("m", [0, 1, 2])
def test_fast_coupling_equals_the_readable_form(m):
    _, base = _base(obstacle_curve(0.6, math.radians(40)), size=3.0)
    fast, ref = _coupling(base, m), _coupling(base, m, readable=True)
    assert abs(fast - ref).max() <= 1e-12 * abs(ref).max()


def test_m0_equals_the_central_difference_of_moved_meshes():
    """With an affine V the mapped problem is the mesh moved by eps V: the linearisation is
    the derivative of today's solver, O(eps^2) from the central difference."""
    tube, base = _base(obstacle_curve(0.6, math.radians(40)))
    sd = ShapeDerivative(base, 0)
    held = sd.obstacle_vertices
    L = tube.curve.length
    s_held = tube.curve.locate(tube.mesh.p[:, held].T)
    s = np.linspace(0.0, L, 9)
    d = np.array([0.3 * (s / L) ** 2, 0.2 * s / L, 0 * s])  # the rim moves out and down
    vals = np.array([np.interp(s_held, s, d[c]) for c in range(3)])
    V = Extension(tube, 0, held)(vals)
    lin = sd.solve(V)
    h = 1e-5
    plus, minus = solve_stokes(_moved(tube, V, h)), solve_stokes(_moved(tube, V, -h))
    fd = (plus.force - minus.force) / (2 * h)
    # nodal forces: 3.2e-8 of the largest, the difference's round-off (4.4e-9 at h = 1e-4;
    # the harmonic extension, distorting the rim's rings: 3.0e-5, and 3.0e-3 at 1e-4)
    assert np.abs(fd - lin.nodal_force[:2]).max() < 1e-6 * np.abs(lin.nodal_force).max()
    assert lin.nodal_force[2].max() == 0.0  # no swirl from an axisymmetric shape change
    drag_fd = (plus.drag - minus.drag) / (2 * h)
    assert lin.force("translation_z") == pytest.approx(drag_fd, rel=1e-8)  # 1.6e-11 measured
    # the traction map: the same linear functional of d, per unit reference area
    resp = traction_response(base, 0, s)
    trace = _Trace(tube, sd.system)
    t = trace.sample(trace.density(np.vstack([fd, 0 * fd[:1]])), s)
    tau, n = _frame(tube.curve, s)
    t_fd = np.array([t[0] * n[0] + t[1] * n[1], t[0] * tau[0] + t[1] * tau[1]])
    t_lin = np.einsum("aibj,bj->ai", resp.matrix, d)[:2]
    assert np.abs(t_lin - t_fd).max() < 1e-3 * np.abs(t_lin).max()
    # no circumferential traction from a meridional displacement, nor the converse
    assert np.abs(resp.matrix[2, :, :2]).max() == 0.0 and np.abs(resp.matrix[:2, :, 2]).max() == 0.0
    # a rigid rotation about the axis (d_phi = r) turns the base traction with the wall:
    # dT_phi = T0_r (measured within 2.1e-3, the cap's r(s) interpolated linearly)
    T0_r = resp.t0[0] * n[1] + resp.t0[1] * tau[1]
    turned = resp.matrix[2, :, 2] @ tube.curve.at(s)[:, 1]
    assert np.all(np.abs(turned - T0_r)[1:] <= 5e-3 * np.abs(T0_r)[1:])


@pytest.mark.parametrize("m", [0, 1, 2])
def test_the_traction_does_not_depend_on_the_extension(m):
    tube, base = _base(obstacle_curve(0.6, math.radians(40)))
    L = tube.curve.length
    s = np.linspace(0.0, L, 11)
    x = s / L
    d = np.array([x**2, 0.5 * x, -0.5 * x]) if m else np.array([1 - x**2, 0.5 * x, 0 * x])
    kinds = ("stiffened", "stiffer") + (("harmonic",) if m == 1 else ())
    t = {k: np.einsum("aibj,bj->ai", traction_response(base, m, s, k).matrix, d) for k in kinds}
    scale = np.abs(t["stiffened"][:, :-1]).max()
    inner = x <= 0.7 + 1e-9
    diff = np.abs(t["stiffened"] - t["stiffer"]) / scale
    # two extensions rigid on the rim's rings: 1.7e-4 (s <= 0.7 L), 1.4e-3 at 0.9 L (size 1;
    # 4e-5 and 2.3e-4 at size 0.7); the rim itself is the singular point
    assert diff[:, inner].max() < 5e-4
    assert diff[:, :-1].max() < 3e-3
    if m == 1:
        # the harmonic extension, whose gradient is singular at the slit's tip: right away
        # from the rim (1.4e-3), 0.9 % off at s = 0.9 L on every mesh
        off = np.abs(t["harmonic"] - t["stiffened"]) / scale
        assert off[:, inner].max() < 3e-3


def test_a_translation_of_everything_changes_nothing():
    # the m = 1 mapping by a uniform translation e_x: G_V = 0 with the right sign pairing
    tube, base = _base(disk(0.5), size=2.0)
    sd = ShapeDerivative(base, 1)
    V = np.zeros((3, tube.mesh.p.shape[1]))
    V[1], V[2] = 1.0, -1.0
    resp = sd.solve(V)
    assert np.abs(resp.nodal_force).max() < 1e-9 * np.abs(base.force).max()


def test_tilted_disk_lateral_force_from_the_part_a_resistances():
    """A disk tilted by eps about a diameter in Poiseuille flow: lateral force eps (16 -
    32/3) mu a Umax unbounded (broadside minus edgewise resistance), in the tube
    ``1 / ((1 - k_perp c_perp)(1 - k_par c_par))`` times that to O(a^2), the mobilities'
    first reflections (c = R / (6 pi mu Rc)); fitted over a = 0.1-0.25."""
    A = np.array([0.1, 0.15, 0.2, 0.25])
    y = []
    for a in A:
        tube, base = _base(disk(a))
        sd = ShapeDerivative(base, 1)
        held = sd.obstacle_vertices
        z, r = tube.mesh.p[:, held]
        resp = sd.solve(Extension(tube, 1, held)(np.array([-r, z, -z])))  # rotation about y
        y.append(resp.force("translation_x") / ((16 - 32 / 3) * a))
        assert abs(resp.force("rotation_y")) < 1e-3 * abs(resp.force("translation_x"))
    reflections = (1 - 32 / 3 * A / (6 * math.pi) * K_TRANSVERSE) * (
        1 - 16 * A / (6 * math.pi) * K_AXIAL
    )
    X = np.column_stack([np.ones_like(A), A**2, A**3])
    c, *_ = np.linalg.lstsq(X, np.array(y) * reflections, rcond=None)
    # 0.99912 (size 1), 0.99898 (size 0.7): the rest is the fit's truncation
    assert c[0] == pytest.approx(1.0, abs=3e-3)


def test_displaced_disk_torque_from_the_part_a_rotation():
    """A disk displaced across the axis by eps in Poiseuille flow: no lateral force (fore-aft
    symmetry and reversibility); it sits in the shear du_z/dx = -2 eps, which a thin disk
    follows with the full rate (Jeffery's lambda = -1), so the torque on it held is Part A's
    rotational resistance times that rate: (32/3) mu a^3 x 2 eps Umax / Rc, to the wall's
    image of its drag (O(a)) and beyond; fitted over a = 0.05-0.2 with a cubic."""
    A = np.array([0.05, 0.075, 0.1, 0.15, 0.2])
    y = []
    for a in A:
        tube, base = _base(disk(a))
        sd = ShapeDerivative(base, 1)
        held = sd.obstacle_vertices
        ones = np.ones(held.size)
        resp = sd.solve(Extension(tube, 1, held)(np.array([0 * ones, ones, -ones])))
        torque = resp.force("rotation_y")  # about the displaced centre (module docstring)
        assert abs(resp.force("translation_x")) < 1e-4 * abs(torque) / a  # 1e-6..1e-5
        y.append(torque / (64 / 3 * a**3))
    X = np.column_stack([A**k for k in range(4)])
    c, *_ = np.linalg.lstsq(X, np.array(y), rcond=None)
    # 1.00027 (a quadratic fit: 1.0026; the four smallest radii: 1.00026)
    assert c[0] == pytest.approx(1.0, abs=3e-3)


def test_bad_input_is_refused():
    tube, base = _base(disk(0.5), size=2.0)
    with pytest.raises(ValueError, match="increasing"):
        traction_response(base, 1, np.array([0.2, 0.1]))
    with pytest.raises(ValueError, match="must lie in"):
        traction_response(base, 1, np.array([0.0, 0.6]))
    with pytest.raises(ValueError, match="kind"):
        traction_response(base, 1, np.array([0.0, 0.5]), kind="elastic")

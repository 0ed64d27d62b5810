"""Stokes flow of wave number m (skfsi.flow.fourier): the forms, m = 0 against today's solver,
the exact disk results for m = 1, the axis conditions, reciprocity."""

import math

import numpy as np
import pytest

from skfsi.flow import FlowDomain, solve_stokes
from skfsi.flow.fourier import (
    FourierStokes,
    assemble,
    composite_basis,
    stokes_form,
)
from skfsi.flow.taylor_hood import TaylorHood
from skfsi.geometry import cap, disk, obstacle_curve
from skfsi.mesh import GradedSpec

#: Happel & Brenner (1965), Table 7-4.1: the first-order wall coefficient of a particle on a
#: circular tube's axis moving across it, k = 1.804 (shape-independent, Brenner 1962).
K_TRANSVERSE = 1.804
DISK = 32.0 / 3.0  # edgewise force / (mu a U), torque about a diameter / (mu a^3 Omega)
RADII = (0.1, 0.15, 0.2, 0.25)


def _mesh(curve, size=1.0):
    return FlowDomain(None, GradedSpec(size=size)).mesh(curve)


@pytest.mark.parametrize("m", [0, 1, 2, 3])
def test_fast_assembly_equals_the_readable_form(m):
    mesh = _mesh(obstacle_curve(0.6, math.radians(40)), size=2.0).mesh
    th = TaylorHood(mesh, 2)
    K = assemble(th, m)
    basis = composite_basis(mesh)
    ref = stokes_form(m).assemble(basis)
    # scikit-fem's composite numbering: velocity (3 s + c, as ours), then pressure
    perm = np.concatenate(basis.split_indices())
    ref = ref[perm][:, perm]
    # the same integrals (the polynomial parts exactly here, by quadrature there): equal to
    # round-off of the largest entries (the 1/r terms next to the axis)
    assert abs(K - ref).max() <= 1e-11 * abs(ref).max()


def test_m0_is_the_axisymmetric_solver_and_the_swirl_decouples():
    tube = _mesh(disk(0.6))
    fs = FourierStokes(tube, 0)
    sol = fs.solve(inlet="poiseuille")
    # the same matrices as solve_stokes: the drag to round-off
    assert sol.force("translation_z") == pytest.approx(solve_stokes(tube).drag, rel=1e-11)
    closed = FourierStokes(tube, 0, outlet="closed")
    moving = closed.solve(obstacle="translation_z")
    ref = solve_stokes(tube, translating=True).drag
    assert moving.force("translation_z") == pytest.approx(ref, rel=1e-10)
    # no swirl from an axial flow, no axial flow from a swirl: the blocks do not couple
    assert np.abs(sol.u[2]).max() == 0.0
    spin = closed.solve(obstacle="rotation_z")
    assert np.abs(spin.u[:2]).max() == 0.0 and np.abs(spin.p).max() == 0.0
    K = fs.K.tocsr()
    phi = np.zeros(fs.N, dtype=bool)
    phi[2 : fs.n_u : 3] = True
    assert abs(K[phi][:, ~phi]).max() == 0.0


def _resistances(size=1.0):
    rows = []
    for a in RADII:
        tube = _mesh(disk(a), size)
        one = FourierStokes(tube, 1, outlet="closed")
        F = -one.solve(obstacle="translation_x").force("translation_x")
        T = -one.solve(obstacle="rotation_y").force("rotation_y")
        spin = FourierStokes(tube, 0, outlet="closed").solve(obstacle="rotation_z")
        rows.append((a, F, T, -spin.force("rotation_z")))
    return np.array(rows)


def wall_fit(a, F):
    """``a / F = 1 / f - k a / (6 pi) + beta a^3`` (tube radius 1): the unbounded resistance
    ``f a`` and Brenner's first-order wall coefficient k, least squares."""
    X = np.column_stack([np.ones_like(a), -a / (6 * math.pi), a**3])
    c, *_ = np.linalg.lstsq(X, a / F, rcond=None)
    return 1.0 / c[0], c[1]


def test_m1_disk_edgewise_and_rotating_about_a_diameter():
    res = _resistances()
    a = res[:, 0]
    f, k = wall_fit(a, res[:, 1])
    # F = 32/3 mu a U unbounded: extrapolated from a / Rc = 0.1-0.25, to the mesh's error
    # (size 1: +1.4e-4; size 0.5: +5e-5, validation/flow_fourier.py)
    assert f / DISK == pytest.approx(1.0, abs=5e-4)
    # the wall's first-order coefficient: Happel & Brenner's 1.804 (size 1: 1.8027)
    assert k == pytest.approx(K_TRANSVERSE, abs=4e-3)
    # torques about a diameter (m = 1) and about the axis (m = 0 swirl): both 32/3 mu a^3
    # Omega unbounded, the wall's correction ~ (a / Rc)^3
    for col in (2, 3):
        t = res[:, col] / (DISK * a**3)
        X = np.column_stack([np.ones_like(a), a**3, a**5])
        c, *_ = np.linalg.lstsq(X, t, rcond=None)
        assert c[0] == pytest.approx(1.0, abs=1e-3)  # size 1: +2.0e-4 and +1.1e-4
        assert np.all(t > 1.0)  # the wall adds resistance


def test_the_wall_coefficient_does_not_depend_on_the_shape():
    # Brenner (1962): k is the same for any particle; a 60 deg cap against the disk's
    Fs = []
    for a in RADII:
        tube = _mesh(cap(a / math.sin(math.radians(60)), math.radians(60)))
        sol = FourierStokes(tube, 1, outlet="closed").solve(obstacle="translation_x")
        Fs.append(-sol.force("translation_x"))
    f, k = wall_fit(np.array(RADII), np.array(Fs))
    assert k == pytest.approx(K_TRANSVERSE, abs=6e-3)
    assert f / DISK > 1.1  # another body: its own resistance (the deeper cap's 1.18)


def test_wrong_axis_conditions_converge_to_wrong_answers():
    """The m = 0 or m >= 2 axis conditions on an m = 1 flow: each drifts by 0.2-0.7 % per
    refinement (size 1, 0.7, 0.5: a mesh study raises no alarm) while 16 % and 11 % off
    the edgewise disk's force (the right conditions: 3.9e-5 between sizes 1 and 0.7)."""
    out = {}
    for size in (1.0, 0.7):
        tube = _mesh(disk(0.2), size)
        for axis_m in (0, 1, 2):
            sol = FourierStokes(tube, 1, outlet="closed", axis_m=axis_m).solve(
                obstacle="translation_x"
            )
            out[size, axis_m] = -sol.force("translation_x")
    right = out[0.7, 1]
    for axis_m in (0, 2):
        change = abs(out[1.0, axis_m] / out[0.7, axis_m] - 1)
        assert change < 1e-2  # 2.4e-3 (m = 0's) and 1.6e-3 (m = 2's) measured
        assert out[0.7, axis_m] / right - 1 > 0.1  # to a wrong answer
    assert out[1.0, 1] / right == pytest.approx(1.0, abs=1e-4)


def test_reciprocity_and_traction():
    # a cap's translation and rotation couple; the resistance matrix is symmetric (Lorentz)
    tube = _mesh(cap(0.3 / math.sin(math.radians(50)), math.radians(50)))
    one = FourierStokes(tube, 1, outlet="closed")
    tr, rot = one.solve(obstacle="translation_x"), one.solve(obstacle="rotation_y")
    coupling = tr.force("rotation_y")
    assert abs(coupling) > 1e-2 * abs(tr.force("translation_x")) * 0.3
    assert rot.force("translation_x") == pytest.approx(coupling, rel=1e-9)
    # the traction from the symmetric stress integrates to the consistent reaction, to the
    # traction integral's error at the rim (~1e-2)
    for sol, motion in ((tr, "translation_x"), (rot, "rotation_y")):
        assert sol.force_by_traction(motion) == pytest.approx(sol.force(motion), rel=1.5e-2)
    s, t = tr.traction("obstacle_up")
    assert t.shape == (3, s.size) and np.all(np.diff(s) >= 0)


def test_bad_input_is_refused():
    tube = _mesh(disk(0.3), size=2.0)
    with pytest.raises(ValueError, match="m = -1"):
        FourierStokes(tube, -1)
    with pytest.raises(ValueError, match="outlet"):
        FourierStokes(tube, 1, outlet="open")
    one = FourierStokes(tube, 1)
    with pytest.raises(ValueError, match="translation_z"):
        one.solve(obstacle="translation_z")
    with pytest.raises(ValueError, match="Poiseuille"):
        one.solve(inlet="poiseuille")

"""Moving the obstacle of a :class:`~skfsi.mesh.GradedMesh` with a fixed topology.

The obstacle's nodes go to the new curve at the arclength fractions they had on the
old one; every other node follows a harmonic extension of that displacement, solved
on the mesh itself (P1, scikit-fem) with the coefficient ``1 / area``: small elements
(near the rim) are stiff and move almost rigidly, so their shape, and the grading
towards the singular rim, survive; large elements far away absorb the deformation.
Each component has its own boundary conditions, so that the nodes slide along the
straight sides instead of sticking to them:

* ``x``: fixed at the inlet and the outlet, free (natural) on the axis and the wall;
* ``r``: fixed on the axis and the wall, free at the inlet and the outlet;
* both: prescribed on the obstacle's faces, fixed on the inner tube.

After the move the quality is checked: an inverted triangle, or angles beyond
:data:`MOVE_MIN_ANGLE_DEG` / :data:`MOVE_MAX_ANGLE_DEG`, and a fresh mesh is built
around the new curve instead (``remeshed = True``, new topology).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla
from skfem import Basis, BilinearForm, ElementTriP1, MeshTri
from skfem.helpers import dot, grad

from ..geometry import Curve
from .quality import angles, orientation

__all__ = ["move_obstacle", "MOVE_MIN_ANGLE_DEG", "MOVE_MAX_ANGLE_DEG"]

#: A moved mesh with a smaller angle (deg) is replaced by a fresh one.
MOVE_MIN_ANGLE_DEG = 15.0
#: A moved mesh with a larger angle (deg) is replaced by a fresh one.
MOVE_MAX_ANGLE_DEG = 140.0


@BilinearForm
def _stiffened_laplace(u, v, w):
    return w["k"] * dot(grad(u), grad(v))


def harmonic_extension(
    mesh: MeshTri, fixed: list[np.ndarray], values: list[np.ndarray]
) -> np.ndarray:
    """Per component k, the 1/area-weighted harmonic field with ``values[k]`` on ``fixed[k]``.

    Returns the displacement (2, n_vertices).
    """
    basis = Basis(mesh, ElementTriP1(), intorder=1)
    area = 0.5 * np.abs(orientation(mesh.p, mesh.t))
    A = _stiffened_laplace.assemble(basis, k=(1.0 / area)[:, None]).tocsr()
    out = np.zeros((2, mesh.p.shape[1]))
    for k in range(2):
        D, g = fixed[k], values[k]
        free = np.setdiff1d(np.arange(A.shape[0]), D)
        u = np.zeros(A.shape[0])
        u[D] = g
        rhs = -A[free][:, D] @ g
        u[free] = spla.spsolve(A[free][:, free].tocsc(), rhs)
        out[k] = u
    return out


def _move_rings(new: np.ndarray, old: np.ndarray, rings) -> np.ndarray:
    """Move a rosette's ring nodes in ``new`` (2, n) with its tip and arms (already there).

    Each ring is scaled as its arms' crossings moved along the arms, and its nodes
    between two arms keep their places in angle between them (one arm: the ring turns
    with it): a similarity near the tip, where the arm is straight. Returns the nodes
    moved.
    """
    tip_old, tip_new = old[:, rings.tip], new[:, rings.tip]
    moved = []
    for k, ring in enumerate(rings.rings):
        cross = np.array([arm[k] for arm in rings.arms])
        c_old = old[:, cross] - tip_old[:, None]
        c_new = new[:, cross] - tip_new[:, None]
        a_old, a_new = np.arctan2(c_old[1], c_old[0]), np.arctan2(c_new[1], c_new[0])
        # the ring's radius scales as its arms' crossings moved along them
        scale = float(np.mean(np.hypot(*c_new) / np.hypot(*c_old)))
        d = old[:, ring] - tip_old[:, None]
        rho, phi = np.hypot(*d), np.arctan2(d[1], d[0])
        order = np.argsort(a_old)
        a_old, a_new = a_old[order], a_new[order]
        # each node's sector: from the last arm at or before it, counter-clockwise
        rel = (phi[:, None] - a_old[None, :]) % (2 * np.pi)
        j = np.argmin(rel, axis=1)
        width_old = (np.roll(a_old, -1) - a_old) % (2 * np.pi)
        width_new = (np.roll(a_new, -1) - a_new) % (2 * np.pi)
        if len(a_old) == 1:
            width_old = width_new = np.array([2 * np.pi])
        frac = rel[np.arange(len(ring)), j] / width_old[j]
        psi = a_new[j] + frac * width_new[j]
        free = ~np.isin(ring, cross)
        unit = np.vstack([np.cos(psi), np.sin(psi)])[:, free]
        new[:, ring[free]] = tip_new[:, None] + scale * rho[free] * unit
        moved.append(ring)
    moved.append(np.array([rings.tip]))
    return np.concatenate(moved)


def move_obstacle(
    tube, curve: Curve, min_angle_deg: float | None = None, max_angle_deg: float | None = None
):
    """The mesh with its obstacle moved to ``curve``; a fresh one if the quality drops.

    Parameters
    ----------
    tube : GradedMesh
    curve : Curve
        The new meridian, inside the tube (any shape :func:`~skfsi.mesh.delaunay.check_curve`
        accepts: r need not grow from the axis to the rim).
    min_angle_deg, max_angle_deg : float, optional
        The bounds outside which a fresh mesh is made (default :data:`MOVE_MIN_ANGLE_DEG`
        and :data:`MOVE_MAX_ANGLE_DEG`). A fixed-point iteration that must see one
        discretisation while it converges (the coupling's passes at one rim displacement)
        relaxes them: an inverted triangle always remeshes.

    Returns
    -------
    GradedMesh
        Same ``mesh.t`` and boundaries as ``tube`` unless ``remeshed``.
    """
    from .delaunay import check_curve, check_inner, graded_mesh

    if tube.curve is None:
        raise ValueError("move_obstacle needs a mesh around an obstacle")
    check_curve(curve, tube.x_in, tube.x_out)
    check_inner(curve, tube.inner)
    bound = MOVE_MIN_ANGLE_DEG if min_angle_deg is None else min_angle_deg
    upper = MOVE_MAX_ANGLE_DEG if max_angle_deg is None else max_angle_deg
    if tube.inner is not None:
        # a cap whose rim closes the inner tube shares the tube's first node: opening
        # or closing the seal changes the topology
        if tube.inner.seals(curve) != tube.inner.seals(tube.curve):
            fresh = graded_mesh(curve, tube.spec, tube.inner)
            fresh.remeshed = True
            return fresh
    m = tube.mesh
    nodes, frac = tube._obstacle_nodes, tube._obstacle_frac
    target = curve.at(frac * curve.length).T
    b = m.boundaries

    def nodes_of(*names):
        ids = [m.facets[:, b[n]].ravel() for n in names if n in b]
        return np.unique(np.concatenate(ids)) if ids else np.zeros(0, dtype=np.int64)

    moved = m.p.copy()
    moved[:, nodes] = target
    # the rosettes turn with their arms, ring by ring: their tiny elements keep their shapes
    rosette_nodes = [_move_rings(moved, m.p, r) for r in tube._rings]
    held = np.unique(np.concatenate([nodes, *rosette_nodes]))
    tube_nodes = nodes_of("inner_tube")
    fix_x = np.setdiff1d(np.union1d(nodes_of("inlet", "outlet"), tube_nodes), held)
    fix_r = np.setdiff1d(np.union1d(nodes_of("axis", "wall"), tube_nodes), held)
    disp = moved[:, held] - m.p[:, held]
    fixed = [np.concatenate([held, fix_x]), np.concatenate([held, fix_r])]
    values = [np.concatenate([disp[k], np.zeros(len(f))]) for k, f in enumerate((fix_x, fix_r))]
    p = m.p + harmonic_extension(m, fixed, values)
    p[:, held] = moved[:, held]  # exactly on the curve
    flipped = np.sign(orientation(p, m.t)) != np.sign(orientation(m.p, m.t))
    ang = np.degrees(angles(p, m.t))
    if flipped.any() or ang.min() < bound or ang.max() > upper:
        fresh = graded_mesh(curve, tube.spec, tube.inner)
        fresh.remeshed = True
        return fresh
    mesh = MeshTri(np.ascontiguousarray(p), m.t, _boundaries=m._boundaries, validate=False)
    return type(tube)(
        mesh,
        curve,
        tube.spec,
        tube.inner,
        False,
        tube._obstacle_nodes,
        tube._obstacle_frac,
        tube._rings,
    )

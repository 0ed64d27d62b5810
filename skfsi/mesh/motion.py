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
    junction = None
    if tube.inner is not None:
        # a cap whose rim (or face) closes the inner tube shares the tube's first node:
        # opening or closing the seal changes the topology
        inner = tube.inner
        old = (inner.seals(tube.curve), inner.junction(tube.curve) is not None)
        if (inner.seals(curve), inner.junction(curve) is not None) != old:
            fresh = graded_mesh(curve, tube.spec, tube.inner)
            fresh.remeshed = True
            return fresh
        if old[1]:
            junction = (inner.junction(tube.curve), inner.junction(curve))
    m = tube.mesh
    nodes, frac = tube.obstacle_nodes, tube.obstacle_frac
    if junction is None:
        target = curve.at(frac * curve.length).T
    else:
        # the lip's vertex stays on the lip: each side of it maps by its own fractions
        ell_old = frac * tube.curve.length
        j_old = float(tube.curve.arclengths[junction[0]])
        j_new = float(curve.arclengths[junction[1]])
        ell = np.where(
            ell_old <= j_old,
            ell_old / j_old * j_new,
            j_new + (ell_old - j_old) / (tube.curve.length - j_old) * (curve.length - j_new),
        )
        target = curve.at(ell).T
    b = m.boundaries

    def nodes_of(*names):
        ids = [m.facets[:, b[n]].ravel() for n in names if n in b]
        return np.unique(np.concatenate(ids)) if ids else np.zeros(0, dtype=np.int64)

    tube_nodes = nodes_of("inner_tube")
    fix_x = np.setdiff1d(np.union1d(nodes_of("inlet", "outlet"), tube_nodes), nodes)
    fix_r = np.setdiff1d(np.union1d(nodes_of("axis", "wall"), tube_nodes), nodes)
    disp_obst = target - m.p[:, nodes]
    fixed = [np.concatenate([nodes, fix_x]), np.concatenate([nodes, fix_r])]
    values = [
        np.concatenate([disp_obst[k], np.zeros(len(f))]) for k, f in enumerate((fix_x, fix_r))
    ]
    p = m.p + harmonic_extension(m, fixed, values)
    p[:, nodes] = target  # exactly on the curve
    flipped = np.sign(orientation(p, m.t)) != np.sign(orientation(m.p, m.t))
    ang = np.degrees(angles(p, m.t))
    if flipped.any() or ang.min() < bound or ang.max() > upper:
        fresh = graded_mesh(curve, tube.spec, tube.inner)
        fresh.remeshed = True
        return fresh
    moved = MeshTri(np.ascontiguousarray(p), m.t, validate=False).with_boundaries(m.boundaries)
    return type(tube)(
        moved, curve, tube.spec, tube.inner, False, tube.obstacle_nodes, tube.obstacle_frac
    )

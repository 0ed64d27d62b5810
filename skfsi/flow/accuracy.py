"""Drag to a tolerance: the mesh chosen by extrapolation in the graded mesher's size factor.

(stage 4 of issue 8; :func:`drag_parts` splits the drag into pressure and shear parts.)
"""

from __future__ import annotations

import math

import numpy as np

from .solution import OBSTACLE_FACES, FlowSolution

__all__ = ["drag_parts"]


def drag_parts(sol: FlowSolution, method: str = "projected") -> tuple[float, float]:
    """(pressure part, shear part) of the drag ``sol.drag``; they sum to it.

    ``method = "projected"`` (the default) splits the consistent nodal reaction: on a
    rigid no-slip wall the viscous traction is purely tangential (``2 du_n/dn = 0`` by
    continuity) and the pressure purely normal, so the component of each obstacle
    node's force along the local normal of the meridian is pressure, the rest shear.
    This split inherits the convergence of the reaction, singular rim included (the
    rim's force is pressure and suction along the same two directions), where the
    traction integrals converge only like h_tip^(1/2).

    ``"viscous"``: the viscous traction integrated over both faces is the shear part;
    ``"pressure"``: the pressure integral is the pressure part (``sol.drag_shear``).
    """
    if method == "projected":
        n = _node_normals(sol.tube, sol.nodes)
        fn = np.sum(sol.force * n, axis=0)
        pressure = 2.0 * math.pi * float(np.sum(fn * n[0]))
        return pressure, sol.drag - pressure
    if method == "viscous":
        shear = sol.drag_traction - sol.drag_pressure
        return sol.drag - shear, shear
    if method == "pressure":
        return sol.drag_pressure, sol.drag - sol.drag_pressure
    raise ValueError(f"method = {method!r} is not one of ('projected', 'viscous', 'pressure')")


def _node_normals(tube, nodes: np.ndarray) -> np.ndarray:
    """Unit normals (2, m) of the mesh's obstacle faces at its velocity nodes.

    The normal of the facet (a chord of the meridian) at a midside node, the
    length-weighted mean of the two facets' at a vertex: these are the normals of the
    discrete geometry on which the reaction was computed, so the projection error is
    O(h^2 kappa^2), not the O(h kappa) of the exact curve's normals.
    """
    from scipy.spatial import cKDTree

    m = tube.mesh
    f = np.concatenate([m.boundaries[face] for face in OBSTACLE_FACES])
    a, b = m.p[:, m.facets[0, f]], m.p[:, m.facets[1, f]]
    d = b - a
    d *= np.where(d[1] < 0, -1.0, 1.0)  # all along increasing r: one orientation
    normal = np.vstack([-d[1], d[0]])  # length-weighted (|d| = facet length)
    pts = np.concatenate([a, b, 0.5 * (a + b)], axis=1).T
    acc = np.concatenate([normal, normal, normal], axis=1).T
    tree = cKDTree(pts)
    # group coincident points (a vertex shared by facets and faces)
    _, first = tree.query(pts)
    summed = np.zeros_like(acc)
    np.add.at(summed, first, acc)
    _, j = tree.query(nodes.T)
    n = summed[first[j]].T
    return n / np.linalg.norm(n, axis=0)

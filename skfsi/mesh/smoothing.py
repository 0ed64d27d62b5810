r"""Persson-Strang smoothing of the graded mesher's interior points and the repair of the
triangles it leaves outside the angle bounds (steps 4 and 5 of :mod:`~skfsi.mesh.delaunay`).

No point may cross a slit (:func:`_crosses`), leave the tube or come closer than 0.3 h to
a boundary. The bounds every mesh is held to: :data:`MIN_ANGLE_DEG`, :data:`MAX_ANGLE_DEG`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .kernels import crossings
from .quality import angles
from .slits import _Geometry
from .triangulation import _edges, _meshed_triangles

__all__ = ["MIN_ANGLE_DEG", "MAX_ANGLE_DEG", "RETRIANGULATE"]


#: Minimum angle (deg) guaranteed by the tests on every mesh of :func:`graded_mesh`.
MIN_ANGLE_DEG = 20.0
#: Maximum angle (deg) guaranteed likewise.
MAX_ANGLE_DEG = 130.0
#: Displacement (in units of the local size h) after which a smoothing step renews the
#: Delaunay triangulation (DistMesh's ``ttol``): the steps move points by 0.4 h at
#: first, 0.1 h after eight steps, so about every other step retriangulates.
RETRIANGULATE = 0.2


def _crosses(
    geo: _Geometry, a: np.ndarray, b: np.ndarray, d_b: np.ndarray | None = None
) -> np.ndarray:
    """Does the move from ``a`` to ``b`` (m, 2 each) cross a slit? (m,) bool.

    A segment-segment test against every slit segment, for the moves that end within
    their own length of a slit (the only ones that can cross it; ``d_b`` the ends'
    distance to the slits if known, a vertex-based bound whose slack ``geo.slack``
    covers): right for any
    non-self-intersecting slit, a curled rim and the inner tube included. A move that
    passes exactly through a slit's vertex crosses; one along a slit does not.
    """
    out = np.zeros(len(a), dtype=bool)
    if not geo.slits or len(a) == 0:
        return out
    step = np.hypot(*(b - a).T)
    d_b = geo.slit_distance(b) if d_b is None else d_b
    near = np.flatnonzero(d_b <= step + geo.slack)
    if len(near) == 0:
        return out
    seg = geo.segments
    out[near] = crossings(
        np.ascontiguousarray(a[near]),
        np.ascontiguousarray(b[near]),
        np.ascontiguousarray(seg[:, 0]),
        np.ascontiguousarray(seg[:, 1]),
    )
    return out


def _smooth(
    p: np.ndarray, n_fixed: int, geo: _Geometry, steps: int, check: bool = True
) -> np.ndarray:
    """Persson-Strang steps: repulsive bars of rest length ~h; boundary points fixed.

    At least ``steps`` steps, then (``check``) on until the angles are within the bounds
    (with a margin), at most ``4 steps`` (a deformed hemisphere's wiggly pole needs more
    than 2). A point that would cross a slit (:func:`_crosses`), leave the tube or come
    closer than 0.3 h to a boundary stays where it was.

    As in DistMesh, the triangulation (qhull, most of a step's time) is renewed only
    once a point has moved by more than :data:`RETRIANGULATE` of its size since the
    last one, or for the angle check; the bars in between are the last ones.
    """
    p = p.copy()
    h = geo.h(p)
    inner = np.arange(n_fixed, len(p))
    t = p_tri = None
    for k in range(4 * steps if check else steps):
        checking = check and k >= steps and k % 2 == 0
        if t is None or checking or np.max(np.hypot(*(p - p_tri).T) / h) > RETRIANGULATE:
            t = _meshed_triangles(p, geo, t)
            p_tri = p.copy()
            bars = _edges(t)
        if checking:
            ang = np.degrees(angles(p.T, t.T))[:, ~geo.inside_rings(p, t)]
            if ang.min() > MIN_ANGLE_DEG + 2 and ang.max() < MAX_ANGLE_DEG - 5:
                break  # the few triangles left outside the margin are _cleanup's
        d = p[bars[:, 0]] - p[bars[:, 1]]
        L = np.hypot(d[:, 0], d[:, 1])
        hb = 0.5 * (h[bars[:, 0]] + h[bars[:, 1]])
        L0 = 1.2 * hb * np.sqrt(np.sum(L**2) / np.sum(hb**2))
        fv = (np.maximum(L0 - L, 0.0) / L)[:, None] * d
        n = len(p)
        move = np.column_stack(
            [
                np.bincount(bars[:, 0], fv[:, c], n) - np.bincount(bars[:, 1], fv[:, c], n)
                for c in (0, 1)
            ]
        )
        q = p[inner] + 0.2 * move[inner]
        hq, d_slit = geo.fields(q)
        ok = geo.boundary_distance(q, d_slit) > 0.3 * hq
        ok &= ~_crosses(geo, p[inner], q, d_slit)
        p[inner[ok]] = q[ok]
        h[inner[ok]] = hq[ok]
    return p


def _cleanup(p: np.ndarray, n_fixed: int, geo: _Geometry, rounds: int = 8) -> np.ndarray:
    """Repair the triangles still outside the angle bounds, then re-smooth.

    Smoothing leaves a few bad triangles where an interior point is pinned next to the
    boundary (it may not cross it nor come closer than 0.3 h), or where the random
    thinning left a hole next to a finely divided boundary. Per bad triangle:

    * a flat one whose largest angle is at an interior point: drop that point;
    * one on a boundary edge: a point at the apex of the equilateral triangle on it;
    * otherwise: a point at the centroid.

    A new point is kept only inside the tube, reached from the triangle's centroid without
    crossing a slit and no closer than 0.3 h to a boundary.
    """
    for _ in range(rounds):
        t = _meshed_triangles(p, geo)
        ang = np.degrees(angles(p.T, t.T))  # (3, n): at the vertices t[:, k]
        bad = (ang.min(axis=0) < MIN_ANGLE_DEG + 2) | (ang.max(axis=0) > MAX_ANGLE_DEG - 5)
        bad &= ~geo.inside_rings(p, t)  # the rosettes' own triangles replace those
        if not bad.any():
            break
        drop, add = set(), []
        for tri, a in zip(t[bad], ang[:, bad].T, strict=True):
            big = int(np.argmax(a))
            if a[big] > MAX_ANGLE_DEG - 5 and tri[big] >= n_fixed:
                drop.add(int(tri[big]))
                continue
            centre = p[tri].mean(axis=0)
            cand = centre
            on_boundary = tri < n_fixed
            if on_boundary.sum() >= 2:
                # the longest edge between boundary points: build on it
                pairs = [(k, (k + 1) % 3) for k in range(3)]
                pairs = [(u, v) for u, v in pairs if on_boundary[u] and on_boundary[v]]
                u, v = max(pairs, key=lambda e: np.hypot(*(p[tri[e[0]]] - p[tri[e[1]]])))
                a_, b_ = p[tri[u]], p[tri[v]]
                mid, e = 0.5 * (a_ + b_), b_ - a_
                n = np.array([-e[1], e[0]])
                n *= np.sign(np.dot(centre - mid, n)) or 1.0
                cand = mid + 0.866 * n
            add.append((cand, centre))
        new = np.zeros((0, 2))
        if add:
            cand = np.array([c for c, _ in add])
            centre = np.array([c for _, c in add])
            ok = _acceptable(geo, cand, centre)
            # where the apex is not acceptable, the centroid may be
            new = np.concatenate(
                [cand[ok], centre[~ok][_acceptable(geo, centre[~ok], centre[~ok])]]
            )
        if len(new):
            # two bad triangles on one edge ask for the same apex: a duplicate point
            # would be left out of the triangulation, a node of no element
            new = np.unique(new, axis=0)
            new = new[cKDTree(p).query(new)[0] > 1e-3 * geo.h(new)]
        if not drop and not len(new):
            break
        p = np.concatenate([np.delete(p, sorted(drop), axis=0), new])
        p = _smooth(p, n_fixed, geo, 3, check=False)
    return p


def _acceptable(geo: _Geometry, q: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """New points inside the tube, off the boundary, reached from ``ref`` crossing no slit."""
    if len(q) == 0:
        return np.zeros(0, dtype=bool)
    ok = (q[:, 0] > geo.x_in) & (q[:, 0] < geo.x_out) & (q[:, 1] > 0) & (q[:, 1] < 1)
    ok &= geo.boundary_distance(q) > 0.3 * geo.h(q)
    ok &= geo.meshed(q)
    return ok & ~_crosses(geo, ref, q)

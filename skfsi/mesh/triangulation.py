r"""Delaunay triangulations of the graded mesher's points and the recovery of its
boundary segments (step 6 of :mod:`~skfsi.mesh.delaunay`).

:func:`_triangulate` is ``scipy.spatial.Delaunay`` (counter-clockwise, no slivers) with
two savings: the last point set's triangles are kept, and a triangulation of points that
moved a little is repaired by edge flips (:func:`kernels.flip_to_delaunay`).
:func:`_conform` splits the boundary segments missing from it until all are edges.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay, cKDTree

from .kernels import edges, flip_to_delaunay
from .quality import orientation
from .slits import _Geometry


def _edges(t: np.ndarray) -> np.ndarray:
    """The unique edges (k, 2) of triangles t (n, 3), smaller index first."""
    t = np.ascontiguousarray(t, dtype=np.int64)
    return edges(t, int(t.max()) + 1)


#: The last point set triangulated and its triangles: the smoothing's last step, the
#: cleanup and the conformity check often triangulate the same points in a row.
_LAST_TRIANGULATION: tuple[np.ndarray, np.ndarray] | None = None


def _triangulate(p: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
    """Delaunay triangles (n, 3), counter-clockwise, without degenerate ones.

    ``previous``: a triangulation of the same points before a small move, repaired by
    edge flips if none of its triangles turned over (:func:`kernels.flip_to_delaunay`).
    """
    global _LAST_TRIANGULATION
    last = _LAST_TRIANGULATION
    if last is not None and last[0].shape == p.shape and np.array_equal(last[0], p):
        return last[1].copy()
    t = None
    if previous is not None and len(previous) and previous.max() < len(p):
        t, ok = flip_to_delaunay(p, previous, 4 * len(p) + 100)
        t = t if ok else None
    if t is None:
        t = _delaunay(p)
    _LAST_TRIANGULATION = (p.copy(), t.copy())
    return t


def _meshed_triangles(p: np.ndarray, geo: _Geometry, previous: np.ndarray | None = None):
    """The Delaunay triangles of ``p`` in the meshed fluid (those of the closed tube left
    out); ``previous`` as :func:`_triangulate`'s (not with a closed tube: its triangles
    were left out of it)."""
    t = _triangulate(p, previous if geo.excluded is None else None)
    return t if geo.excluded is None else t[geo.meshed(p[t].mean(axis=1))]


def _delaunay(p: np.ndarray) -> np.ndarray:
    t = Delaunay(p).simplices
    area = orientation(p.T, t.T)
    scale = np.max(np.abs(area)) * 1e-14
    t = t[np.abs(area) > scale]
    area = area[np.abs(area) > scale]
    t[area < 0] = t[area < 0][:, [0, 2, 1]]
    return t


def _conform(p: np.ndarray, segs: np.ndarray, tags: np.ndarray, geo: _Geometry):
    """Triangulate, splitting missing boundary segments until all are Delaunay edges.

    The boundary points are ``p[:len(tags)]``. Returns ``(p, t, segs, tags, parent)``:
    ``parent[k]`` the original segment a (split) segment comes from, for its name.
    """
    parent = np.arange(len(segs))
    for _ in range(30):
        t = _triangulate(p)
        n = len(p)
        lo, hi = np.sort(segs, axis=1).T
        missing = ~np.isin(lo * n + hi, _edges(t) @ np.array([n, 1]))  # int64 edge keys
        if not missing.any():
            return p, t, segs, tags, parent
        nb = len(tags)
        bad = segs[missing]
        mid = 0.5 * (p[bad[:, 0]] + p[bad[:, 1]])
        on_curve = tags[bad[:, 0], 0] >= 0
        if on_curve.any():  # a midpoint of a chord of a curved slit goes onto the curve
            mid[on_curve] = _project_to_slits(geo, mid[on_curve], tags[bad[on_curve, 0], 0])
        rad = 0.5 * np.hypot(*(p[bad[:, 0]] - p[bad[:, 1]]).T)
        tree = cKDTree(p[nb:])
        drop = set()
        for m, r in zip(mid, rad, strict=True):
            drop.update(tree.query_ball_point(m, 1.05 * r))
        interior = np.delete(p[nb:], sorted(drop), axis=0)
        new = nb + np.arange(len(bad))
        tag_mid = np.column_stack(
            [tags[bad[:, 0], 0], 0.5 * (tags[bad[:, 0], 1] + tags[bad[:, 1], 1])]
        )
        tag_mid[tags[bad[:, 0], 0] != tags[bad[:, 1], 0], 0] = -1
        p = np.concatenate([p[:nb], mid, interior])
        tags = np.concatenate([tags, tag_mid])
        segs = np.concatenate(
            [segs[~missing], np.column_stack([bad[:, 0], new]), np.column_stack([new, bad[:, 1]])]
        )
        parent = np.concatenate([parent[~missing], parent[missing], parent[missing]])
    raise RuntimeError("graded_mesh: the boundary could not be recovered by the Delaunay mesh")


def _project_to_slits(geo: _Geometry, q: np.ndarray, slit: np.ndarray) -> np.ndarray:
    """Nearest points on the slits' polylines."""
    out = q.copy()
    for k in np.unique(slit.astype(int)):
        sel = slit == k
        pts = geo.slits[k].points
        a, b = pts[:-1], pts[1:]
        ab = b - a
        aq = q[sel][:, None, :] - a[None]
        tt = np.clip(np.sum(aq * ab, -1) / np.sum(ab * ab, -1), 0, 1)
        foot = a[None] + tt[..., None] * ab[None]
        j = np.argmin(np.linalg.norm(q[sel][:, None, :] - foot, axis=-1), axis=1)
        out[sel] = foot[np.arange(sel.sum()), j]
    return out

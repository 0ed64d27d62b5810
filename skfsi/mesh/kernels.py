r"""The mesher's index and distance work: Delaunay by edge flips after small moves, slit
crossings, the size field, edges, self-gaps.

:func:`flip_to_delaunay` repairs a triangulation whose points moved a little (a smoothing
step): if every triangle kept its orientation, Lawson's flips (an edge whose opposite
vertex lies inside the circumcircle is flipped, until none does) turn it into the
Delaunay triangulation of the moved points, in a few flips per point, where qhull
builds it again from nothing (most of a smoothing step's time). A triangle turned over
returns ``ok = False``: the caller triangulates anew.

:func:`crossings` is the segment-segment test of a move against the slit segments near
it (:func:`skfsi.mesh.smoothing._crosses`).

Only the crossings are a numba kernel (a sequential loop, called where a move nears a
slit: not by ``skfsi drag``); the rest is numpy. The size field, edges, self-gap,
neighbours and grading were kernels until the first run's compile was measured (4.9 s CPU
of the main job's, ``validation/bench_compile.py``; they cost ~0.2 s more over the main
job's ~100 calls warm); each gives what its kernel gave, bit for bit (the order of its
sums and of its choices between equals kept). The flips were a kernel until the drag's
new process was measured (issue 23: they were the drag's only numba call, and numba's
import and first call ~0.4 s of its ~1.4 s); they flip in rounds now, to the same
Delaunay triangulation (its triangles in another order where one is flipped twice).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .._numba import njit  # cache outside the package: see skfsi._numba

__all__ = [
    "crossings",
    "edges",
    "flip_to_delaunay",
    "lipschitz_along",
    "self_gap",
    "size_field",
]


@njit(cache=True)
def _orient(ax, ay, bx, by, cx, cy) -> float:
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def _neighbours(t: np.ndarray, n: int) -> np.ndarray:
    """nb[e, k]: the triangle across the edge opposite vertex k of triangle e (-1: none).

    The edges by their key ``lo n + hi``, sorted: the two sides of an interior edge are
    neighbours in that order (a triangulation has at most two per edge).
    """
    m = t.shape[0]
    a, b = t[:, [1, 2, 0]], t[:, [2, 0, 1]]  # edge k of triangle e: opposite vertex k
    key = (np.minimum(a, b) * np.int64(n) + np.maximum(a, b)).ravel()
    order = np.argsort(key, kind="stable")
    ks = key[order]
    pair = np.flatnonzero(ks[1:] == ks[:-1])
    nb = np.full(3 * m, -1, dtype=np.int64)
    u, w = order[pair], order[pair + 1]
    nb[u], nb[w] = w // 3, u // 3
    return nb.reshape(m, 3)


def flip_to_delaunay(p: np.ndarray, t_old: np.ndarray, max_flips: int):
    """The Delaunay triangulation of p from a triangulation t_old of (nearly) the same points.

    Returns ``(t, ok)``; ``ok`` is False (and ``t`` unusable) when a triangle of ``t_old``
    is not counter-clockwise at ``p`` or the flips do not end within ``max_flips``.
    """
    t = t_old.copy()
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    if not np.all(area > 0.0):
        return t, False
    return _flips(p, t, max_flips)


def _incircle(p: np.ndarray, a, b, c, d) -> np.ndarray:
    """> 0 where d is inside the circumcircle of the counter-clockwise a, b, c (scaled);
    index arrays."""
    adx, ady = p[a, 0] - p[d, 0], p[a, 1] - p[d, 1]
    bdx, bdy = p[b, 0] - p[d, 0], p[b, 1] - p[d, 1]
    cdx, cdy = p[c, 0] - p[d, 0], p[c, 1] - p[d, 1]
    ad, bd, cd = adx * adx + ady * ady, bdx * bdx + bdy * bdy, cdx * cdx + cdy * cdy
    det = adx * (bdy * cd - bd * cdy) - ady * (bdx * cd - bd * cdx) + ad * (bdx * cdy - bdy * cdx)
    # relative to the size of the terms: cocircular points do not flip back and forth
    big = np.maximum(ad, np.maximum(bd, cd))
    scale = (np.abs(adx) + np.abs(ady)) * (np.abs(bdx) + np.abs(bdy)) * big
    return det - 1e-12 * scale


def _flips(p: np.ndarray, t: np.ndarray, max_flips: int):
    """Lawson's flips of :func:`flip_to_delaunay` on ``t``, in place, in rounds.

    A round flips, at once, every edge whose opposite vertex lies inside the circumcircle
    (:func:`_incircle` > 0) and that owns both its triangles (the first such edge of each:
    no triangle in two flips); the neighbours are found again after each round. Two
    flips of one round share no triangle, so a round is the same flips made one after
    the other: the flips end, as Lawson's do in any order, on a Delaunay triangulation —
    the one of the sequential kernel this replaced for points in general position (it
    was numba's: its ~0.4 s of numba import and set-up were the drag's only numba cost,
    for ~0.1 ms of flips a call on the graded mesher's ~50-200 points). The next round
    tests only the edges of the triangles that changed.
    """
    m = t.shape[0]
    flips = 0
    changed = np.ones(m, dtype=bool)
    while True:
        nb = _neighbours(t, p.shape[0])
        e, k = np.nonzero(nb > np.arange(m)[:, None])  # each interior edge once
        f = nb[e, k]
        keep = changed[e] | changed[f]
        e, k, f = e[keep], k[keep], f[keep]
        j = np.argmax(nb[f] == e[:, None], axis=1)  # e across edge j of f
        a, b, c = t[e, k], t[e, (k + 1) % 3], t[e, (k + 2) % 3]
        d = t[f, j]
        bad = _incircle(p, a, b, c, d) > 0.0
        if not bad.any():
            return t, True
        e, f, a, b, c, d = e[bad], f[bad], a[bad], b[bad], c[bad], d[bad]
        first = np.full(m, len(e), dtype=np.int64)  # the first bad edge of each triangle
        rank = np.arange(len(e))
        np.minimum.at(first, e, rank)
        np.minimum.at(first, f, rank)
        own = (first[e] == rank) & (first[f] == rank)
        e, f, a, b, c, d = e[own], f[own], a[own], b[own], c[own], d[own]
        flips += len(e)
        if flips > max_flips:
            return t, False
        # e -> (a, b, d), f -> (a, d, c): the edge b-c becomes a-d
        t[e] = np.stack([a, b, d], axis=1)
        t[f] = np.stack([a, d, c], axis=1)
        changed[:] = False
        changed[e] = changed[f] = True


@njit(cache=True)
def crossings(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Does the move a[i] -> b[i] cross a segment c[j]-d[j]? (m,) bool.

    A crossing: the segment's ends not strictly on one side of the move, and the move's
    ends strictly on both sides of the segment (through a slit's vertex crosses, along a
    slit does not). Segments whose bounding box misses the move's are skipped.
    """
    m, s = a.shape[0], c.shape[0]
    out = np.zeros(m, dtype=np.bool_)
    for i in range(m):
        ax, ay, bx, by = a[i, 0], a[i, 1], b[i, 0], b[i, 1]
        x0, x1 = min(ax, bx), max(ax, bx)
        y0, y1 = min(ay, by), max(ay, by)
        for j in range(s):
            cx, cy, dx, dy = c[j, 0], c[j, 1], d[j, 0], d[j, 1]
            if max(cx, dx) < x0 or min(cx, dx) > x1 or max(cy, dy) < y0 or min(cy, dy) > y1:
                continue
            o1 = np.sign(_orient(ax, ay, bx, by, cx, cy))
            o2 = np.sign(_orient(ax, ay, bx, by, dx, dy))
            o3 = np.sign(_orient(cx, cy, dx, dy, ax, ay))
            o4 = np.sign(_orient(cx, cy, dx, dy, bx, by))
            if o1 * o2 <= 0 and o3 * o4 < 0:
                out[i] = True
                break
    return out


def _segment_foot(x, y, pts, k):
    """Distance from the points (x, y) to the segments ``k`` of ``pts`` (arrays of one
    shape) and the feet's parameters in [0, 1]."""
    ax, ay = pts[k, 0], pts[k, 1]
    abx, aby = pts[k + 1, 0] - ax, pts[k + 1, 1] - ay
    aqx, aqy = x - ax, y - ay
    t = (aqx * abx + aqy * aby) / np.maximum(abx * abx + aby * aby, 1e-300)
    t = np.minimum(np.maximum(t, 0.0), 1.0)
    return np.hypot(aqx - t * abx, aqy - t * aby), t


def _nearest(x, y, sp, candidates):
    """Of the segments ``candidates (n, c)`` of ``sp`` (clipped to its segments), the
    nearest to each point (the first of equals): its distance, index, foot parameter."""
    kc = np.clip(candidates, 0, sp.shape[0] - 2)
    dk, tk = _segment_foot(x[:, None], y[:, None], sp, kc)
    best = np.argmin(dk, axis=1)
    rows = np.arange(x.shape[0])
    return dk[rows, best], kc[rows, best], tk[rows, best]


def lipschitz_along(h: np.ndarray, s: np.ndarray, growth: float) -> np.ndarray:
    """The largest ``g <= h`` with ``|g_j - g_k| <= growth |s_j - s_k|`` (s increasing):
    one pass each way (Python floats: a slit has a few hundred vertices, once a mesh)."""
    g = [float(x) for x in h]
    ds = [growth * float(d) for d in np.diff(s)]
    for j in range(1, len(g)):
        g[j] = min(g[j], g[j - 1] + ds[j - 1])
    for j in range(len(g) - 2, -1, -1):
        g[j] = min(g[j], g[j + 1] + ds[j])
    return np.array(g)


def size_field(q, pts, h_vertex, along, start, straight, xorder, tips, floors, exclude, par):
    """The graded mesher's size field and slit distance at points q (n, 2).

    The slits' vertices ``pts`` (all slits one after the other, slit ``s`` from
    ``start[s]`` to ``start[s + 1]``), their size bounds ``h_vertex`` (curvature and
    self-gap, graded along the slit: :func:`lipschitz_along`) and, for
    straight slits, chord parameters ``along``; for curved ones the nearest segment is
    looked for beside the two nearest vertices (``xorder``, each slit's vertices by
    increasing x, is not needed for it: all vertices are compared at once). ``tips`` and
    ``floors``: the singular points and the least distance their radial parts are
    evaluated at (``exclude``: leave that one out, -1: none). ``par``: size, h_far,
    feature, curvature, growth, c, grading, sigma of the :class:`GradedSpec`.
    See ``skfsi.mesh.slits._Geometry.fields``.
    """
    f, h_far, feature, _, growth, c, grading, sigma = (float(v) for v in par[:8])
    x, y = q[:, 0], q[:, 1]
    n = q.shape[0]
    n_slits = start.shape[0] - 1
    hi = np.full(n, f * h_far)
    dmin = np.full(n, np.inf)
    for s in range(n_slits):
        a0, nv = int(start[s]), int(start[s + 1] - start[s])
        sp = pts[a0 : a0 + nv]
        if straight[s]:
            dx, dy = sp[nv - 1, 0] - sp[0, 0], sp[nv - 1, 1] - sp[0, 1]
            t = ((x - sp[0, 0]) * dx + (y - sp[0, 1]) * dy) / (dx * dx + dy * dy)
            # the first chord parameter >= t
            jl = np.searchsorted(along[a0 : a0 + nv], t, side="left")
            j = np.minimum(np.maximum(jl - 1, 0), nv - 2)
            cand = j[:, None] + np.arange(-1, 2)
        else:
            # the two nearest vertices i0, i1 (a k-d tree: a dense points x vertices
            # table cost 24 ms at 2455 x 400), ordered as the squared distances order them
            # (ties: the smaller index first) and their segments
            if nv == 1:
                i0 = i1 = np.zeros(n, dtype=np.int64)
            else:
                two = cKDTree(sp).query(q, k=2)[1].astype(np.int64)
                d2 = (x[:, None] - sp[two, 0]) ** 2 + (y[:, None] - sp[two, 1]) ** 2
                swap = (d2[:, 1] < d2[:, 0]) | ((d2[:, 1] == d2[:, 0]) & (two[:, 1] < two[:, 0]))
                i0 = np.where(swap, two[:, 1], two[:, 0])
                i1 = np.where(swap, two[:, 0], two[:, 1])
            cand = np.stack([i0 - 1, i1 - 1, i0, i1], axis=1)
        d, kk, tf = _nearest(x, y, sp, cand)
        dmin = np.minimum(dmin, d)
        # the vertex bounds carried to the foot along its segment: the field is
        # continuous across the segments' Voronoi cells (a nearest vertex's bound jumps)
        ha, hb = h_vertex[a0 + kk], h_vertex[a0 + kk + 1]
        bound = np.isfinite(ha) | np.isfinite(hb)
        if bound.any():
            L = np.hypot(sp[kk + 1, 0] - sp[kk, 0], sp[kk + 1, 1] - sp[kk, 1])
            h_foot = np.minimum(ha + growth * tf * L, hb + growth * (1.0 - tf) * L)
            hi = np.where(bound, np.minimum(hi, h_foot + growth * d), hi)
    if n_slits > 0:
        hi = np.minimum(hi, f * feature * (dmin + (1.0 - y)))
    for k in range(tips.shape[0]):
        if k != exclude:
            d = np.maximum(np.hypot(x - tips[k, 0], y - tips[k, 1]), floors[k])
            hi = np.minimum(hi, f * np.minimum(c * d**grading, (1.0 - sigma) * d / f))
    return hi, dmin


def edges(t: np.ndarray, n: int) -> np.ndarray:
    """The unique edges (k, 2) of triangles t (m, 3) of n points, smaller index first,
    ordered by it, and each vertex's larger neighbours in the order the triangles
    (then their edges 0-1, 1-2, 2-0) first name them."""
    a, b = t, t[:, [1, 2, 0]]
    lo, hi = np.minimum(a, b).ravel(), np.maximum(a, b).ravel()
    by_lo = np.argsort(lo, kind="stable")  # by the smaller index, then as named
    key = lo[by_lo].astype(np.int64) * n + hi[by_lo]
    _, first = np.unique(key, return_index=True)
    keep = by_lo[np.sort(first)]
    return np.stack([lo[keep], hi[keep]], axis=1).astype(np.int64)


def self_gap(pts: np.ndarray, ratio: float):
    """Per vertex of the polyline ``pts`` (n, 2), the distance to its nearest point on a
    segment further along the curve than ``ratio`` times that distance (inf: none), and
    that point: ``(gap (n,), foot (n, 2))`` (:func:`skfsi.mesh.clearance._self_gap`).

    All vertex-segment pairs at once (n is a few hundred); of equally near feet the
    first segment's."""
    n = pts.shape[0]
    seg = np.hypot(pts[1:, 0] - pts[:-1, 0], pts[1:, 1] - pts[:-1, 1])
    s_v = np.zeros(n)
    for i in range(1, n):  # the arclength summed one segment after the other
        s_v[i] = s_v[i - 1] + seg[i - 1]
    x, y = pts[:, 0, None], pts[:, 1, None]  # vertex i (rows), segment j (columns)
    ax, ay = pts[None, :-1, 0], pts[None, :-1, 1]
    abx, aby = pts[None, 1:, 0] - ax, pts[None, 1:, 1] - ay
    aqx, aqy = x - ax, y - ay
    t = np.minimum(np.maximum((aqx * abx + aqy * aby) / (abx * abx + aby * aby), 0.0), 1.0)
    fx, fy = ax + t * abx, ay + t * aby
    d = np.hypot(x - fx, y - fy)
    along = np.abs(s_v[:, None] - (s_v[None, :-1] + t * (s_v[None, 1:] - s_v[None, :-1])))
    d = np.where(along > ratio * d, d, np.inf)
    j = np.argmin(d, axis=1)
    rows = np.arange(n)
    gap = d[rows, j]
    foot = pts.copy()
    hit = np.isfinite(gap)
    foot[hit, 0], foot[hit, 1] = fx[rows, j][hit], fy[rows, j][hit]
    return gap, foot

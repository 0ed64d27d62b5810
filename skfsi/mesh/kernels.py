r"""Numba kernels of the mesher: Delaunay by edge flips after small moves, slit crossings.

:func:`flip_to_delaunay` repairs a triangulation whose points moved a little (a smoothing
step): if every triangle kept its orientation, Lawson's flips (an edge whose opposite
vertex lies inside the circumcircle is flipped, until none does) turn it into the
Delaunay triangulation of the moved points, in a few flips per point, where qhull
builds it again from nothing (most of a smoothing step's time). A triangle turned over
returns ``ok = False``: the caller triangulates anew.

:func:`crossings` is the segment-segment test of a move against the slit segments near
it (:func:`skfsi.mesh.smoothing._crosses`).
"""

from __future__ import annotations

import math

import numpy as np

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


@njit(cache=True)
def _incircle(p, a, b, c, d) -> float:
    """> 0 when d is inside the circumcircle of the counter-clockwise a, b, c (scaled)."""
    adx, ady = p[a, 0] - p[d, 0], p[a, 1] - p[d, 1]
    bdx, bdy = p[b, 0] - p[d, 0], p[b, 1] - p[d, 1]
    cdx, cdy = p[c, 0] - p[d, 0], p[c, 1] - p[d, 1]
    ad, bd, cd = adx * adx + ady * ady, bdx * bdx + bdy * bdy, cdx * cdx + cdy * cdy
    det = adx * (bdy * cd - bd * cdy) - ady * (bdx * cd - bd * cdx) + ad * (bdx * cdy - bdy * cdx)
    # relative to the size of the terms: cocircular points do not flip back and forth
    scale = (abs(adx) + abs(ady)) * (abs(bdx) + abs(bdy)) * max(ad, max(bd, cd))
    return det - 1e-12 * scale


@njit(cache=True)
def _neighbours(t: np.ndarray, n: int) -> np.ndarray:
    """nb[e, k]: the triangle across the edge opposite vertex k of triangle e (-1: none)."""
    m = t.shape[0]
    # the edges bucketed by their lower vertex (a counting sort: numba's np.argsort cost
    # ~1.8 s of the first run's compile), then matched by the upper one in each bucket
    start = np.zeros(n + 1, dtype=np.int64)
    for e in range(m):
        for k in range(3):
            a, b = t[e, (k + 1) % 3], t[e, (k + 2) % 3]
            start[min(a, b) + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    slot = np.empty(3 * m, dtype=np.int64)  # edge 3 e + k, by lower vertex
    for e in range(m):
        for k in range(3):
            a, b = t[e, (k + 1) % 3], t[e, (k + 2) % 3]
            lo = min(a, b)
            slot[fill[lo]] = 3 * e + k
            fill[lo] += 1
    nb = np.empty((m, 3), dtype=np.int64)
    nb[:, :] = -1  # not -np.ones: a unary ufunc and np.ones each cost compile time
    for v in range(n):
        for i in range(start[v], start[v + 1]):
            u = slot[i]
            hu = max(t[u // 3, (u % 3 + 1) % 3], t[u // 3, (u % 3 + 2) % 3])
            for j in range(i + 1, start[v + 1]):
                w = slot[j]
                if max(t[w // 3, (w % 3 + 1) % 3], t[w // 3, (w % 3 + 2) % 3]) == hu:
                    nb[u // 3, u % 3] = w // 3
                    nb[w // 3, w % 3] = u // 3
    return nb


@njit(cache=True)
def flip_to_delaunay(p: np.ndarray, t_old: np.ndarray, max_flips: int):
    """The Delaunay triangulation of p from a triangulation t_old of (nearly) the same points.

    Returns ``(t, ok)``; ``ok`` is False (and ``t`` unusable) when a triangle of ``t_old``
    is not counter-clockwise at ``p`` or the flips do not end within ``max_flips``.
    """
    t = t_old.copy()
    m = t.shape[0]
    for e in range(m):
        a, b, c = t[e, 0], t[e, 1], t[e, 2]
        if _orient(p[a, 0], p[a, 1], p[b, 0], p[b, 1], p[c, 0], p[c, 1]) <= 0.0:
            return t, False
    nb = _neighbours(t, p.shape[0])
    stack = np.empty((3 * m + 4 * max_flips + 4, 2), dtype=np.int64)
    top = 0
    for e in range(m):
        for k in range(3):
            if nb[e, k] > e:  # each interior edge once
                stack[top, 0] = e
                stack[top, 1] = k
                top += 1
    flips = 0
    while top > 0:
        top -= 1
        e, k = stack[top, 0], stack[top, 1]
        f = nb[e, k]
        if f < 0:
            continue
        j = 0
        while nb[f, j] != e:
            j += 1
        a, b, c = t[e, k], t[e, (k + 1) % 3], t[e, (k + 2) % 3]
        d = t[f, j]
        if _incircle(p, a, b, c, d) <= 0.0:
            continue
        flips += 1
        if flips > max_flips:
            return t, False
        n_ab, n_ca = nb[e, (k + 2) % 3], nb[e, (k + 1) % 3]
        n_bd, n_dc = nb[f, (j + 1) % 3], nb[f, (j + 2) % 3]
        # e -> (a, b, d), f -> (a, d, c): the edge b-c becomes a-d
        t[e, 0], t[e, 1], t[e, 2] = a, b, d
        nb[e, 0], nb[e, 1], nb[e, 2] = n_bd, f, n_ab
        t[f, 0], t[f, 1], t[f, 2] = a, d, c
        nb[f, 0], nb[f, 1], nb[f, 2] = n_dc, n_ca, e
        if n_bd >= 0:
            for q in range(3):
                if nb[n_bd, q] == f:
                    nb[n_bd, q] = e
        if n_ca >= 0:
            for q in range(3):
                if nb[n_ca, q] == e:
                    nb[n_ca, q] = f
        stack[top, 0], stack[top, 1] = e, 0
        stack[top + 1, 0], stack[top + 1, 1] = e, 2
        stack[top + 2, 0], stack[top + 2, 1] = f, 0
        stack[top + 3, 0], stack[top + 3, 1] = f, 1
        top += 4
    return t, True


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


@njit(cache=True)
def _segment_distance(x, y, pts, k) -> float:
    return _segment_foot(x, y, pts, k)[0]


@njit(cache=True)
def _segment_foot(x, y, pts, k):
    """Distance from (x, y) to segment ``k`` of ``pts`` and the foot's parameter in [0, 1]."""
    ax, ay = pts[k, 0], pts[k, 1]
    abx, aby = pts[k + 1, 0] - ax, pts[k + 1, 1] - ay
    aqx, aqy = x - ax, y - ay
    t = (aqx * abx + aqy * aby) / max(abx * abx + aby * aby, 1e-300)
    t = min(max(t, 0.0), 1.0)
    return math.hypot(aqx - t * abx, aqy - t * aby), t


@njit(cache=True)
def _nearest_two(x, y, sp, order):
    """The nearest and second nearest vertices of ``sp`` to (x, y): a sweep outwards in x
    from x over the vertices sorted by x (``order``), stopped by the x distance."""
    n = order.shape[0]
    lo, hi = 0, n
    while lo < hi:  # the first vertex with x >= x
        mid = (lo + hi) // 2
        if sp[order[mid], 0] < x:
            lo = mid + 1
        else:
            hi = mid
    b0, b1 = np.inf, np.inf
    i0, i1 = 0, 0
    left, right = lo - 1, lo
    while left >= 0 or right < n:
        dl = x - sp[order[left], 0] if left >= 0 else np.inf
        dr = sp[order[right], 0] - x if right < n else np.inf
        if dl <= dr:
            k, dx = order[left], dl
            left -= 1
        else:
            k, dx = order[right], dr
            right += 1
        if dx * dx > b1:
            break
        d = dx * dx + (y - sp[k, 1]) ** 2
        if d < b0:
            b1, i1 = b0, i0
            b0, i0 = d, k
        elif d < b1:
            b1, i1 = d, k
    if n == 1:
        i1 = i0
    return i0, i1


@njit(cache=True)
def lipschitz_along(h: np.ndarray, s: np.ndarray, growth: float) -> np.ndarray:
    """The largest ``g <= h`` with ``|g_j - g_k| <= growth |s_j - s_k|`` (s increasing):
    one pass each way."""
    g = h.copy()
    for j in range(1, g.shape[0]):
        g[j] = min(g[j], g[j - 1] + growth * (s[j] - s[j - 1]))
    for j in range(g.shape[0] - 2, -1, -1):
        g[j] = min(g[j], g[j + 1] + growth * (s[j + 1] - s[j]))
    return g


@njit(cache=True)
def size_field(q, pts, h_vertex, along, start, straight, xorder, tips, floors, exclude, par):
    """The graded mesher's size field and slit distance at points q (n, 2).

    The slits' vertices ``pts`` (all slits one after the other, slit ``s`` from
    ``start[s]`` to ``start[s + 1]``), their size bounds ``h_vertex`` (curvature and
    self-gap, graded along the slit: :func:`lipschitz_along`) and, for
    straight slits, chord parameters ``along``; for curved ones ``xorder``, each slit's
    vertices (local numbers) by increasing x, where the two nearest are searched. ``tips`` and
    ``floors``: the singular points and the least distance their radial parts are
    evaluated at (``exclude``: leave that one out, -1: none). ``par``: size, h_far,
    feature, curvature, growth, c, grading, sigma of the :class:`GradedSpec`.
    See ``skfsi.mesh.slits._Geometry.fields``.
    """
    f, h_far, feature, _, growth, c, grading, sigma = (
        par[0],
        par[1],
        par[2],
        par[3],
        par[4],
        par[5],
        par[6],
        par[7],
    )
    n = q.shape[0]
    n_slits = start.shape[0] - 1
    h = np.empty(n)
    d_slit = np.empty(n)
    for i in range(n):
        x, y = q[i, 0], q[i, 1]
        hi = f * h_far
        dmin = np.inf
        for s in range(n_slits):
            a0, nv = start[s], start[s + 1] - start[s]
            sp = pts[a0 : a0 + nv]
            # the nearest segment kk and the foot's parameter tf on it
            d, kk, tf = np.inf, 0, 0.0
            if straight[s]:
                dx, dy = sp[nv - 1, 0] - sp[0, 0], sp[nv - 1, 1] - sp[0, 1]
                t = ((x - sp[0, 0]) * dx + (y - sp[0, 1]) * dy) / (dx * dx + dy * dy)
                # the first chord parameter >= t, by bisection (numba's np.searchsorted
                # compiles its generic comparisons: ~1 s of the first run's compile)
                jl, jh = 0, nv
                while jl < jh:
                    mid = (jl + jh) // 2
                    if along[a0 + mid] < t:
                        jl = mid + 1
                    else:
                        jh = mid
                j = min(max(jl - 1, 0), nv - 2)
                for k in range(j - 1, j + 2):
                    kc = min(max(k, 0), nv - 2)
                    dk, tk = _segment_foot(x, y, sp, kc)
                    if dk < d:
                        d, kk, tf = dk, kc, tk
            else:
                i0, i1 = _nearest_two(x, y, sp, xorder[a0 : a0 + nv])
                for k in (i0 - 1, i1 - 1, i0, i1):
                    kc = min(max(k, 0), nv - 2)
                    dk, tk = _segment_foot(x, y, sp, kc)
                    if dk < d:
                        d, kk, tf = dk, kc, tk
            dmin = min(dmin, d)
            # the vertex bounds carried to the foot along its segment: the field is
            # continuous across the segments' Voronoi cells (a nearest vertex's bound jumps)
            ha, hb = h_vertex[a0 + kk], h_vertex[a0 + kk + 1]
            if math.isfinite(ha) or math.isfinite(hb):
                L = math.hypot(sp[kk + 1, 0] - sp[kk, 0], sp[kk + 1, 1] - sp[kk, 1])
                h_foot = min(ha + growth * tf * L, hb + growth * (1.0 - tf) * L)
                hi = min(hi, h_foot + growth * d)
        if n_slits > 0:
            hi = min(hi, f * feature * (dmin + (1.0 - y)))
        for k in range(tips.shape[0]):
            if k != exclude:
                d = max(math.hypot(x - tips[k, 0], y - tips[k, 1]), floors[k])
                hi = min(hi, f * min(c * d**grading, (1.0 - sigma) * d / f))
        h[i] = hi
        d_slit[i] = dmin
    return h, d_slit


@njit(cache=True)
def edges(t: np.ndarray, n: int) -> np.ndarray:
    """The unique edges (k, 2) of triangles t (m, 3) of n points, smaller index first,
    ordered by it (each vertex's larger neighbours, found through a stamp: no sort)."""
    m = t.shape[0]
    ptr = np.zeros(n + 1, dtype=np.int64)
    for e in range(m):
        for k in range(3):
            a, b = t[e, k], t[e, (k + 1) % 3]
            ptr[min(a, b) + 1] += 1
    for i in range(n):
        ptr[i + 1] += ptr[i]
    fill = ptr[:-1].copy()
    target = np.empty(3 * m, dtype=np.int64)
    for e in range(m):
        for k in range(3):
            a, b = t[e, k], t[e, (k + 1) % 3]
            lo = min(a, b)
            target[fill[lo]] = max(a, b)
            fill[lo] += 1
    stamp = np.empty(n, dtype=np.int64)
    stamp[:] = -1
    out = np.empty((3 * m, 2), dtype=np.int64)
    count = 0
    for a in range(n):
        for q in range(ptr[a], ptr[a + 1]):
            b = target[q]
            if stamp[b] != a:
                stamp[b] = a
                out[count, 0], out[count, 1] = a, b
                count += 1
    return out[:count]


@njit(cache=True)
def self_gap(pts: np.ndarray, ratio: float):
    """Per vertex of the polyline ``pts`` (n, 2), the distance to its nearest point on a
    segment further along the curve than ``ratio`` times that distance (inf: none), and
    that point: ``(gap (n,), foot (n, 2))`` (:func:`skfsi.mesh.clearance._self_gap`)."""
    n = pts.shape[0]
    s_v = np.zeros(n)
    for i in range(1, n):
        s_v[i] = s_v[i - 1] + math.hypot(pts[i, 0] - pts[i - 1, 0], pts[i, 1] - pts[i - 1, 1])
    gap = np.empty(n)
    gap[:] = np.inf  # np.full costs ~0.3 s of the first run's compile
    foot = pts.copy()
    for i in range(n):
        for j in range(n - 1):
            abx, aby = pts[j + 1, 0] - pts[j, 0], pts[j + 1, 1] - pts[j, 1]
            aqx, aqy = pts[i, 0] - pts[j, 0], pts[i, 1] - pts[j, 1]
            t = min(max((aqx * abx + aqy * aby) / (abx * abx + aby * aby), 0.0), 1.0)
            fx, fy = pts[j, 0] + t * abx, pts[j, 1] + t * aby
            d = math.hypot(pts[i, 0] - fx, pts[i, 1] - fy)
            along = abs(s_v[i] - (s_v[j] + t * (s_v[j + 1] - s_v[j])))
            if along > ratio * d and d < gap[i]:
                gap[i] = d
                foot[i, 0], foot[i, 1] = fx, fy
    return gap, foot

r"""The graded mesher's points: on the boundaries and slits at the spacing of the size
field, inside from a quadtree (steps 2 and 3 of :mod:`~skfsi.mesh.delaunay`).

:func:`_boundary` numbers the boundary points and the constrained segments between them
(the slits in pieces between the rosettes, each rosette's points along its arms, the
tube's sides cut at the pole and the inner tube's end); :func:`_quadtree_points` the
interior ones, thinned to the density of equilateral triangles of side ``h``.
"""

from __future__ import annotations

import numpy as np

from .clearance import _segment_distance
from .slits import _Geometry


def _place_along(path: np.ndarray, geo: _Geometry) -> np.ndarray:
    """Points along a polyline at spacing ~h, its vertices' ends included: (m, 2)."""
    seg = np.hypot(*np.diff(path, axis=0).T)
    s_v = np.concatenate([[0.0], np.cumsum(seg)])
    L = s_v[-1]

    def at(s):
        return np.column_stack([np.interp(s, s_v, path[:, 0]), np.interp(s, s_v, path[:, 1])])

    # sample finely enough to integrate ds / h: split intervals longer than h / 4
    # (the size field is evaluated at the new midpoints only)
    # (the size field is evaluated at the new points only; an interval is split at once
    # into as many pieces as its ends' sizes ask for)
    s = np.unique(np.concatenate([np.linspace(0, L, 33), s_v]))
    hs = geo.h(at(s))
    for _ in range(60):
        ds = np.diff(s)
        pieces = np.ceil(ds / (0.25 * np.minimum(hs[:-1], hs[1:])) - 1e-9).astype(np.int64)
        long = np.flatnonzero(pieces > 1)
        if not len(long):
            break
        m = np.minimum(pieces[long], 64)  # a steep field: again where the new sizes say
        rep = np.repeat(np.arange(len(long)), m - 1)
        frac = (np.arange(rep.size) - np.repeat(np.cumsum(m - 1) - (m - 1), m - 1) + 1) / m[rep]
        new = s[long][rep] + frac * ds[long][rep]
        order = np.argsort(np.concatenate([s, new]), kind="stable")
        s = np.concatenate([s, new])[order]
        hs = np.concatenate([hs, geo.h(at(new))])[order]
    cum = np.concatenate([[0.0], np.cumsum(np.diff(s) * 0.5 * (1 / hs[:-1] + 1 / hs[1:]))])
    n = max(1, int(round(cum[-1])))
    return at(np.interp(np.linspace(0, cum[-1], n + 1), cum, s))


def _quadtree_points(geo: _Geometry, rng: np.random.Generator) -> np.ndarray:
    """Interior points: one per quadtree leaf smaller than h, thinned to equilateral density."""
    spec = geo.spec
    lip = spec.slope
    n0 = int(np.ceil(geo.x_out - geo.x_in))
    size = (geo.x_out - geo.x_in) / n0
    ny = int(np.ceil(1.0 / size))
    cx, cy = np.meshgrid(geo.x_in + size * (np.arange(n0) + 0.5), size * (np.arange(ny) + 0.5))
    cells = np.column_stack([cx.ravel(), cy.ravel()])
    leaves, leaf_size = [], []
    while len(cells):
        keep = cells[:, 1] - size / 2 < 1.0
        for r in geo.rosettes:  # cells inside a rosette's outer ring: its own rings
            keep &= np.hypot(*(cells - r.tip).T) + 0.71 * size > r.radius
        cells = cells[keep]
        hc = geo.h(cells)
        split = size * (1 + 0.71 * lip) > hc
        leaves.append(cells[~split])
        leaf_size.append(np.full((~split).sum(), size))
        size /= 2
        c = cells[split]
        off = size / 2
        cells = np.concatenate([c + [dx, dy] for dx in (-off, off) for dy in (-off, off)])
    s = np.concatenate(leaf_size)
    # jittered leaf centres: a square lattice is cocircular everywhere, which both slows
    # qhull down and leaves the smoothing with right angles to undo
    pts = np.concatenate(leaves) + (rng.random((len(s), 2)) - 0.5) * 0.4 * s[:, None]
    hp = geo.h(pts)
    # density of equilateral triangles of side h: 2 / (sqrt(3) h^2) points per unit area
    keep = rng.random(len(pts)) < 1.1547 * s**2 / hp**2
    keep &= (pts[:, 0] > geo.x_in) & (pts[:, 0] < geo.x_out) & (pts[:, 1] > 0) & (pts[:, 1] < 1)
    pts, hp = pts[keep], hp[keep]
    pts, hp = pts[geo.meshed(pts)], hp[geo.meshed(pts)]
    return pts[geo.boundary_distance(pts) > 0.6 * hp]


class _BoundaryPoints:
    """The boundary points being numbered (one per position: the pole is on the axis and
    on the slit), their slit tags and the constrained segments between them."""

    def __init__(self, geo: _Geometry) -> None:
        self.geo = geo
        self.pts: list[np.ndarray] = []
        self.tags: list[tuple[int, float]] = []
        self.index: dict[tuple, int] = {}
        self.segs: list[tuple[int, int]] = []
        self.names: list[str] = []

    def add(self, q, tag) -> int:
        """The number of the point ``q``, added with its ``tag`` if new."""
        key = (round(float(q[0]), 12), round(float(q[1]), 12))
        if key not in self.index:
            self.index[key] = len(self.pts)
            self.pts.append(np.asarray(q, dtype=float))
            self.tags.append(tag)
        elif tag[0] >= 0:
            self.tags[self.index[key]] = tag  # the pole: on the axis and on the slit
        return self.index[key]

    def chain(self, path, name, slit=-1, offset=0.0) -> int:
        """Points along the polyline ``path`` at the size field's spacing and the segments
        between them named ``name``; tagged along ``slit`` from ``offset`` on. Returns
        the number of segments."""
        placed = _place_along(path, self.geo)
        ids = [self.add(q, (slit, offset + k)) for k, q in enumerate(placed)]
        for a, b in zip(ids[:-1], ids[1:], strict=True):
            self.segs.append((a, b))
            self.names.append(name)
        return len(placed) - 1


def _boundary(geo: _Geometry):
    """Boundary points and the constrained segments between them.

    Returns ``(points (m, 2), segments (k, 2), segment names, tags (m, 2), chains)``:
    ``tags[i] = (slit index or -1, position along that slit)`` and per slit its free-end
    flags.
    """
    bp = _BoundaryPoints(geo)
    parts = [_RosettePart(r) for r in geo.rosettes]
    chains = [_slit_points(bp, k, parts) for k in range(len(geo.slits))]
    # the rosettes' outer rings: fixed points (boundaries of the rest of the mesh)
    for r, part in zip(geo.rosettes, parts, strict=True):
        for loc in r.outer:
            if part.glob[loc] < 0:
                part.glob[loc] = bp.add(r.points[loc], (-1, 0.0))
    geo.ring_points = np.concatenate(
        [part.glob[part.r.outer] for part in parts] or [np.zeros(0, dtype=np.int64)]
    )
    _tube_sides(bp)
    return (
        np.array(bp.pts),
        np.array(bp.segs, dtype=np.int64),
        bp.names,
        np.array(bp.tags),
        chains,
        parts,
    )


def _slit_points(bp: _BoundaryPoints, k: int, parts: list[_RosettePart]) -> tuple[bool, bool]:
    """The points and segments of slit ``k``; returns its free-end flags."""
    geo = bp.geo
    sl = geo.slits[k]
    if geo.junction is not None and k == 0:
        # the valve sealed on the lip by its face: obstacle then inner tube, one wall
        # without a rosette (the junction is graded by the size field), the joint a
        # vertex
        n_obst = geo.junction + 1
        m = bp.chain(sl.points[:n_obst], "obstacle", k)
        bp.chain(sl.points[n_obst - 1 :], "inner_tube", k, float(m))
        return (sl.free_start, sl.free_end)
    # the slit as pieces: chains placed by the size field between the rosettes'
    # outer rings, and each rosette's own points on it (its arms)
    here = sorted((j, i) for i, (kk, j) in enumerate(geo.singular_at) if kk == k)
    pos = 0.0
    start = sl.points[0]
    j_prev = 0
    for j, i in here:
        ros, part = geo.rosettes[i], parts[i]
        arms = ros.arms
        if j > 0:  # the arm back along the slit: the chain from the last stop to it
            arm = arms[0]
            cross = ros.points[arm[0]]
            path = _truncate(sl.points[j_prev : j + 1], start, cross)
            name = sl.names[max(j - 1, 0)]
            pos += bp.chain(path, name, k, pos)
            part.glob[arm[0]] = bp.index[_key(cross)]
            pos = part.add_arm(arm, k, pos, name, inward=True)
        if j < len(sl.points) - 1:  # the arm forwards: the rosette's points outwards
            arm = arms[-1]
            name = sl.names[min(j, len(sl.names) - 1)]
            pos = part.add_arm(arm, k, pos, name, inward=False)
            start = ros.points[arm[0]]
            part.glob[arm[0]] = bp.add(start, (k, pos))
            j_prev = j
    if not here or here[-1][0] < len(sl.points) - 1:
        name = sl.names[-1]
        bp.chain(_truncate(sl.points[j_prev:], start, sl.points[-1]), name, k, pos)
    return (sl.free_start, sl.free_end)


def _tube_sides(bp: _BoundaryPoints) -> None:
    """The points and segments of the axis, the inlet, the outlet and the wall."""
    geo = bp.geo
    x_in, x_out = geo.x_in, geo.x_out
    # the axis is cut at the pole
    stops = sorted(
        [x_in, x_out] + ([float(geo.curve.points[0, 0])] if geo.curve is not None else [])
    )
    for a, b in zip(stops[:-1], stops[1:], strict=True):
        if geo.excluded is not None and a > x_in:
            continue  # downstream of the pole the axis lies in the closed tube
        bp.chain(np.array([[a, 0.0], [b, 0.0]]), "axis")
    bp.chain(np.array([[x_in, 0.0], [x_in, 1.0]]), "inlet")
    # the outlet, cut where the inner tube ends on it
    cuts = [0.0] + ([geo.inner.Ri] if geo.inner is not None else []) + [1.0]
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if geo.excluded is not None and a == 0.0:
            continue  # the closed tube's outlet
        bp.chain(np.array([[x_out, a], [x_out, b]]), "outlet")
    bp.chain(np.array([[x_in, 1.0], [x_out, 1.0]]), "wall")


def _key(q) -> tuple[float, float]:
    return (round(float(q[0]), 12), round(float(q[1]), 12))


def _truncate(path: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The part of the polyline ``path`` from its point ``a`` to its point ``b``."""
    seg = np.stack([path[:-1], path[1:]], axis=1)
    ia = int(np.argmin(_segment_distance(a[None], seg[None, :, 0], seg[None, :, 1])[0]))
    ib = int(np.argmin(_segment_distance(b[None], seg[None, :, 0], seg[None, :, 1])[0]))
    inner = path[ia + 1 : ib + 1]
    out = np.vstack([a[None], inner, b[None]])
    keep = np.concatenate([[True], np.hypot(*np.diff(out, axis=0).T) > 1e-14])
    return out[keep]


class _RosettePart:
    """A rosette's points in the mesh: global indices (-1: not yet numbered), the slit
    tags of its arms' points and the slit segments along its arms."""

    def __init__(self, r) -> None:
        self.r = r
        self.glob = np.full(len(r.points), -1, dtype=np.int64)
        self.tags = np.full((len(r.points), 2), -1.0)
        self.tags[:, 1] = 0.0
        self.segs: list[tuple[int, int, str]] = []

    def add_arm(self, arm: np.ndarray, k: int, pos: float, name: str, inward: bool) -> float:
        """Tag an arm's points along slit ``k`` from position ``pos``: inwards from the
        outer ring's crossing (the end of the chain before it), or outwards from the tip.
        Returns the position reached."""
        order = arm if inward else arm[::-1]
        self.tags[order] = np.column_stack([np.full(len(order), k), pos + np.arange(len(order))])
        self.segs += [(int(a), int(b), name) for a, b in zip(order[:-1], order[1:], strict=True)]
        return pos + len(order) - 1

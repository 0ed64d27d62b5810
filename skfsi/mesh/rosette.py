r"""Rosettes: the graded rings of elements around the singular points of the tube's slits.

At the free rim of an obstacle (and at the lip of an inner tube, or where a snapped cap
meets the tube) the flow is singular, ~ d^(1/2) in the distance d: the mesh must shrink
towards the point over many orders of magnitude. A Delaunay triangulation of such a point
set in the tube's coordinates loses the smallest elements to round-off (qhull's in-circle
tests see points 1e-7 apart at ``|x|`` ~ 3 as coincident), so the elements around each point
are built here in its own log-polar coordinates ``(ln d, angle)``, where the rings are a
regular lattice: the triangles are the Delaunay triangles of that lattice (the log-polar
map is conformal, so their shapes carry over), down to a fan of triangles at the point
itself, of size :attr:`~skfsi.mesh.GradedSpec.tip`.

Ring ``k`` has radius ``rho_k``, its points equally spaced between the slits that cross it,
one on each slit; going inwards, ``rho_(k+1) = rho_k - h(rho_k)`` with ``h`` the size
field's radial part, ``min(f c d^a, (1 - sigma) d)``: algebraic away from the point, and
geometric, with the hp-methods' ratio ``sigma`` between rings, close to it. A ring has as
many angular steps as its step in ``ln rho`` (the lattice's cells are squares in log-polar
coordinates): geometric rings of ratio 0.38 have 6 points, 29 triangles per decade of
``d``, angles 22-120 deg (an angular step of ``(1 - sigma) d`` would take 11 points and
64 triangles per decade at ratio 0.45 for the same 21 deg). The rosette
reaches out as far as the radial part decides the size field (not a wall's, a curvature's
or another slit's bound) and half the distance to any other boundary; the mesher
triangulates the rest of the tube around its outer ring.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay

__all__ = ["Rosette", "point_at_distance", "rosette"]


@dataclass(frozen=True, eq=False)
class Rosette:
    """The rings of elements around one singular point (local numbering).

    Attributes
    ----------
    tip : (2,) array
    radius : float
        Radius of the outer ring.
    points : (m, 2) array
        The rings from the outer one inwards, then the tip (last).
    triangles : (nt, 3) array
        Counter-clockwise.
    outer : (n0,) array
        The outer ring's points, counter-clockwise from the first arm's crossing.
    arms : list of (k + 2,) arrays
        Per arm (a slit through the tip), its points from the outer ring to the tip.
    rings : list of arrays
        Per ring, from the outer one inwards, its points counter-clockwise (each arm's
        crossing once).
    """

    tip: np.ndarray
    radius: float
    points: np.ndarray
    triangles: np.ndarray
    outer: np.ndarray
    arms: list
    rings: list


def point_at_distance(arm: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """Points on the polyline ``arm`` (from the tip ``arm[0]`` outwards) at the distances
    ``rho`` (m,) from the tip, the first crossing of each circle: (m, 2)."""
    rho = np.atleast_1d(np.asarray(rho, dtype=float))
    d = np.hypot(*(arm - arm[0]).T)
    # the first vertex beyond each radius: d need not grow monotonically far out
    beyond = d[None, :] >= rho[:, None]
    j = np.clip(np.argmax(beyond, axis=1), 1, len(arm) - 1)
    a, b = arm[j - 1] - arm[0], arm[j] - arm[0]
    ab = b - a
    # |a + t ab| = rho: the larger root in [0, 1]
    A = np.sum(ab * ab, axis=1)
    B = 2.0 * np.sum(a * ab, axis=1)
    C = np.sum(a * a, axis=1) - rho**2
    disc = np.sqrt(np.maximum(B * B - 4 * A * C, 0.0))
    t = np.clip((-B + disc) / (2 * A), 0.0, 1.0)
    return arm[0] + a + t[:, None] * ab


def _radii(rho_out: float, tip: float, h: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """Ring radii from ``rho_out`` inwards, ``rho_(k+1) = rho_k - h(rho_k)``, down to ``tip``:
    the innermost ring lies in ``[tip, tip / sigma)``."""
    out = [rho_out]
    while True:
        r = out[-1]
        nxt = r - float(h(np.array([r]))[0])
        if nxt < tip:
            break
        out.append(nxt)
    return np.array(out)


def rosette(
    tip: np.ndarray,
    arms: list[np.ndarray],
    rho_out: float,
    rho_tip: float,
    h: Callable[[np.ndarray], np.ndarray],
) -> Rosette:
    """The rosette of rings around ``tip`` crossed by the slits ``arms``.

    Parameters
    ----------
    tip : (2,) array
    arms : list of (n, 2) arrays
        Polylines from the tip outwards along each slit through it (one at a free end, two
        where a snapped cap meets the inner tube), reaching beyond ``rho_out``.
    rho_out, rho_tip : float
        Radii of the outer and (at least) the inner ring.
    h : callable
        The radial size field ``h(rho)``, ``< rho``.
    """
    tip = np.asarray(tip, dtype=float)
    radii = _radii(rho_out, rho_tip, h)
    hs = h(radii)
    cross = [point_at_distance(arm, radii) for arm in arms]  # per arm (K, 2)
    ang = np.array([np.arctan2(c[:, 1] - tip[1], c[:, 0] - tip[0]) for c in cross])  # (arms, K)
    order = np.argsort(ang[:, 0])
    ang, cross = ang[order], [cross[i] for i in order]
    n_arms = len(arms)
    K = len(radii)
    # numbering: per ring the arms' crossings, then per sector its points between them
    arm_index = np.arange(K * n_arms).reshape(K, n_arms).T  # (arms, K)
    pts: list[np.ndarray] = [np.stack(cross, axis=1).reshape(-1, 2)]
    index = K * n_arms
    sectors = []  # per sector, per ring: its points in angular order, both arms included
    widths = []  # per sector: its mean angular width
    # square cells in log-polar coordinates: as many angular steps as the ring's step in
    # ln rho (where h << rho, the ring's circumference over h)
    du = np.log(radii / (radii - hs))
    for a in range(n_arms):
        b = (a + 1) % n_arms
        w = (ang[b] - ang[a]) % (2 * np.pi) if n_arms > 1 else np.full(K, 2 * np.pi)
        widths.append(float(np.mean(w)))
        m = np.maximum(2, np.rint(w / du).astype(np.int64))  # steps per ring
        ring_of = np.repeat(np.arange(K), m - 1)
        step = np.arange(ring_of.size) - np.repeat(np.cumsum(m - 1) - (m - 1), m - 1) + 1
        th = ang[a, ring_of] + w[ring_of] * step / m[ring_of]
        pts.append(tip + radii[ring_of, None] * np.column_stack([np.cos(th), np.sin(th)]))
        ids = index + np.arange(ring_of.size)
        ends = np.concatenate([[0], np.cumsum(m - 1)])
        members = [
            np.concatenate([[arm_index[a, k]], ids[ends[k] : ends[k + 1]], [arm_index[b, k]]])
            for k in range(K)
        ]
        index += ring_of.size
        sectors.append(members)
    pts.append(tip[None])
    tip_index = index
    points = np.vstack(pts)
    triangles = []
    for members, width in zip(sectors, widths, strict=True):
        triangles += _sector_triangles(points, members, width, radii, tip, tip_index)
    triangles = np.vstack(triangles)
    # counter-clockwise in the physical plane
    a2 = _area2(points, triangles)
    triangles[a2 < 0] = triangles[a2 < 0][:, [0, 2, 1]]
    rings = [np.concatenate([m[k][:-1] for m in sectors]) for k in range(K)]
    arm_ids = [np.concatenate([arm_index[a], [tip_index]]) for a in np.argsort(order)]
    return Rosette(tip, float(rho_out), points, triangles, rings[0], arm_ids, rings)


def _sector_triangles(points, members, width: float, radii, tip, tip_index: int) -> list:
    """The triangles of one sector of the rosette (its rings' points ``members``), by
    Delaunay in log-polar coordinates, and its fan at the tip."""
    K = len(radii)
    # log-polar coordinates u = ln rho, v = the angle from the sector's first arm at
    # that ring, scaled to the sector's mean width (arms that curve a little become
    # straight sides; the map is conformal)
    ids = np.concatenate(members)
    sizes = np.array([len(r) for r in members])
    ring_of = np.repeat(np.arange(K), sizes)
    first = np.repeat(np.cumsum(sizes) - sizes, sizes)
    last = first + np.repeat(sizes, sizes) - 1
    d = points[ids] - tip
    v = np.arctan2(d[:, 1], d[:, 0])
    v = (v - v[first]) % (2 * np.pi)  # counter-clockwise from the ring's first arm
    v[first] = 0.0
    v[last] = np.where(v[last] <= 1e-12, 2 * np.pi, v[last])  # a full ring closes
    uv = np.column_stack([np.log(radii[ring_of]), width * v / v[last]])
    tri = Delaunay(uv).simplices
    area = _area2(uv, tri)
    tri = tri[np.abs(area) > 1e-9]  # collinear points on a side
    out = [ids[tri]]
    inner = members[-1]  # the fan at the tip, over the innermost ring
    out.append(np.column_stack([np.full(len(inner) - 1, tip_index), inner[:-1], inner[1:]]))
    return out


def _area2(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])

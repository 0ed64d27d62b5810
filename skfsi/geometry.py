"""Meridian curves of zero-thickness obstacles, in the meridional half-plane (x, r).

``x`` is the axial coordinate (the flow goes towards +x), ``r >= 0`` the radial one.
A curve runs from the axis (r = 0) to the free rim. Flow-side lengths are in units of
the tube radius ``Rc`` (the flow solver's scaling).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .checks import in_range, positive

__all__ = [
    "Curve",
    "disk",
    "cap",
    "inverted_cap",
    "polyline",
    "obstacle_curve",
    "polyline_arclength",
]


@dataclass(frozen=True, eq=False)
class Curve:
    """A polyline meridian from the axis to the rim, parameterised by arclength.

    Attributes
    ----------
    points : (n, 2) array
        ``(x, r)`` vertices; ``points[0]`` is on the axis, ``points[-1]`` is the rim.
    """

    points: np.ndarray

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=float)
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 2:
            raise ValueError(f"points must be an (n >= 2, 2) array, got shape {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError("points must be finite")
        if abs(p[0, 1]) > 1e-12:
            raise ValueError(f"the curve must start on the axis, got r = {p[0, 1]:.6g}")
        if np.any(p[1:, 1] <= 0.0):
            raise ValueError("the curve crosses or touches the axis (r <= 0 after its start)")
        seg = np.diff(p, axis=0)
        if np.any(np.hypot(seg[:, 0], seg[:, 1]) == 0.0):
            raise ValueError("the curve has repeated points")
        if _self_intersects(p):
            raise ValueError("the curve intersects itself")
        object.__setattr__(self, "points", p)

    @property
    def rim(self) -> np.ndarray:
        return self.points[-1]

    @property
    def length(self) -> float:
        return float(self.arclengths[-1])

    @property
    def arclengths(self) -> np.ndarray:
        """Arclength (from the axis) of each vertex, (n,)."""
        seg = np.diff(self.points, axis=0)
        return np.concatenate([[0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))])

    def at(self, s: np.ndarray) -> np.ndarray:
        """Points at arclengths ``s`` (from the axis), linear between vertices."""
        ss = self.arclengths
        return np.column_stack(
            [np.interp(s, ss, self.points[:, 0]), np.interp(s, ss, self.points[:, 1])]
        )

    def locate(self, q: np.ndarray) -> np.ndarray:
        """Arclengths (from the axis) of the nearest points on the polyline to ``q`` (m, 2).

        A projection, not an interpolation in r or x: right for any curve, a rim that
        curls back towards the axis included (see :func:`polyline_arclength`).
        """
        return polyline_arclength(self.points, q)

    def scaled(self, factor: float, shift: float = 0.0) -> Curve:
        """``factor * points`` moved by ``shift`` along x."""
        return Curve(self.points * factor + np.array([shift, 0.0]))


def polyline_arclength(points: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Arclength along the polyline ``points`` (n, 2) of the nearest point to each ``q`` (m, 2).

    The foot of the perpendicular on the nearest segment (its end if the foot falls
    outside it): points on the polyline get their exact arclength, points near it
    (a chord's midpoint, a quadrature point on a mesh facet) that of their projection.
    numpy over all segments, ``_CHUNK`` points at a time (no large (m, n) temporaries);
    the first nearest segment wins, as in the numba loop it replaced (bit for bit: that
    kernel was the drag's one numba call besides the mesher's flips, issue 23).
    """
    pts = np.ascontiguousarray(points, dtype=float)
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    a, ab = pts[:-1], pts[1:] - pts[:-1]
    s_v = np.concatenate([[0.0], np.cumsum(np.hypot(ab[:, 0], ab[:, 1]))])
    ab2 = ab[:, 0] * ab[:, 0] + ab[:, 1] * ab[:, 1]
    out = np.empty(len(q))
    for i in range(0, len(q), _CHUNK):
        aqx = q[i : i + _CHUNK, :1] - a[:, 0]
        aqy = q[i : i + _CHUNK, 1:] - a[:, 1]
        t = np.clip((aqx * ab[:, 0] + aqy * ab[:, 1]) / ab2, 0.0, 1.0)
        dx, dy = aqx - t * ab[:, 0], aqy - t * ab[:, 1]
        k = np.argmin(dx * dx + dy * dy, axis=1)
        rows = np.arange(len(k))
        out[i : i + _CHUNK] = s_v[k] + t[rows, k] * (s_v[k + 1] - s_v[k])
    return out


#: Points per block of :func:`polyline_arclength` (a few MB of temporaries at n = 400).
_CHUNK = 512


def _self_intersects(p: np.ndarray) -> bool:
    """Do two non-adjacent segments of the polyline cross? (O(n^2), n is small)."""
    a, b = p[:-1], p[1:]
    n = len(a)
    if n < 3:
        return False
    d = np.diff(p, axis=0)
    if any(np.all(c > 0) or np.all(c < 0) for c in d.T):
        return False  # strictly monotone in x or in r: every level is crossed once

    def orient(p1, p2, p3):
        return np.sign(
            (p2[..., 0] - p1[..., 0]) * (p3[..., 1] - p1[..., 1])
            - (p2[..., 1] - p1[..., 1]) * (p3[..., 0] - p1[..., 0])
        )

    for i in range(n - 2):
        A, B = a[i], b[i]
        C, D = a[i + 2 :], b[i + 2 :]
        o1, o2 = orient(A, B, C), orient(A, B, D)
        o3, o4 = orient(C, D, A), orient(C, D, B)
        if np.any((o1 * o2 < 0) & (o3 * o4 < 0)):
            return True
    return False


def disk(radius: float, n: int = 400) -> Curve:
    """A flat disk of ``radius`` at x = 0, broadside to the flow."""
    radius = positive("radius", radius)
    r = np.linspace(0.0, radius, n)
    return Curve(np.column_stack([np.zeros_like(r), r]))


def cap(R: float, theta: float, n: int = 400) -> Curve:
    """A spherical cap of radius ``R`` and opening ``theta``, pole at x = 0, concave side upstream.

    ``x = R (cos s - 1)``, ``r = R sin s`` for the colatitude ``s`` in [0, theta]: the rim
    lies upstream of the pole, as in the paper.
    """
    R = positive("R", R)
    theta = in_range(
        "theta",
        theta,
        0.0,
        math.pi / 2,
        hi_open=False,
        unit=" rad",
        hi_text="pi/2",
        why="the flow mesh needs r to grow along the meridian",
    )
    s = np.linspace(0.0, theta, n)
    return Curve(np.column_stack([R * (np.cos(s) - 1.0), R * np.sin(s)]))


def inverted_cap(R: float, theta: float, n: int = 400) -> Curve:
    """The mirror image of :func:`cap` about the pole plane: ``x = R (1 - cos s)``.

    The snapped shell: its rim lies downstream of the pole, at ``x = R (1 - cos theta)``.
    """
    c = cap(R, theta, n)
    return Curve(c.points * np.array([-1.0, 1.0]))


def polyline(points) -> Curve:
    """Any meridian, e.g. a deformed shell, from the axis to the rim."""
    return Curve(np.asarray(points, dtype=float))


def obstacle_curve(delta: float, theta: float | None = None) -> Curve:
    """The rigid obstacle of confinement ``delta``: a flat disk, or a cap of opening ``theta``.

    Lengths in Rc: the disk has radius ``delta``; the cap has ``R = delta / sin(theta)``, its
    pole at x = 0 and its rim upstream (concave side facing the flow).
    """
    delta = in_range(
        "delta", delta, 0.0, 1.0, why="the obstacle's rim radius must be smaller than the tube's"
    )
    if theta is None:
        return disk(delta)
    theta = in_range("theta", theta, 0.0, math.pi / 2, hi_open=False, unit=" rad", hi_text="pi/2")
    return cap(delta / math.sin(theta), theta)

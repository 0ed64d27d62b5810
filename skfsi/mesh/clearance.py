r"""What the graded mesher can take: an obstacle's gaps to the wall, to itself and to the
inner tube.

:func:`check_curve` refuses a meridian off the axis, too close to the wall or to itself
(:data:`RETURN_RATIO` says which of its points are "other parts" of it);
:func:`check_inner` one that crosses or nearly touches the valve's inner tube
(:class:`TubeContact`, with the gap), unless it ends on the lip (sealed) or meets it with
a vertex of its face (:data:`JUNCTION_ANGLE_MIN`). Lengths in Rc.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import Curve
from ..limits import GAP_MIN
from .kernels import self_gap
from .structured import InnerWall

__all__ = [
    "RETURN_RATIO",
    "WINDOW_GAP_MIN",
    "JUNCTION_ANGLE_MIN",
    "TubeContact",
    "check_curve",
    "check_inner",
]


#: Two points of a meridian are "different parts" of it (a rim curled back onto the
#: cap) when the arclength between them exceeds this many times their distance: a
#: smooth arc's chord is >= 2/pi of its length up to a half turn, so only a curve that
#: turns back on itself qualifies. Their distance then bounds the local size (a gap gets
#: ~1 / feature elements across, as between a slit and the wall) and must be >= GAP_MIN
#: times the obstacle's radius.
RETURN_RATIO = 3.0
#: The narrowest window (Rc) between a lifted valve's cap and the inner tube's lip that
#: the mesher is asked to resolve (:func:`check_inner`'s ``gap_min``): the rosette at the
#: lip shrinks with the gap and the feature size puts ~1/kappa elements across it. The
#: window's leak falls like gap^2 (the knife-edge lip: ``tests/test_valve_mesh.py``), so
#: at 1e-5 Rc it is ~1e-8 of the flow on the Fig. 1c valve, far below any tolerance; the
#: valve's loop stops its march to the lip by the leak (``skfsi.coupling.valve``).
WINDOW_GAP_MIN = 1e-5
#: Smallest angle (deg) between the inner tube's wall and the sealed cap's walls meeting
#: it at the lip (either side): a sharper corner is a cap lying on the tube, which the
#: conforming Delaunay step cannot recover (it splits the two walls without end).
JUNCTION_ANGLE_MIN = 10.0


def _segment_distance(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points q (n, 2) to segments a-b (n, k, 2), (n, k)."""
    ab = b - a
    aq = q[:, None, :] - a
    t = np.clip(np.sum(aq * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-300), 0, 1)
    return np.linalg.norm(aq - t[..., None] * ab, axis=-1)


def _self_gap(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per vertex, the distance to the other parts of the polyline (inf: none), and where.

    "Other" parts: points further along the curve than :data:`RETURN_RATIO` times their
    distance. Returns ``(gap (n,), foot points (n, 2))``; O(n^2), n is a few hundred
    (:func:`~skfsi.mesh.kernels.self_gap`, all pairs at once: ~3 ms a call, a coupled
    threshold checks its curve ~20 times).
    """
    n = len(pts)
    gap, foot = np.full(n, np.inf), pts.copy()
    d = np.diff(pts, axis=0)
    if n < 4 or all(np.all(c >= 0) or np.all(c <= 0) for c in d.T):
        # monotone in x and in r (every undeformed cap, most deformed ones): the tangent
        # keeps to one quadrant, so the arc between two points is at most sqrt(2) times
        # their distance, below RETURN_RATIO: no returns, and no O(n^2) search
        return gap, foot
    return self_gap(np.ascontiguousarray(pts, dtype=float), RETURN_RATIO)


def check_curve(curve: Curve, x_in: float | None = None, x_out: float | None = None) -> None:
    """Refuse, with a ``ValueError`` saying where and why, a meridian the graded mesher cannot take.

    It must start on the axis, stay inside the tube with a gap of at least
    :data:`~skfsi.limits.GAP_MIN` to the wall (and within ``(x_in, x_out)`` if given, the
    meshed length of a mesh it moves in), not intersect itself (:class:`Curve` refuses
    that) and not come closer to itself than ``GAP_MIN`` times its largest radius (see
    :data:`RETURN_RATIO`: a small shell, delta = 0.1, may fold to 0.1 of its own size).
    r need not grow from the axis to the rim: a rim may curl back towards the axis.
    """
    p = curve.points
    s = curve.arclengths
    if abs(p[0, 1]) > 1e-12:
        raise ValueError(f"the obstacle meridian must start on the axis, got r = {p[0, 1]:.6g}")
    if np.any(p[:, 1] < 0):
        raise ValueError("the obstacle meridian leaves the half-plane r >= 0")
    k = int(np.argmax(p[:, 1]))
    if p[k, 1] > 1.0 - GAP_MIN:
        where = "its rim" if k == len(p) - 1 else f"arclength {s[k]:.4g} of {s[-1]:.4g}"
        raise ValueError(
            f"the obstacle reaches r = {p[k, 1]:.6g} at (x, r) = ({p[k, 0]:.4g}, {p[k, 1]:.4g}), "
            f"{where}: it must stay inside the tube (r < 1 in units of Rc) with a gap to the "
            f"wall of at least GAP_MIN = {GAP_MIN}, not {1 - p[k, 1]:.3g} (contact with the "
            "wall is not modelled)"
        )
    if x_in is not None and (p[:, 0].min() <= x_in or p[:, 0].max() >= x_out):
        raise ValueError(
            f"the obstacle (x in [{p[:, 0].min():.4g}, {p[:, 0].max():.4g}]) leaves the meshed "
            f"length of the tube [{x_in:.4g}, {x_out:.4g}]"
        )
    gap, foot = _self_gap(p)
    k = int(np.argmin(gap))
    size = float(p[:, 1].max())  # the obstacle's radius: self-contact scales with it
    if gap[k] < GAP_MIN * size:
        raise ValueError(
            f"the obstacle meridian comes within {gap[k]:.3g} Rc < GAP_MIN = {GAP_MIN} times "
            f"its radius {size:.4g} of itself: "
            f"(x, r) = ({p[k, 0]:.4g}, {p[k, 1]:.4g}) at arclength {s[k]:.4g} of {s[-1]:.4g} "
            f"and ({foot[k, 0]:.4g}, {foot[k, 1]:.4g}) (self-contact is not modelled)"
        )


class TubeContact(ValueError):
    """An obstacle that touches, crosses or comes within ``GAP_MIN`` of the inner tube.

    ``gap``: the distance (Rc) from the obstacle to the tube (0 where they cross).
    """

    def __init__(self, message: str, gap: float) -> None:
        super().__init__(message)
        self.gap = gap


def check_inner(curve: Curve | None, inner: InnerWall | None, gap_min: float = GAP_MIN) -> None:
    """Refuse, with a ``ValueError`` saying where and why, an obstacle the inner tube cannot take.

    Either the obstacle ends on the tube's lip (:meth:`InnerWall.seals`: the snapped
    valve, cap and tube one wall), or it keeps a distance of at least ``gap_min``
    (in Rc; default :data:`~skfsi.limits.GAP_MIN`, the open valve's; the lifted valve's
    window between the cap's face and the lip is meshed down to
    :data:`WINDOW_GAP_MIN`) from the tube and ends upstream of the outlet.
    Its rim need not lie on the tube's radius. Or a vertex of the obstacle short of its
    rim lies on the lip (:meth:`InnerWall.junction`: the cap sealing the tube with its
    face): the part up to it must not cross the tube, the part beyond it (the flap) must
    stay in the annulus, off the tube's wall by ``GAP_MIN`` where it is more than
    :data:`RETURN_RATIO` times that distance along itself from the lip.
    """
    if inner is None or curve is None or inner.seals(curve):
        return
    p = curve.points
    if p[:, 0].max() >= inner.x_end - GAP_MIN:
        raise ValueError(
            f"the obstacle reaches x = {p[:, 0].max():.4g} Rc: it must end upstream of the "
            f"outlet, where the inner tube ends (x = {inner.x_end:.4g} Rc)"
        )
    k = inner.junction(curve)
    if k is not None:
        _check_junction(p, k, inner)
        return
    a = np.array([inner.x_start, inner.Ri])
    b = np.array([inner.x_end, inner.Ri])
    # the curve's segments against the tube's: a crossing has the two ends of a curve
    # segment on both sides of r = Ri, where the segment meets r = Ri within the tube
    below = p[:, 1] - inner.Ri
    k = np.flatnonzero(below[:-1] * below[1:] <= 0.0)
    if k.size:
        t = below[k] / np.where(below[k] == below[k + 1], 1.0, below[k] - below[k + 1])
        x_cross = p[k, 0] + t * (p[k + 1, 0] - p[k, 0])
        inside = (x_cross >= inner.x_start) & (x_cross <= inner.x_end)
        if inside.any():
            raise TubeContact(
                f"the obstacle crosses the inner tube (r = {inner.Ri:.4g} Rc) at "
                f"x = {x_cross[inside][0]:.4g} Rc, downstream of its lip at "
                f"x = {inner.x_start:.4g} Rc",
                0.0,
            )
    seg = np.stack([p[:-1], p[1:]], axis=1)
    d_lip = float(_segment_distance(a[None], seg[None, :, 0], seg[None, :, 1]).min())
    ends = (np.broadcast_to(a, (len(p), 1, 2)), np.broadcast_to(b, (len(p), 1, 2)))
    d_wall = _segment_distance(p, *ends)[:, 0]
    j = int(np.argmin(d_wall))
    if min(d_lip, float(d_wall[j])) < gap_min:
        if d_lip <= d_wall[j]:
            gap, where = d_lip, f"its lip at (x, r) = ({a[0]:.4g}, {a[1]:.4g})"
        else:
            gap = float(d_wall[j])
            what = "its rim" if j == len(p) - 1 else "the obstacle"
            where = f"its wall, from {what} at (x, r) = ({p[j, 0]:.4g}, {p[j, 1]:.4g})"
        raise TubeContact(
            f"the obstacle comes within {gap:.3g} Rc of the inner tube ({where}): the gap "
            f"must be at least {_gap_name(gap_min)} Rc, or the obstacle must end on the lip "
            "(the sealed valve)",
            gap,
        )


def _gap_name(gap_min: float) -> str:
    if gap_min == GAP_MIN:
        return f"GAP_MIN = {GAP_MIN}"
    if gap_min == WINDOW_GAP_MIN:
        return f"WINDOW_GAP_MIN = {WINDOW_GAP_MIN:g}"
    return f"{gap_min:.3g}"


def _check_junction(p: np.ndarray, k: int, inner: InnerWall) -> None:
    """:func:`check_inner` for an obstacle whose vertex ``k`` lies on the lip."""
    x0, Ri = inner.x_start, inner.Ri

    def crosses(q: np.ndarray) -> float | None:
        # where a polyline meets r = Ri strictly downstream of the lip
        below = q[:, 1] - Ri
        j = np.flatnonzero(below[:-1] * below[1:] < 0.0)
        t = below[j] / (below[j] - below[j + 1])
        x = q[j, 0] + t * (q[j + 1, 0] - q[j, 0])
        x = x[x > x0 + 1e-12]
        return float(x[0]) if x.size else None

    x = crosses(p[: k + 1])
    if x is not None:
        raise TubeContact(
            f"the obstacle, sealed on the lip by its face, crosses the inner tube (r = {Ri:.4g} "
            f"Rc) at x = {x:.4g} Rc before reaching the lip",
            0.0,
        )
    # the walls meeting at the lip: the cap from either side against the tube
    for name, q in (("the cap's part before the lip", p[k - 1]), ("the flap", p[k + 1])):
        d = q - p[k]
        angle = abs(math.degrees(math.atan2(d[1], d[0])))
        if angle < JUNCTION_ANGLE_MIN:
            raise TubeContact(
                f"{name} meets the inner tube's wall at the lip at {angle:.3g} deg, below "
                f"JUNCTION_ANGLE_MIN = {JUNCTION_ANGLE_MIN:g} deg: it lies on the wall",
                0.0,
            )
    flap = p[k:]
    inside = (flap[1:, 0] > x0) & (flap[1:, 1] <= Ri)
    x = crosses(flap)
    if x is not None or inside.any():
        x = x if x is not None else float(flap[1:][inside][0, 0])
        raise TubeContact(
            f"the obstacle's part beyond the lip (the flap) enters the inner tube "
            f"(r = {Ri:.4g} Rc) at x = {x:.4g} Rc",
            0.0,
        )
    a, b = np.array([x0, Ri]), np.array([inner.x_end, Ri])
    ends = (np.broadcast_to(a, (len(flap), 1, 2)), np.broadcast_to(b, (len(flap), 1, 2)))
    d_wall = _segment_distance(flap, *ends)[:, 0]
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(flap, axis=0).T))])
    thin = (d_wall < GAP_MIN) & (along > RETURN_RATIO * d_wall)
    if thin.any():
        j = int(np.flatnonzero(thin)[0])
        raise TubeContact(
            f"the obstacle's flap beyond the lip comes within {d_wall[j]:.3g} Rc of the inner "
            f"tube's wall at (x, r) = ({flap[j, 0]:.4g}, {flap[j, 1]:.4g}), {along[j]:.3g} Rc "
            f"along it from the lip: the gap must be at least GAP_MIN = {GAP_MIN} Rc",
            float(d_wall[j]),
        )
